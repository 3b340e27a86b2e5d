"""The mutation suite: mutmut on the core modules (see __main__.py)."""
