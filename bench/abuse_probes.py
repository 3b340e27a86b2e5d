"""The bench of bench/abuse.py (issue 33) and its probes of request bodies and uploads."""

from __future__ import annotations

import gzip
import io
import sys
import threading
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from abuse_clients import MIB, Server, http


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


def statuses(responses: list[httpx.Response]) -> tuple[Counter[str], list[str]]:
    return Counter(str(r.status_code) for r in responses), [r.text[:2000] for r in responses]


def json_bomb(b: Bench) -> tuple[Counter[str], list[str]]:
    """61 KiB of gzip that inflates to 61 MiB of JSON values."""
    with http(b.server.url, b.source()) as c:
        return statuses([c.post(b.infer, content=b.payloads["bomb"], headers={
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
    return statuses(out)


def _adapt(b: Bench, name: str, data: bytes, key: str | None) -> httpx.Response:
    headers = {"Authorization": f"Bearer {key}"} if key else {}
    with http(b.server.url, b.source()) as c:
        return c.post("/adaptations", headers=headers,
                      data={"model": b.model, "surface": "wood", "tool": "soft"},
                      files=[("trials", (name, data, "application/octet-stream"))])


def parquet_rows(b: Bench) -> tuple[Counter[str], list[str]]:
    """A small Parquet file of 5·10⁶ rows, with a write key."""
    return statuses([_adapt(b, "rows.parquet", b.payloads["parquet"], b.writer)])


def csv_columns(b: Bench) -> tuple[Counter[str], list[str]]:
    """A CSV whose header has 10⁶ columns, with a write key."""
    return statuses([_adapt(b, "wide.csv", b.payloads["csv"], b.writer)])


def upload_without_key(b: Bench) -> tuple[Counter[str], list[str]]:
    """A 30 MiB multipart upload without a key."""
    return statuses([_adapt(b, "big.csv", b.payloads["30"], None)])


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
    return statuses(out)
