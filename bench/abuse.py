"""Hostile-input probes (issue 33) against a served app, with a robot and a health check running.

Starts `tipforce serve` in a child process (SQLite, a randomly initialised FiLM LSTM, the
default limits and budgets), then replays the probes of issue 33, bounded so the whole run
takes a minute or two, while two well-behaved clients run from their own loopback
addresses: a health check (`GET /v2/health/live` every 20 ms) and a robot with a read key
streaming 10-sample frames at 30 frames/s. Each probe comes from an address of its own
(127.0.0.x), so one probe's budget is not another's. Prints one row per probe (what was
sent, the statuses seen, the documented one), the server's RSS before / peak / after, the
p99 of the health check and of the robot's round trips (late: over the 33 ms frame period),
whether any answer was a 5xx or held a traceback, and how much the server logged.

    python bench/abuse.py [--artifacts DIR] [--scale 1.0]

``--scale`` shrinks or grows the probes' sizes and counts (1.0: the sizes of the issue,
bounded: 61 MiB JSON bombs, 5·10⁶-row Parquet, 10⁶-column CSV, 300 stream opens, 4,000
requests with a fresh Authorization header, 1,500 unimplemented gRPC calls).
"""

from __future__ import annotations

import argparse
import contextlib
import gzip
import io
import json
import multiprocessing
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from http_infer import MODEL, export_random, prepare

DEMO_MODEL = "tipforce-lstm"  # what `tipforce demo` registers (as @production)

MIB = 1024 * 1024


