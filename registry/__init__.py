"""The model registry and context bank (SQLAlchemy 2, Alembic; SQLite or PostgreSQL).

Import services and entities from :mod:`registry.services`; errors from
:mod:`registry.errors`. Layout, one folder per domain (``orm`` rows, ``entities``,
``service`` functions, ``flows`` for multi-step work):

* ``models``   — registered models, versions (metadata, signal schema, ONNX artifacts),
  aliases + history
* ``contexts`` — context keys (version, context labels), revisions, export/import, re-adapt
* ``trials``   — support trials stored by content digest
* ``jobs``     — durable adaptation jobs (state machine, row-locked claims, recovery)
* ``keys``     — hashed API keys with scopes
* ``artifacts`` (content-addressed store), ``db`` (engines, sessions), ``migrate``
  (Alembic in code), ``config`` (data dir and database URL), ``cli`` (commands)

Invariants kept by the schema itself, not only by code: versions numbered per model
(unique key + counter row), aliases point at a version of their own model (composite
foreign key), each context has exactly one current revision (a deferred composite foreign
key from the context to its latest revision), alias moves and context revisions are
append-only (triggers), job states and sources are checked (CHECK constraints).

This package never imports torch or onnxruntime.
"""
