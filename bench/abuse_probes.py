"""The probes of bench/abuse.py (issue 33), each from a loopback address of its own."""

from __future__ import annotations

import contextlib
import gzip
import io
import json
import socket
import sys
import threading
import uuid
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from abuse_clients import MIB, Server, http, ws_connect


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
