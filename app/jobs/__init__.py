"""Adaptation jobs: submission, the work itself, and the executors that run it."""
