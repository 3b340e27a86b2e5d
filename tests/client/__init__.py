"""Tests of the Python client package (``client/``)."""
