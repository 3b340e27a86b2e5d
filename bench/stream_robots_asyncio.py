"""The asyncio-streams robots of bench/stream_robots.py (``--client asyncio``).

The robots the bench used before its picows robots: a minimal RFC 6455 client on asyncio
streams, a task per robot, ``wait_for`` per reply. Kept to compare load generators: at
300 robots they need about twice the CPU of the picows robots (docs/results/streaming.md).
"""

from __future__ import annotations

import asyncio
import json
import os
import random
import struct
import time

import numpy as np

from signals.swab import SURFACES, TOOLS

#: The swab's nine regimes, dealt out to robots in turn (stream_robots.py and stream_server.py).
REGIMES = [(s, t) for s in SURFACES for t in TOOLS]


# --- load generator (child process) -----------------------------------------------------
# A minimal RFC 6455 client on asyncio streams: the robots stand in for machines on a
# network, so the generator should cost as little CPU as possible on this shared box
# (the websockets client spent ~3× more per frame here). Server frames are unmasked and
# small, so they never arrive fragmented.
class MiniWS:
    """Just enough WebSocket for the load generator: handshake, masked sends, reads."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer
        self.mask = os.urandom(4)
        self._mask_arr = np.frombuffer(self.mask * 1024, np.uint8)

    @classmethod
    async def connect(cls, url: str) -> MiniWS:
        """Open a socket and upgrade it."""
        import base64
        from urllib.parse import urlsplit

        u = urlsplit(url)
        reader, writer = await asyncio.open_connection(u.hostname, u.port)
        key = base64.b64encode(os.urandom(16)).decode()
        writer.write((f"GET {u.path} HTTP/1.1\r\nHost: {u.hostname}:{u.port}\r\n"
                      "Upgrade: websocket\r\nConnection: Upgrade\r\n"
                      f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
                      ).encode())
        head = await reader.readuntil(b"\r\n\r\n")
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise ConnectionError(f"upgrade refused: {head[:80]!r}")
        return cls(reader, writer)

    def send(self, payload: bytes, opcode: int = 2) -> None:
        """Queue one masked frame (opcode 1 text, 2 binary)."""
        n = len(payload)
        if n < 126:
            head = struct.pack("!BB", 0x80 | opcode, 0x80 | n)
        elif n < 65536:
            head = struct.pack("!BBH", 0x80 | opcode, 0x80 | 126, n)
        else:
            head = struct.pack("!BBQ", 0x80 | opcode, 0x80 | 127, n)
        if n > self._mask_arr.size:
            self._mask_arr = np.frombuffer(self.mask * (n // 4 + 1), np.uint8)
        body = np.frombuffer(payload, np.uint8) ^ self._mask_arr[:n]
        self.writer.write(head + self.mask + body.tobytes())

    async def recv(self) -> tuple[int, bytes]:
        """Return (opcode, payload) of the next data or close frame.

        Pings are answered with a pong and pongs skipped here, so a server's keep-alive
        (uvicorn pings every 20 s) never reads as a robot's reply.
        """
        while True:
            b0, b1 = await self.reader.readexactly(2)
            n = b1 & 0x7F
            if n == 126:
                (n,) = struct.unpack("!H", await self.reader.readexactly(2))
            elif n == 127:
                (n,) = struct.unpack("!Q", await self.reader.readexactly(8))
            opcode, payload = b0 & 0x0F, await self.reader.readexactly(n)
            if opcode == 9:
                self.send(payload, opcode=10)
            elif opcode != 10:
                return opcode, payload

    def close(self) -> None:
        """Send a close frame and drop the socket."""
        self.send(struct.pack("!H", 1000), opcode=8)
        self.writer.close()


async def robot(i: int, url: str, rows: np.ndarray, *, duration: float, rate: float,
                frame: int, start_at: float, out: dict[str, list[float]],
                counts: dict[str, int]) -> None:
    """One robot: open a stream, send a frame every frame/rate seconds, record latencies."""
    from client.wire import decode_estimates, encode_binary

    surface, tool = REGIMES[i % len(REGIMES)]
    period = frame / rate
    try:
        ws = await MiniWS.connect(url)
    except (OSError, ConnectionError):
        counts["open_failed"] += 1
        return
    try:
        ws.send(json.dumps({"type": "open", "surface": surface, "tool": tool,
                            "label": f"robot-{i}"}).encode(), opcode=1)
        _, opened = await ws.recv()
        if json.loads(opened).get("type") != "opened":
            counts["open_failed"] += 1
            return
        t0 = start_at + random.random() * period
        k, n = 0, len(rows)
        while True:
            due = t0 + k * period
            if due > start_at + duration:
                break
            now = time.perf_counter()
            if due > now:
                await asyncio.sleep(due - now)
            sent = time.perf_counter()
            lo = (k * frame) % (n - frame)
            ws.send(encode_binary(k + 1, rows[lo:lo + frame]))
            counts["sent"] += 1
            try:
                opcode, reply = await asyncio.wait_for(ws.recv(), timeout=1.0)
            except TimeoutError:
                break
            got = time.perf_counter()
            if opcode == 2:
                est = decode_estimates(reply)
                if est.seq == k + 1 and len(est.adc) == frame:
                    counts["answered"] += 1
                    counts["samples"] += frame
                    out["latency"].append(got - sent)
                    if got - due > period or sent - due > period:
                        counts["late"] += 1
            k += 1
    except (OSError, asyncio.IncompleteReadError):  # the socket died: the rest is dropped
        counts["errors"] += 1
    finally:
        ws.close()
