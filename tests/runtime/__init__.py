"""Tests of the torch-free runtime (mirrors runtime/)."""
