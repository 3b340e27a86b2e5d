"""The service fixtures of tests/app (a real app, a registered tiny model), reused here."""

from tests.app.conftest import backbone_dir, database, env, sqlite_template

__all__ = ["backbone_dir", "database", "env", "sqlite_template"]
