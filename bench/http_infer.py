"""OIP inference latency (HTTP JSON, HTTP binary, gRPC) against direct ONNX Runtime, same run.

The server runs in its own process (`tipforce serve`, SQLite, keep-alive HTTP/1.1 on
loopback, OIP gRPC on its own port); the direct baseline calls the same window graph
through ``runtime.onnx_runtime.Runtime`` in this process. Each ratio is a protocol's p50
over direct p50 for the same (B, T): the cost of encoding, HTTP/gRPC, routing, auth and
look-ups. Three encodings of the same request:

* JSON: the tensor as JSON numbers, JSON outputs;
* binary: the OIP binary tensor extension both ways (``Inference-Header-Content-Length``,
  ``binary_data_size``, ``binary_data_output``), as tritonclient sends by default;
* gRPC: ``ModelInfer`` with ``raw_input_contents`` (answers ``raw_output_contents``).

    python bench/http_infer.py [--requests 300] [--artifacts DIR]

The request bodies are encoded once before timing (the client's encoding is not the
server's overhead); answers are decoded to numpy inside the timing. The model is a
randomly initialised FiLM LSTM unless --artifacts names an export (latency does not
depend on the weights).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import grpc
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
    from registry.config import DB_FILENAME, sqlite_url
    from registry.services import (
        Bundle,
        Database,
        LocalArtifactStore,
        Registry,
        upgrade_database,
    )

    url = sqlite_url(data_dir / DB_FILENAME)
    upgrade_database(url)
    db = Database.from_url(url)
    registry = Registry(db, LocalArtifactStore(data_dir / "artifacts"))
    # The same registration as `tipforce models register MODEL DIR` (data_digest from the
    # exporter's source); contexts here are fitted on fresh windows.
    registry.register_version(name=MODEL, bundle=Bundle.from_dir(artifacts),
                              metadata={"extra": {"encoding": "window"}}, created_by="bench")
    _, token = registry.create_api_key(name="bench", scopes=["admin"], created_by="bench")
    db.dispose()
    return token


class Server:
    """`tipforce serve` in a child process on a free port."""

    def __init__(self, data_dir: Path, **env: str) -> None:
        from app.background import free_port

        self.port, self.grpc_port = free_port(), free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        environ = {**os.environ, "TIPFORCE_DATA_DIR": str(data_dir),
                   "TIPFORCE_RATE_LIMIT_PER_S": "0", **env}
        environ.pop("TIPFORCE_DATABASE_URL", None)
        self.proc = subprocess.Popen(
            [sys.executable, "-c", "from app.cli import main; main()", "serve", "--port",
             str(self.port), "--grpc-port", str(self.grpc_port),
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


HEADER = "Inference-Header-Content-Length"


def body(x: np.ndarray, binary: bool = False) -> dict[str, Any]:
    """Return httpx arguments of an OIP request for windows x, encoded once up front."""
    from pydantic_core import to_json

    if not binary:
        doc = {"inputs": [{"name": "window", "shape": list(x.shape), "datatype": "FP32",
                           "data": x.reshape(-1).tolist()}]}
        return {"content": to_json(doc), "headers": {"Content-Type": "application/json"}}
    raw = x.astype("<f4").tobytes()
    header = to_json({"parameters": {"binary_data_output": True}, "inputs": [
        {"name": "window", "shape": list(x.shape), "datatype": "FP32",
         "parameters": {"binary_data_size": len(raw)}}]})
    return {"content": header + raw, "headers": {"Content-Type": "application/octet-stream",
                                                 HEADER: str(len(header))}}


def decode(r: httpx.Response) -> np.ndarray:
    """Return force_adc from a JSON or binary answer (part of what a client pays)."""
    r.raise_for_status()
    n = r.headers.get(HEADER)
    if n is None:
        return np.asarray(r.json()["outputs"][0]["data"], np.float32)
    doc = json.loads(r.content[:int(n)])
    size = doc["outputs"][0]["parameters"]["binary_data_size"]
    return np.frombuffer(r.content[int(n):int(n) + size], "<f4")


def percentiles(samples: list[float]) -> tuple[float, float]:
    """Return p50 and p99 in milliseconds."""
    a = np.asarray(samples) * 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


Call = Callable[[], object]


def direct_call(artifacts: Path, x: np.ndarray) -> Call:
    """Return one call of the window graph directly (baseline context)."""
    from runtime.onnx_runtime import Runtime

    rt = Runtime(artifacts)
    ctx = rt.baseline()
    return lambda: rt.predict(x, ctx)


def http_call(client: httpx.Client, x: np.ndarray, binary: bool = False) -> Call:
    """Return one keep-alive HTTP infer call (JSON or binary tensors), answer decoded."""
    payload = body(x, binary)
    return lambda: decode(client.post(f"/v2/models/{MODEL}/infer", **payload))


def grpc_call(channel: Any, x: np.ndarray) -> Call:
    """Return one ModelInfer call (raw input and output contents), answer decoded."""
    from tritonclient.grpc import service_pb2 as pb
    from tritonclient.grpc import service_pb2_grpc as pb_grpc

    request = pb.ModelInferRequest(model_name=MODEL, raw_input_contents=[x.tobytes()])
    request.inputs.add(name="window", datatype="FP32", shape=list(x.shape))
    infer = pb_grpc.GRPCInferenceServiceStub(channel).ModelInfer
    return lambda: np.frombuffer(infer(request).raw_output_contents[0], "<f4")


def interleaved(calls: dict[str, Call], n: int) -> dict[str, list[float]]:
    """Time n rounds of one call of each kind, in turn, so all see the same machine load.

    On a shared machine the load changes by the second; timing the kinds one after the
    other made ratios wander (even below 1×). Rounds pair the samples instead.
    """
    out: dict[str, list[float]] = {k: [] for k in calls}
    for call in calls.values():
        call()  # warm-up: sessions, connections, caches
    for _ in range(n):
        for kind, call in calls.items():
            t0 = time.perf_counter()
            call()
            out[kind].append(time.perf_counter() - t0)
    return out


def throughput(url: str, x: np.ndarray, seconds: float, threads: int,
               binary: bool = False) -> float:
    """Return requests per second with ``threads`` concurrent keep-alive clients."""
    payload = body(x, binary)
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
        # Declared window 64: every shape below has T >= it (the server refuses shorter).
        artifacts = args.artifacts or export_random(root / "export", window=64)
        prepare(root / "data", artifacts)
        server = Server(root / "data")
        try:
            table = Table(title=f"OIP infer vs direct ONNX Runtime ({os.cpu_count()} CPUs, "
                                f"{args.requests} requests each, same run)")
            for col in ("B", "T", "direct p50 ms", "encoding", "p50 ms", "p99 ms",
                        "ratio (p50)", "req/s (2 clients)", "windows/s"):
                table.add_column(col, justify="right")
            rng = np.random.default_rng(0)
            limit = [("grpc.max_receive_message_length", 64 << 20),
                     ("grpc.max_send_message_length", 64 << 20)]
            with httpx.Client(base_url=server.url, timeout=30) as client, \
                    grpc.insecure_channel(f"127.0.0.1:{server.grpc_port}",
                                          options=limit) as channel:
                for B, T in ((1, 64), (1, 150), (16, 150), (64, 150)):
                    x = rng.normal(size=(B, T, 24)).astype(np.float32)
                    rows = interleaved({"direct": direct_call(artifacts, x),
                                        "JSON": http_call(client, x),
                                        "binary": http_call(client, x, binary=True),
                                        "gRPC": grpc_call(channel, x)}, args.requests)
                    d50, _ = percentiles(rows.pop("direct"))
                    for i, (encoding, samples) in enumerate(rows.items()):
                        p50, p99 = percentiles(samples)
                        rps = None if encoding == "gRPC" else throughput(
                            server.url, x, args.seconds, threads=2,
                            binary=encoding == "binary")
                        table.add_row(str(B) if i == 0 else "", str(T) if i == 0 else "",
                                      f"{d50:.3f}" if i == 0 else "", encoding, f"{p50:.3f}",
                                      f"{p99:.3f}", f"{p50 / d50:.2f}×",
                                      "" if rps is None else f"{rps:.0f}",
                                      "" if rps is None else f"{rps * B:.0f}")
                    table.add_section()
            Console(width=130).print(table)
        finally:
            server.stop()


if __name__ == "__main__":
    main()
