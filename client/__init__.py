"""Clients of a tipforce server, apart from the server: the HTTP API client (``Client``,
``AsyncClient``), the WebSocket stream client and the stream wire format that the server's
streaming routes share (``client.wire``). Imports nothing from ``app``, ``registry``,
``training`` or ``runtime`` (an import-linter contract in ``pyproject.toml``)."""

from client.http import AsyncClient, Client

__all__ = ["AsyncClient", "Client"]
