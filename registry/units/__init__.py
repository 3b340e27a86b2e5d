"""The units of work ``Registry`` (registry/services.py) is made of, one module per area.

Each area's class holds the ``Registry`` methods of that area (models, API keys, support
trials, contexts, jobs); every method opens its own transaction through ``UnitOfWork``.
"""
