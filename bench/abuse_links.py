"""The probes of bench/abuse.py on connections: stream opens, headers, names, digits, gRPC,
WebSocket fragments."""

from __future__ import annotations

import contextlib
import json
import socket
import sys
import threading
import uuid
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from abuse_clients import MIB, http, ws_connect
from abuse_probes import Bench, statuses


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
    return statuses(out)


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
