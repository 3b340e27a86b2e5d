"""Request and response bodies of the HTTP API (``XBase / XCreate / XPublic`` style)."""
