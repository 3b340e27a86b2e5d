"""Run an app on a real uvicorn server in a background thread (demo, benchmarks, tests)."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import uvicorn
from fastapi import FastAPI


def wait_forever() -> None:
    """Block until Ctrl-C (the server keeps running in its thread)."""
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        return


def free_port() -> int:
    """Return a TCP port that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def port_in_use(host: str, port: int) -> bool:
    """Return whether a listening socket cannot be bound at ``host:port`` now."""
    with socket.socket() as s:
        # As uvicorn binds: SO_REUSEADDR, so a port in TIME_WAIT does not count as taken.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return True
        return False


def server_options(log_level: str = "warning") -> dict[str, Any]:
    """Return uvicorn's options of every tipforce server: `serve`, the demo, benchmarks.

    The stream route runs on picows inside uvicorn (app/streaming/fastws.py): its message
    limit holds from the first fragment, as documented. Float32 frames barely compress:
    per-message deflate would only cost CPU per frame.
    """
    from app.streaming.fastws import STREAM_WS

    return {"log_level": log_level, "ws": STREAM_WS, "ws_per_message_deflate": False}


@contextmanager
def running(app: FastAPI, *, host: str = "127.0.0.1", port: int | None = None,
            log_level: str = "warning", ws: str | None = None) -> Iterator[str]:
    """Serve the app (lifespan included) as `tipforce serve` does, in a thread; yield its
    base URL and stop it afterwards (``ws``: another uvicorn WebSocket stack, for tests)."""
    port = port or free_port()
    options = server_options(log_level)
    if ws is not None:
        options["ws"] = ws
    config = uvicorn.Config(app, host=host, port=port, lifespan="on", **options)
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise RuntimeError(f"uvicorn did not start on {host}:{port} (port in use?)")
        time.sleep(0.01)
    try:
        yield f"http://{host}:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=20)
