"""HTTP inference latency and throughput against a direct ONNX Runtime call, same run.

The server runs in its own process (`tipforce serve`, SQLite, keep-alive HTTP/1.1 on
loopback); the direct baseline calls the same window graph through
``runtime.onnx_runtime.Runtime`` in this process. The ratio column is HTTP p50 over
direct p50 for the same (B, T): the cost of JSON, HTTP, routing, auth and look-ups.

    python bench/http_infer.py [--requests 300] [--artifacts DIR]

The request bodies are encoded once before timing (the client's JSON encoding is not
the server's overhead). The model is a randomly initialised FiLM LSTM unless
--artifacts names an export (latency does not depend on the weights).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np

MODEL = "bench"


def export_random(out: Path, window: int = 150) -> Path:
    """Export a randomly initialised FiLM LSTM (needs the train extra)."""
    import torch

    from training.data import Normalisation
    from training.export import export_artifacts
    from training.film import FiLMConfig, FiLMModel
    from training.models.lstm import LSTMModel

    torch.manual_seed(0)
    model = FiLMModel(LSTMModel(), FiLMConfig()).eval()
    norm = Normalisation(np.zeros(24, np.float32), np.ones(24, np.float32), 200.0, 100.0)
    export_artifacts(model, norm, out, window=window,
                     source={"arch": "lstm_film", "data_digest": "0" * 64})
    return out


def prepare(data_dir: Path, artifacts: Path) -> str:
    """Migrate a fresh bank in data_dir, register the artifacts, return an admin token."""
    from app.serving.bundle import bundle_from_dir, metadata_from_spec
    from registry import migrate
    from registry.artifacts import LocalArtifactStore
    from registry.config import DB_FILENAME, sqlite_url
    from registry.db import Database
    from registry.keys.service import create_api_key
    from registry.models.service import register_model_version
    from runtime.artifacts import load_spec

    db = Database.from_url(sqlite_url(data_dir / DB_FILENAME))
    migrate.upgrade(db.engine)
    spec = load_spec(artifacts)
    meta = metadata_from_spec(spec, data_digest=str(spec.source.get("data_digest", "0" * 64)),
                              overrides={"extra": {"encoding": "window"}})
    with db.write() as session:
        register_model_version(session=session, store=LocalArtifactStore(data_dir / "artifacts"),
                               name=MODEL, artifacts=bundle_from_dir(artifacts),
                               metadata=meta, created_by="bench")
        _, token = create_api_key(session=session, name="bench", scopes=["admin"],
                                  created_by="bench")
    db.dispose()
    return token


class Server:
    """`tipforce serve` in a child process on a free port."""

    def __init__(self, data_dir: Path, **env: str) -> None:
        from app.background import free_port

        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        environ = {**os.environ, "TIPFORCE_DATA_DIR": str(data_dir),
                   "TIPFORCE_RATE_LIMIT_PER_S": "0", **env}
        environ.pop("TIPFORCE_DATABASE_URL", None)
        self.proc = subprocess.Popen(
            [sys.executable, "-c", "from app.cli import main; main()", "serve", "--port",
             str(self.port),
             "--log-level", "warning"], env=environ, stdout=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.url}/v2/health/ready", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.2)
        self.stop()
        raise RuntimeError("the server did not become ready in 60 s")

    def stop(self) -> None:
        """Terminate the server."""
        self.proc.terminate()
        self.proc.wait(timeout=30)


def body(x: np.ndarray) -> dict[str, Any]:
    """Return httpx arguments of an OIP request for windows x, encoded once up front."""
    from pydantic_core import to_json

    doc = {"inputs": [{"name": "window", "shape": list(x.shape), "datatype": "FP32",
                       "data": x.reshape(-1).tolist()}]}
    return {"content": to_json(doc), "headers": {"Content-Type": "application/json"}}


def percentiles(samples: list[float]) -> tuple[float, float]:
    """Return p50 and p99 in milliseconds."""
    a = np.asarray(samples) * 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def time_direct(artifacts: Path, x: np.ndarray, n: int) -> list[float]:
    """Time the window graph called directly (baseline context), n calls."""
    from runtime.onnx_runtime import Runtime

    rt = Runtime(artifacts)
    ctx = rt.baseline()
    rt.predict(x, ctx)
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        rt.predict(x, ctx)
        out.append(time.perf_counter() - t0)
    return out


def time_http(url: str, x: np.ndarray, n: int) -> list[float]:
    """Time sequential keep-alive HTTP infer calls."""
    payload = body(x)
    out = []
    with httpx.Client(base_url=url, timeout=30) as c:
        c.post(f"/v2/models/{MODEL}/infer", **payload).raise_for_status()
        for _ in range(n):
            t0 = time.perf_counter()
            c.post(f"/v2/models/{MODEL}/infer", **payload).raise_for_status()
            out.append(time.perf_counter() - t0)
    return out


def throughput(url: str, x: np.ndarray, seconds: float, threads: int) -> float:
    """Return requests per second with ``threads`` concurrent keep-alive clients."""
    payload = body(x)
    counts = [0] * threads
    stop = time.monotonic() + seconds

    def work(i: int) -> None:
        with httpx.Client(base_url=url, timeout=30) as c:
            while time.monotonic() < stop:
                c.post(f"/v2/models/{MODEL}/infer", **payload).raise_for_status()
                counts[i] += 1

    ts = [threading.Thread(target=work, args=(i,)) for i in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    return sum(counts) / seconds


def main() -> None:
    """Run the benchmark and print the table."""
    from rich.console import Console
    from rich.table import Table

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=300)
    ap.add_argument("--seconds", type=float, default=5.0, help="throughput run length")
    ap.add_argument("--artifacts", type=Path, default=None)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        artifacts = args.artifacts or export_random(root / "export")
        prepare(root / "data", artifacts)
        server = Server(root / "data")
        try:
            table = Table(title=f"HTTP infer vs direct ONNX Runtime ({os.cpu_count()} CPUs, "
                                f"{args.requests} requests each, same run)")
            for col in ("B", "T", "direct p50 ms", "HTTP p50 ms", "HTTP p99 ms",
                        "overhead ratio (p50)", "req/s (2 clients)", "windows/s"):
                table.add_column(col, justify="right")
            rng = np.random.default_rng(0)
            for B, T in ((1, 64), (1, 150), (16, 150), (64, 150)):
                x = rng.normal(size=(B, T, 24)).astype(np.float32)
                d50, _ = percentiles(time_direct(artifacts, x, args.requests))
                h50, h99 = percentiles(time_http(server.url, x, args.requests))
                rps = throughput(server.url, x, args.seconds, threads=2)
                table.add_row(str(B), str(T), f"{d50:.3f}", f"{h50:.3f}", f"{h99:.3f}",
                              f"{h50 / d50:.1f}×", f"{rps:.0f}", f"{rps * B:.0f}")
            Console().print(table)
        finally:
            server.stop()


if __name__ == "__main__":
    main()