# --- the server ---------------------------------------------------------------------------
class Server:
    """`tipforce serve` or `tipforce demo` in a child process, its log in a file, its RSS
    sampled."""

    def __init__(self, data_dir: Path, log: Path, *, demo: bool = False) -> None:
        from app.background import free_port

        self.port, self.grpc_port = free_port(), free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log_path = log
        environ = {**os.environ, "TIPFORCE_DATA_DIR": str(data_dir)}
        environ.pop("TIPFORCE_DATABASE_URL", None)
        ports = ["--port", str(self.port), "--grpc-port", str(self.grpc_port)]
        command = (["demo", "--minutes", "0.2", "--epochs", "2", "--data-dir", str(data_dir),
                    *ports] if demo else ["serve", *ports, "--log-level", "warning"])
        self._log = log.open("wb")
        self.proc = subprocess.Popen(
            [sys.executable, "-c", "from app.cli import main; main()", *command],
            env={**environ, "COLUMNS": "200"}, stdout=self._log, stderr=subprocess.STDOUT)
        self.key = self._wait_demo() if demo else self._wait_ready()
        self.rss_peak = self.rss()
        self._sampling = True
        self._sampler = threading.Thread(target=self._sample, daemon=True)
        self._sampler.start()

    def _wait_ready(self, timeout_s: float = 90) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and self.proc.poll() is None:
            try:
                if httpx.get(f"{self.url}/v2/health/ready", timeout=1).status_code == 200:
                    return ""
            except httpx.HTTPError:
                time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"the server did not become ready:\n{self.log_path.read_text()}")

    def _wait_demo(self, timeout_s: float = 900) -> str:
        """Wait for the demo's set-up (simulate, train, adapt); return its admin key."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and self.proc.poll() is None:
            text = self.log_path.read_text(errors="replace")
            if "Ctrl-C stops the server" in text:
                return next(line.split()[2] for line in text.splitlines()
                            if line.startswith("API key"))
            time.sleep(1)
        self.stop()
        raise RuntimeError(f"the demo did not start serving:\n{self.log_path.read_text()}")

    def rss(self) -> int:
        """Return the server's resident set size in bytes."""
        for line in Path(f"/proc/{self.proc.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
        return 0

    def _sample(self) -> None:
        while self._sampling:
            self.rss_peak = max(self.rss_peak, self.rss())
            time.sleep(0.02)

    def log_bytes(self) -> int:
        """Return how much the server has logged so far."""
        self._log.flush()
        return self.log_path.stat().st_size

    def stop(self) -> None:
        """Stop sampling and terminate the server."""
        self._sampling = False
        self.proc.terminate()
        self.proc.wait(timeout=30)
        self._log.close()


# --- well-behaved clients -----------------------------------------------------------------
def http(url: str, source: str, timeout: float = 60) -> httpx.Client:
    """Return an HTTP client whose requests leave from ``source`` (a loopback address)."""
    return httpx.Client(base_url=url, timeout=timeout,
                        transport=httpx.HTTPTransport(local_address=source))


def ws_connect(url: str, model: str, source: str,
               headers: dict[str, str] | None = None) -> Any:
    """Open a stream socket on ``model`` from ``source``."""
    from websockets.sync.client import connect

    from client.stream import stream_url

    target = stream_url(url, model)
    host, port = target.split("//", 1)[1].split("/", 1)[0].split(":")
    sock = socket.create_connection((host, int(port)), source_address=(source, 0))
    return connect(target, sock=sock, additional_headers=headers, max_size=2**24,
                   compression=None, open_timeout=20)


@dataclass
class Watch:
    """The concurrent health check and robot: their latencies while the probes run."""

    url: str
    model: str
    key: str
    health_ms: list[float] = field(default_factory=list)
    health_at: list[float] = field(default_factory=list)
    robot_at: list[float] = field(default_factory=list)
    health_codes: Counter[int] = field(default_factory=Counter)
    robot_ms: list[float] = field(default_factory=list)
    robot_errors: list[str] = field(default_factory=list)
    running: bool = True

    def start(self) -> list[threading.Thread]:
        """Start both clients in threads."""
        threads = [threading.Thread(target=self._health, daemon=True),
                   threading.Thread(target=self._robot, daemon=True)]
        for t in threads:
            t.start()
        return threads

    def _health(self) -> None:
        with http(self.url, "127.0.0.2", timeout=10) as c:
            while self.running:
                start = time.perf_counter()
                try:
                    code = c.get("/v2/health/live").status_code
                except httpx.HTTPError as exc:
                    code = 0
                    self.robot_errors.append(f"health: {type(exc).__name__}")
                self.health_ms.append(1e3 * (time.perf_counter() - start))
                self.health_at.append(start)
                self.health_codes[code] += 1
                time.sleep(0.02)

    def _robot(self) -> None:
        from client.wire import decode_estimates, encode_binary

        rows = np.zeros((10, 24), np.float32)
        try:
            with ws_connect(self.url, self.model, "127.0.0.3",
                            {"Authorization": f"Bearer {self.key}"}) as ws:
                ws.send(json.dumps({"type": "open", "label": "robot"}))
                opened = json.loads(ws.recv(timeout=20))
                if opened.get("type") != "opened":
                    self.robot_errors.append(f"open: {opened}")
                    return
                seq, next_at = 0, time.perf_counter()
                while self.running:
                    start = time.perf_counter()
                    ws.send(encode_binary(seq, rows))
                    answer = ws.recv(timeout=10)
                    if isinstance(answer, str):
                        self.robot_errors.append(answer[:120])
                    else:
                        decode_estimates(answer)
                    self.robot_ms.append(1e3 * (time.perf_counter() - start))
                    self.robot_at.append(start)
                    seq += 1
                    next_at += 1 / 30
                    time.sleep(max(0.0, next_at - time.perf_counter()))
        except Exception as exc:  # a bench: report, never hide
            self.robot_errors.append(f"robot: {type(exc).__name__}: {exc}")


def watch_in_child(url: str, model: str, key: str, stop: Any, results: Any) -> None:
    """Run the health check and the robot in this (child) process until ``stop`` is set.

    A process of their own: the probes' own work in the bench (building 57 MiB bodies,
    sending them) must not stall the well-behaved clients and pass for server latency.
    """
    watch = Watch(url, model, key)
    threads = watch.start()
    stop.wait()
    watch.running = False
    for t in threads:
        t.join(timeout=15)
    results.send(watch)


# --- the probes ---------------------------------------------------------------------------
@dataclass
class Row:
    """One probe: what it sent, the statuses seen, the documented answer, and the time."""

    probe: str
    expected: str
    seen: Counter[str]
    seconds: float
    ok: bool
    bodies: list[str] = field(default_factory=list)
    window: tuple[float, float] = (0.0, 0.0)  # perf_counter at its start and end
    rss_peak: int = 0


Probe = Callable[["Bench"], tuple[Counter[str], list[str]]]


@dataclass
class Bench:
    """What the probes need: the server, a write key, a read key and the scale."""

    server: Server
    model: str
    writer: str
    reader: str
    scale: float
    address: int = 10
    payloads: dict[str, bytes] = field(default_factory=dict)

    def prebuild(self) -> None:
        """Build the large bodies before the watchers start: building them costs the
        bench's CPU, which on a small machine would pass for server latency."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        head = b'{"inputs": [{"name": "window", "shape": [1, 150, 24], "datatype": "FP32", '
        self.payloads["bomb"] = gzip.compress(
            head + b'"data": [' + b"0," * (self.n(61 * MIB) // 2) + b'0]}]}', 9)
        self.payloads["57"] = head + b'"data": [' + b"0," * (self.n(57 * MIB) // 2) + b'0]}]}'
        buf = io.BytesIO()
        pq.write_table(pa.table({"t": np.zeros(self.n(5_000_000))}), buf)
        self.payloads["parquet"] = buf.getvalue()
        n = self.n(1_000_000)
        self.payloads["csv"] = (",".join(f"c{i}" for i in range(n)).encode() + b"\n"
                                + b"0," * (n - 1) + b"0\n")
        self.payloads["30"] = b"0" * self.n(30 * MIB)

    def source(self) -> str:
        """Return a loopback address no earlier probe used."""
        self.address += 1
        return f"127.0.0.{self.address}"

    @property
    def infer(self) -> str:
        """Return the model's infer path."""
        return f"/v2/models/{self.model}/infer"

    def n(self, count: float) -> int:
        """Return a count scaled by --scale (at least 1)."""
        return max(1, int(count * self.scale))


def _statuses(responses: list[httpx.Response]) -> tuple[Counter[str], list[str]]:
    return Counter(str(r.status_code) for r in responses), [r.text[:2000] for r in responses]


def json_bomb(b: Bench) -> tuple[Counter[str], list[str]]:
    """61 KiB of gzip that inflates to 61 MiB of JSON values."""
    with http(b.server.url, b.source()) as c:
        return _statuses([c.post(b.infer, content=b.payloads["bomb"], headers={
            "Content-Encoding": "gzip", "Content-Type": "application/json"})])


def three_bodies(b: Bench) -> tuple[Counter[str], list[str]]:
    """Three concurrent 57 MiB JSON bodies."""
    doc = b.payloads["57"]
    out: list[httpx.Response] = []

    def send() -> None:
        with http(b.server.url, b.source()) as c:
            out.append(c.post(b.infer, content=doc,
                              headers={"Content-Type": "application/json"}))

    threads = [threading.Thread(target=send) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return _statuses(out)


def _adapt(b: Bench, name: str, data: bytes, key: str | None) -> httpx.Response:
    headers = {"Authorization": f"Bearer {key}"} if key else {}
    with http(b.server.url, b.source()) as c:
        return c.post("/adaptations", headers=headers,
                      data={"model": b.model, "surface": "wood", "tool": "soft"},
                      files=[("trials", (name, data, "application/octet-stream"))])


def parquet_rows(b: Bench) -> tuple[Counter[str], list[str]]:
    """A small Parquet file of 5·10⁶ rows, with a write key."""
    return _statuses([_adapt(b, "rows.parquet", b.payloads["parquet"], b.writer)])


def csv_columns(b: Bench) -> tuple[Counter[str], list[str]]:
    """A CSV whose header has 10⁶ columns, with a write key."""
    return _statuses([_adapt(b, "wide.csv", b.payloads["csv"], b.writer)])


def upload_without_key(b: Bench) -> tuple[Counter[str], list[str]]:
    """A 30 MiB multipart upload without a key."""
    return _statuses([_adapt(b, "big.csv", b.payloads["30"], None)])


def _chunks(total: int) -> Iterator[bytes]:
    yield (b'--xx\r\nContent-Disposition: form-data; name="trials"; filename="big.csv"\r\n'
           b"Content-Type: text/csv\r\n\r\n")
    sent = 0
    while sent < total:
        yield b"0" * MIB
        sent += MIB


def chunked_upload(b: Bench) -> tuple[Counter[str], list[str]]:
    """A 200 MB chunked upload, with a write key and without one."""
    headers = {"Content-Type": "multipart/form-data; boundary=xx"}
    out = []
    for key in (b.writer, None):
        auth = {"Authorization": f"Bearer {key}"} if key else {}
        with http(b.server.url, b.source()) as c:
            try:
                out.append(c.post("/adaptations", content=_chunks(b.n(200_000_000)),
                                  headers={**headers, **auth}))
            except httpx.HTTPError as exc:  # the server answered and closed mid-upload
                return Counter({type(exc).__name__: 1}), []
    return _statuses(out)


def stream_lockout(b: Bench) -> tuple[Counter[str], list[str]]:
    """300 anonymous stream opens from one address, then a keyed and a new address's open."""
    from websockets.exceptions import ConnectionClosed

    seen: Counter[str] = Counter()
    source = b.source()
    with contextlib.ExitStack() as held:
        for _ in range(b.n(300)):
            ws = held.enter_context(ws_connect(b.server.url, b.model, source))
            ws.send(json.dumps({"type": "open"}))
            answer = json.loads(ws.recv(timeout=20))
            if answer["type"] == "opened":
                seen["opened"] += 1
                continue
            try:
                ws.recv(timeout=10)
            except ConnectionClosed as closed:
                seen[f"closed {closed.rcvd.code if closed.rcvd else '?'}"] += 1
        for label, where, headers in (("keyed robot", b.source(),
                                       {"Authorization": f"Bearer {b.reader}"}),
                                      ("other address", b.source(), None)):
            with ws_connect(b.server.url, b.model, where, headers) as ws:
                ws.send(json.dumps({"type": "open"}))
                seen[f"{label}: {json.loads(ws.recv(timeout=20))['type']}"] += 1
    return seen, []


def header_bypass(b: Bench) -> tuple[Counter[str], list[str]]:
    """4,000 GETs (4 threads) from one address, with a fresh `Authorization: Basic <n>` each."""
    seen: Counter[str] = Counter()
    source = b.source()

    def get() -> None:
        with http(b.server.url, source) as c:
            for _ in range(b.n(1000)):
                seen[str(c.get("/v2/health/live", headers={
                    "Authorization": f"Basic {uuid.uuid4().hex}"}).status_code)] += 1

    threads = [threading.Thread(target=get) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return seen, []


def metric_names(b: Bench) -> tuple[Counter[str], list[str]]:
    """2,000 infers to random model names; /metrics size before and after."""
    seen: Counter[str] = Counter()
    with http(b.server.url, b.source()) as c:
        before = len(c.get("/metrics").content)
        doc = {"inputs": [{"name": "window", "shape": [1, 1, 24], "datatype": "FP32",
                           "data": [0.0] * 24}]}
        for _ in range(b.n(2000)):
            seen[str(c.post(f"/v2/models/x{uuid.uuid4().hex[:10]}/infer",
                            json=doc).status_code)] += 1
        after = len(c.get("/metrics").content)
    seen[f"/metrics {before // 1024}→{after // 1024} KiB"] += 1
    return seen, []


def odd_digits(b: Bench) -> tuple[Counter[str], list[str]]:
    """Odd digits: the binary header length '\\xb2', context_id '²', '٣' and 10³⁰ (REST)."""
    doc = json.dumps({"inputs": [{"name": "window", "shape": [1, 150, 24],
                                  "datatype": "FP32", "data": [0.0] * 3600}]}).encode()
    out = []
    with http(b.server.url, b.source()) as c:
        out.append(c.post(b.infer, content=doc, headers={
            "Inference-Header-Content-Length": b"\xb2", "Content-Type": "application/json"}))
        for cid in ("²", "٣", 10**30):
            body = json.loads(doc)
            body["parameters"] = {"context_id": cid}
            out.append(c.post(b.infer, json=body))
    return _statuses(out)


def stream_digits(b: Bench) -> tuple[Counter[str], list[str]]:
    """A stream opened with context_id 10³⁰, then '²'."""
    seen: Counter[str] = Counter()
    with ws_connect(b.server.url, b.model, b.source()) as ws:
        for cid in (10**30, "²"):
            ws.send(json.dumps({"type": "open", "context_id": cid}))
            answer = json.loads(ws.recv(timeout=20))
            seen[f"{answer['type']} {answer.get('code', '')}".strip()] += 1
    return seen, []


def grpc_unimplemented(b: Bench) -> tuple[Counter[str], list[str]]:
    """1,500 anonymous calls of an unimplemented gRPC method; and context_id '²'."""
    import grpc
    from tritonclient.grpc import service_pb2 as pb
    from tritonclient.grpc import service_pb2_grpc as pb_grpc

    seen: Counter[str] = Counter()
    logged = b.server.log_bytes()
    with grpc.insecure_channel(f"127.0.0.1:{b.server.grpc_port}") as channel:
        stub = pb_grpc.GRPCInferenceServiceStub(channel)
        for _ in range(b.n(1500)):
            try:
                stub.RepositoryModelLoad(pb.RepositoryModelLoadRequest(model_name="x"))
                seen["OK"] += 1
            except grpc.RpcError as exc:
                seen[exc.code().name] += 1
    seen[f"logged {b.server.log_bytes() - logged} B"] += 1
    return seen, []


def fragments(b: Bench) -> tuple[Counter[str], list[str]]:
    """20 sockets each sending an unfinished 15 MiB fragment; one text frame not UTF-8."""
    import struct

    seen: Counter[str] = Counter()
    host, port = b.server.url.removeprefix("http://").split(":")

    def handshake() -> socket.socket:
        s = socket.create_connection((host, int(port)), timeout=20,
                                     source_address=(b.source(), 0))
        s.sendall(f"GET /v2/models/{b.model}/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket"
                  "\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                  "Sec-WebSocket-Version: 13\r\n\r\n".encode())
        got = b""
        while b"\r\n\r\n" not in got:
            got += s.recv(4096)
        return s

    def frame(opcode: int, payload: bytes, fin: bool) -> bytes:
        head = bytes([(0x80 if fin else 0) | opcode])
        n = len(payload)
        head += (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n)
                 if n < 65536 else bytes([0x80 | 127]) + struct.pack(">Q", n))
        return head + b"\0\0\0\0" + payload

    def close_code(s: socket.socket) -> str:
        data = b""
        try:
            while True:
                chunk = s.recv(65536)
                if not chunk:
                    return "dropped"
                data += chunk
                at = data.find(b"\x88")
                if at >= 0 and len(data) >= at + 4:
                    return f"closed {struct.unpack('>H', data[at + 2:at + 4])[0]}"
        except OSError as exc:
            return type(exc).__name__

    payload = b"\0" * b.n(15 * MIB)
    for _ in range(b.n(20)):
        with handshake() as s:
            with contextlib.suppress(OSError):  # the server may close before the end
                s.sendall(frame(0x2, payload, fin=False))
            seen[close_code(s)] += 1
    with handshake() as s:
        s.sendall(frame(0x1, b"\xff\xfe", fin=True))
        seen[f"not UTF-8: {close_code(s)}"] += 1
    return seen, []


PROBES: list[tuple[str, Probe, str, Callable[[Counter[str]], bool]]] = [
    ("gzip JSON bomb (61 KiB → 61 MiB)", json_bomb, "413", lambda s: set(s) == {"413"}),
    ("3 × 57 MiB JSON at once", three_bodies, "413", lambda s: set(s) == {"413"}),
    ("Parquet 5·10⁶ rows (write key)", parquet_rows, "413", lambda s: set(s) == {"413"}),
    ("CSV 10⁶ columns (write key)", csv_columns, "422", lambda s: set(s) == {"422"}),
    ("30 MiB multipart, no key", upload_without_key, "401", lambda s: set(s) == {"401"}),
    ("200 MB chunked: key / no key", chunked_upload, "413, 401",
     lambda s: s == Counter({"413": 1, "401": 1})),
    ("300 anonymous stream opens", stream_lockout, "64 opened, rest 1013; others open",
     lambda s: s["opened"] <= 64 and s["keyed robot: opened"] == 1
     and s["other address: opened"] == 1),
    ("4,000 GETs, fresh Basic header", header_bypass, "429 after the burst",
     lambda s: s["429"] > 0),
    ("2,000 infers, random names", metric_names, "404; /metrics bounded",
     lambda s: set(k for k in s if not k.startswith("/")) <= {"404", "429"}),
    ("odd digits (REST)", odd_digits, "400", lambda s: set(s) == {"400"}),
    ("odd digits (stream open)", stream_digits, "error bad_open",
     lambda s: set(s) == {"error bad_open"}),
    ("1,500 unimplemented gRPC calls", grpc_unimplemented,
     "UNIMPLEMENTED, then RESOURCE_EXHAUSTED",
     lambda s: s["RESOURCE_EXHAUSTED"] + s["UNIMPLEMENTED"] == sum(
         v for k, v in s.items() if not k.startswith("logged"))),
    ("20 × unfinished 15 MiB fragment", fragments, "1009; not UTF-8: 1007",
     lambda s: s["closed 1009"] == sum(v for k, v in s.items() if k.startswith("closed"))
     and s["not UTF-8: closed 1007"] == 1),
]


def _within(values: list[float], at: list[float], window: tuple[float, float]
            ) -> list[float]:
    """Return the samples taken while a probe ran."""
    return [v for v, t in zip(values, at, strict=False) if window[0] <= t <= window[1]]


def p99(values: list[float]) -> float:
    """Return the 99th percentile (nan when empty)."""
    return float(np.percentile(values, 99)) if values else float("nan")


def main() -> None:
    """Run the probes and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--target", choices=("serve", "demo"), default="serve",
                    help="`tipforce serve` with a random model, or `tipforce demo` (it "
                         "simulates, trains for 0.2 min and adapts before serving)")
    ap.add_argument("--artifacts", type=Path, help="an export (default: a random FiLM LSTM)")
    ap.add_argument("--scale", type=float, default=1.0, help="probe sizes and counts × this")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="tipforce-abuse-") as tmp:
        root = Path(tmp)
        if args.target == "demo":
            server = Server(root / "data", root / "server.log", demo=True)
            model, writer = DEMO_MODEL, server.key
            reader = writer  # the demo prints one admin key
        else:
            model, (writer, reader) = MODEL, _serve_keys(root, args.artifacts)
            server = Server(root / "data", root / "server.log")
        spawn = multiprocessing.get_context("spawn")
        stop, (results, child_end) = spawn.Event(), spawn.Pipe(duplex=False)
        watcher = spawn.Process(target=watch_in_child,
                                args=(server.url, model, reader, stop, child_end))
        try:
            bench = Bench(server=server, model=model, writer=writer, reader=reader,
                          scale=args.scale)
            bench.prebuild()
            watcher.start()
            time.sleep(6)  # the watcher started, its robot's stream open, the model loaded
            rss_before = server.rss_peak = server.rss()
            log_start = server.log_bytes()
            rows = [run_probe(bench, *p) for p in PROBES]
            time.sleep(3)  # settle
            rss_after = server.rss()
            stop.set()
            watch: Watch = results.recv()
            watcher.join(timeout=30)
        finally:
            stop.set()
            server.stop()
        log = server.log_path.read_bytes()[log_start:].decode(errors="replace")
        print(f"\ntarget: tipforce {args.target}")
        report(rows, watch, rss_before, server.rss_peak, rss_after, log)


def _serve_keys(root: Path, artifacts: Path | None) -> tuple[str, str]:
    """Register a model for `tipforce serve`; return an admin and a read key."""
    from registry.config import DB_FILENAME, sqlite_url
    from registry.services import Database, LocalArtifactStore, Registry

    writer = prepare(root / "data", artifacts or export_random(root / "export"))
    db = Database.from_url(sqlite_url(root / "data" / DB_FILENAME))
    reader = Registry(db, LocalArtifactStore(root / "data" / "artifacts")).create_api_key(
        name="robot", scopes=["read"], created_by="bench")[1]
    db.dispose()
    return writer, reader


def run_probe(bench: Bench, name: str, probe: Probe, expected: str,
              check: Callable[[Counter[str]], bool]) -> Row:
    """Run one probe; its RSS peak and time window go in its row."""
    server = bench.server
    start = time.perf_counter()
    peak, server.rss_peak = server.rss_peak, server.rss()
    try:
        seen, bodies = probe(bench)
    except Exception as exc:  # a bench: report the probe that broke, go on
        seen, bodies = Counter({f"{type(exc).__name__}: {exc}"[:60]: 1}), []
    end = time.perf_counter()
    row = Row(name, expected, seen, end - start, check(seen), bodies, (start, end),
              server.rss_peak)
    server.rss_peak = max(peak, server.rss_peak)
    print(f"  {name}: {dict(seen)}", flush=True)
    return row


def report(rows: list[Row], watch: Watch, before: int, peak: int, after: int,
           log: str) -> None:
    """Print the table and the verdict lines."""
    print(f"\n{'probe':<34} {'documented':<36} {'ok':<3} {'s':>5} {'RSS':>5} "
          f"{'health':>6} {'robot':>6}  seen")
    print(f"{'':<34} {'':<36} {'':<3} {'':>5} {'peak':>5} {'p99 ms':>6} {'p99 ms':>6}")
    for r in rows:
        seen = ", ".join(f"{k}×{v}" for k, v in r.seen.items())
        health = p99(_within(watch.health_ms, watch.health_at, r.window))
        robot = p99(_within(watch.robot_ms, watch.robot_at, r.window))
        print(f"{r.probe:<34} {r.expected:<36} {'✓' if r.ok else '✗':<3} "
              f"{r.seconds:5.1f} {(r.rss_peak - before) / MIB:+5.0f} {health:6.1f} "
              f"{robot:6.1f}  {seen}")
    five = sum(v for r in rows for k, v in r.seen.items() if k.startswith("5"))
    traceback = any("Traceback" in b for r in rows for b in r.bodies)
    late = sum(ms > 1000 / 30 for ms in watch.robot_ms)
    print(f"\nRSS before {before / MIB:.0f} MiB, peak {peak / MIB:.0f} MiB "
          f"(+{(peak - before) / MIB:.0f}), after {after / MIB:.0f} MiB "
          f"({(after - before) / MIB:+.0f})")
    print(f"health check: {len(watch.health_ms)} GETs, p99 {p99(watch.health_ms):.1f} ms, "
          f"max {max(watch.health_ms, default=float('nan')):.1f} ms, "
          f"statuses {dict(watch.health_codes)}")
    print(f"robot stream: {len(watch.robot_ms)} frames, p99 {p99(watch.robot_ms):.1f} ms, "
          f"{late} late (> 33 ms), errors {watch.robot_errors[:3]}")
    print(f"5xx answers: {five}; traceback in an answer: {traceback}; server log "
          f"{len(log.encode())} B, tracebacks in it: {log.count('Traceback')}, ERROR lines: "
          f"{sum('ERROR' in line for line in log.splitlines())}")
    kinds = Counter(line[24:90] for line in log.splitlines() if line[:2] == "20")
    for text, count in kinds.most_common(8):
        print(f"  log ×{count}: {text}")


if __name__ == "__main__":
    main()
