"""The server side of bench/stream_load.py: the bench backbone, its registry, the server.

``start_server`` runs this file as the server's own process (uvicorn, the app of
``app.main``, a SQLite registry in a temporary data directory); ``setup_registry``
registers a randomly initialised FiLM LSTM of the production shape and nine contexts.

    python bench/stream_server.py --port 8000 [--workers 2]   # with TIPFORCE_DATA_DIR set up
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stream_robots import REGIMES, gc_log

MODEL = "bench"
# Server stacks the bench compares (--ws): uvicorn's WebSocket implementations, the
# picows protocol class of app/streaming/fastws.py inside uvicorn, and granian (Rust).
STACKS = {
    "sansio": "websockets-sansio",  # uvicorn + websockets' sans-I/O protocol (ASGI)
    "websockets": "websockets",  # uvicorn + the websockets library's server protocol (ASGI)
    "wsproto": "wsproto",  # uvicorn + wsproto (ASGI)
    "picows": "app.streaming.fastws:StreamProtocol",  # uvicorn for HTTP, picows callbacks
    "granian": "granian",  # granian's Rust HTTP/WebSocket server (ASGI)
}


# --- setup (parent process) -------------------------------------------------------------
def export_backbone(out: Path, window: int) -> Path:
    """Export a randomly initialised FiLM LSTM with a normalisation fitted on synthetic trials."""
    import torch

    from physics.trial import FEATURES
    from training.data import Normalisation, raw_arrays
    from training.export import export_artifacts
    from training.film import FiLMConfig, FiLMModel
    from training.models.lstm import LSTMModel
    from training.synthetic import synthetic_trial

    torch.manual_seed(0)
    model = FiLMModel(LSTMModel(), FiLMConfig(d_z=8)).eval()
    arrays = [raw_arrays(synthetic_trial(100 + i, 600), FEATURES) for i in range(3)]
    norm = Normalisation.fit([a[0] for a in arrays], [a[1] for a in arrays])
    export_artifacts(model, norm, out, window=window,
                     source={"arch": "lstm_film", "data_digest": "0" * 64})
    return out


def setup_registry(data_dir: Path, backbone: Path) -> None:
    """Migrate a SQLite registry, register the backbone and nine contexts."""
    from registry.services import (
        Bundle,
        Database,
        LocalArtifactStore,
        NewRevision,
        Registry,
        add_revision,
        default_database_url,
        upgrade_database,
    )

    url = default_database_url(data_dir)
    upgrade_database(url)
    db = Database.from_url(url)
    bundle = Bundle.from_dir(backbone)
    spec = bundle.spec
    # The same registration as `tipforce models register MODEL DIR`.
    v = Registry(db, LocalArtifactStore(data_dir / "artifacts")).register_version(
        name=MODEL, bundle=bundle, metadata={"data_digest": "0" * 64}, created_by="bench")
    rng = np.random.default_rng(0)
    with db.write() as session:
        for surface, tool in REGIMES:
            z = np.asarray(spec.z0) + 0.3 * rng.standard_normal(spec.d_z)
            add_revision(session=session, model_version_id=v.id, surface=surface, tool=tool,
                         created_by="bench", new=NewRevision(z=tuple(map(float, z))))
    db.dispose()


def start_server(data_dir: Path, port: int, strategy: str, *, offload: bool | None = None,
                 ws: str = "picows", workers: int = 1) -> subprocess.Popen[bytes]:
    """Start the server process and wait until it answers."""
    import httpx

    env = {**os.environ, "TIPFORCE_DATA_DIR": str(data_dir),
           "TIPFORCE_STREAM_STRATEGY": strategy, "TIPFORCE_RATE_LIMIT_PER_S": "0",
           "TIPFORCE_STREAM_IDLE_TIMEOUT_S": "30"}
    if offload is not None:  # else the server's default: offload when it has several cores
        env["TIPFORCE_STREAM_OFFLOAD"] = "true" if offload else "false"
    proc = subprocess.Popen([sys.executable, __file__, "--port", str(port),
                             "--ws", ws, "--workers", str(workers)], env=env)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/v2/health/live", timeout=1).is_success:
                return proc
        except httpx.HTTPError:
            time.sleep(0.2)
    proc.kill()
    raise RuntimeError("the bench server did not start in 60 s")


def make_app() -> Any:
    """Build the bench server's app (the uvicorn factory of multi-process runs)."""
    from app.main import create_app
    from app.settings import Settings

    return create_app(Settings(), start_jobs=False)


