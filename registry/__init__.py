"""The model registry and context bank (SQLAlchemy 2, Alembic; SQLite or PostgreSQL).

Import services and entities from :mod:`registry.services`; errors from
:mod:`registry.errors`. Layout, one folder per domain (``orm`` rows, ``entities``,
``service`` functions, ``flows`` for multi-step work):

* ``models``   — registered models, versions (metadata + ONNX artifacts), aliases + history
* ``contexts`` — context keys (version, surface, tool), revisions, export/import, re-adapt
* ``trials``   — support trials stored by content digest
* ``jobs``     — durable adaptation jobs (state machine, row-locked claims, recovery)
* ``keys``     — hashed API keys with scopes
* ``artifacts`` (content-addressed store), ``db`` (engines, sessions), ``migrate``
  (Alembic in code), ``config`` (data dir and database URL), ``cli`` (commands)

This package never imports torch or onnxruntime.
"""
