"""Tests that pin the context bank's promises (registry/contexts/), one concept a file."""