def serve(port: int, ws: str, workers: int = 1) -> None:
    """Run the server (child process)."""
    import logging

    import uvicorn

    logging.basicConfig(level=logging.WARNING)
    gc_log()
    ws = STACKS.get(ws, ws)
    if ws == "granian":
        from granian import Granian
        from granian.constants import Interfaces, Loops

        sys.path.insert(0, str(Path(__file__).parent))
        Granian("stream_server:make_app", factory=True, address="127.0.0.1", port=port,
                interface=Interfaces.ASGI, workers=workers, loop=Loops.uvloop,
                websockets=True, log_enabled=False).serve()
        return
    if workers > 1:  # what `tipforce serve --workers N` runs: one engine per process,
        from app.commands import _multiprocess_environment  # robots split by accept()

        with _multiprocess_environment():  # shared /metrics and live board
            uvicorn.run("app.commands:worker_app", factory=True, workers=workers,
                        host="127.0.0.1", port=port, log_level="warning", ws=ws,
                        ws_max_size=2**22, ws_per_message_deflate=False, access_log=False)
        return
    uvicorn.run(make_app(), host="127.0.0.1", port=port, log_level="warning",
                ws=ws, ws_max_size=2**22, ws_per_message_deflate=False,
                access_log=False)


def server_latency(port: int) -> dict[str, float]:
    """Return the server's own frame times (p50/p99 ms) from its dashboard API."""
    import httpx

    body = httpx.get(f"http://127.0.0.1:{port}/dashboard/api/streams", timeout=10).json()
    latency: dict[str, float] = body["frame_latency_ms"]
    if co := body.get("coalesced_reads"):  # the loop's sleeps between ticks (this process)
        latency["coalesced_sleeps"], latency["kept_awake"] = co["sleeps"], co["kept_awake"]
    # the tick thread's CPU per stepped sample: in ORT's step calls, and in the whole tick
    rows = sum(e["rows"] for e in body["engines"])
    if rows:
        latency["model_us"] = 1e6 * sum(e.get("model_cpu_s", 0) for e in body["engines"]) / rows
        latency["tick_us"] = 1e6 * sum(e.get("tick_cpu_s", 0) for e in body["engines"]) / rows
    # Frames stepped together per tick (one server process's /metrics; with several
    # processes, whichever answered).
    text = httpx.get(f"http://127.0.0.1:{port}/metrics", timeout=10).text
    found = dict(line.split(" ", 1) for line in text.splitlines()
                 if line.startswith("tipforce_stream_tick_frames_"))
    ticks = float(found.get("tipforce_stream_tick_frames_count", "0"))
    if ticks:
        latency["frames_per_tick"] = float(found["tipforce_stream_tick_frames_sum"]) / ticks
    return latency


class HttpProbe:
    """GET /v2/health/live every 1/hz s on one keep-alive connection while the block runs.

    What a dashboard or a health check sees of the server under stream load: with
    coalesced reads, a request that finds the loop asleep waits up to one tick.
    """

    def __init__(self, port: int, hz: float) -> None:
        self.url, self.period = f"http://127.0.0.1:{port}/v2/health/live", 1.0 / hz
        self.ms: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> HttpProbe:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=10)

    def _run(self) -> None:
        import httpx

        with httpx.Client(timeout=5) as client:
            while not self._stop.wait(self.period):
                t0 = time.perf_counter()
                client.get(self.url).raise_for_status()
                self.ms.append(1e3 * (time.perf_counter() - t0))

    def summary(self) -> dict[str, float]:
        """p50 / p99 / max ms and the count of the probe's requests."""
        if not self.ms:
            return {"n": 0}
        p50, p99 = np.percentile(self.ms, [50, 99])
        return {"n": len(self.ms), "p50": float(p50), "p99": float(p99), "max": max(self.ms)}


def main() -> None:
    """Serve (the child process ``start_server`` starts)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--ws", default="picows", help=", ".join(STACKS))
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    serve(args.port, args.ws, args.workers)


if __name__ == "__main__":
    main()
