"""Helpers of the stream and dashboard tests: an app with contexts, a WebSocket-capable server."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import uvicorn
from fastapi import FastAPI

from app.background import free_port
from app.main import create_app
from app.settings import Settings
from app.streaming.fastws import STREAM_WS
from app.streaming.hub import StreamHub
from app.streaming.settings import StreamSettings
from physics.trial import SURFACES, TOOLS
from registry.artifacts import LocalArtifactStore
from registry.contexts.entities import NewRevision
from registry.contexts.service import add_revision
from registry.db import Database
from registry.models.service import get_model_version
from runtime.onnx_runtime import Runtime
from tests.app.conftest import make_settings, register_tiny


@dataclass
class StreamEnv:
    """An app with the tiny model, contexts for every regime, and the raw runtime."""

    app: FastAPI
    settings: Settings
    db: Database
    runtime: Runtime
    contexts: dict[tuple[str, str], int]  # (surface, tool) → context id
    zs: dict[tuple[str, str], np.ndarray]


def build(database: Database, tmp_path: Path, backbone: Path, *,
          stream: StreamSettings | None = None, interval_adc: float | None = None,
          revisions: int = 1, **overrides: object) -> StreamEnv:
    """Register the tiny model with nine contexts (seeded z) and build the app."""
    settings = make_settings(tmp_path, database, **overrides)
    register_tiny(database, LocalArtifactStore(settings.registry.artifacts_dir), backbone)
    runtime = Runtime(backbone)
    rng = np.random.default_rng(7)
    contexts, zs = {}, {}
    with database.write() as session:
        version = get_model_version(session=session, name="tiny", ref="1")
        for surface in SURFACES:
            for tool in TOOLS:
                for r in range(revisions):
                    z = runtime.head.z0 + 0.5 * rng.standard_normal(runtime.spec.d_z)
                    readout = None
                    if interval_adc is not None:
                        readout = {"w": runtime.head.readout_w.tolist(),
                                   "b": float(runtime.head.readout_b),
                                   "interval_adc": interval_adc}
                    ctx = add_revision(
                        session=session, model_version_id=version.id, surface=surface,
                        tool=tool, created_by="tests", new=NewRevision(
                            z=tuple(float(v) for v in z), readout=readout,
                            rmse_before=40.0 - r, rmse_after=20.0 - r,
                            source="pretrained" if (surface, tool) == ("wood", "standard")
                            else "adapted", note=f"revision {r + 1}"))
                contexts[(surface, tool)] = ctx.id
                zs[(surface, tool)] = z
    app = create_app(settings, db=database, start_jobs=False)
    app.state.streams = StreamHub(app.state.services, stream or StreamSettings())
    return StreamEnv(app=app, settings=settings, db=database, runtime=runtime,
                     contexts=contexts, zs=zs)


def raw_samples(runtime: Runtime, n: int, seed: int = 0) -> np.ndarray:
    """Return n raw input samples (n, 24) drawn around the model's normalisation."""
    norm = runtime.spec.normalisation
    mean = np.asarray(norm["x_mean"], np.float32)
    std = np.asarray(norm["x_std"], np.float32)
    rng = np.random.default_rng(seed)
    out: np.ndarray = (mean + std * rng.standard_normal((n, mean.size))).astype(np.float32)
    return out


# The stream's two socket paths: picows callbacks (what `tipforce serve` runs) and
# uvicorn's ASGI WebSocket (any ASGI server); the stream tests run on both.
STACKS = [pytest.param(STREAM_WS, id="picows"),
          pytest.param("websockets-sansio", id="asgi")]


@contextmanager
def serving(app: FastAPI, ws: str = STREAM_WS) -> Iterator[str]:
    """Serve the app with WebSocket support on a free port; yield its http URL."""
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port,
                                           log_level="warning", ws=ws,
                                           ws_per_message_deflate=False))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise RuntimeError("uvicorn did not start")
        time.sleep(0.01)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=20)
