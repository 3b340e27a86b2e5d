"""Durable adaptation jobs: a validated state machine, row-locked claiming, recovery."""
