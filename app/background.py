"""Run an app on a real uvicorn server in a background thread (demo, benchmarks, tests)."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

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


@contextmanager
def running(app: FastAPI, *, host: str = "127.0.0.1", port: int | None = None,
            log_level: str = "warning") -> Iterator[str]:
    """Serve the app (lifespan included) and yield its base URL; stop it afterwards."""
    port = port or free_port()
    config = uvicorn.Config(app, host=host, port=port, log_level=log_level, lifespan="on",
                            ws_per_message_deflate=False)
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
