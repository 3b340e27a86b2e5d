"""The hook app/commands.py imports: `tipforce stream ...` lives in app/stream_cli.py."""

from app.stream_cli import register

__all__ = ["register"]
