"""`tipforce serve --workers 2`: two processes on one port, one /metrics, one live board."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from contextlib import ExitStack
from pathlib import Path

import httpx
import pytest
from websockets.sync.client import ClientConnection, connect

from app.background import free_port
from client.wire import decode_estimates, encode_binary
from registry.db import Database
from tests.app.stream_helpers import build, raw_samples
from tests.reliability.service import server_env

STREAMS = 8
MAX_STREAMS = 40


def _metric(text: str, name: str) -> float:
    return sum(float(line.rsplit(" ", 1)[1]) for line in text.splitlines()
               if line.startswith(name) and not line.startswith("#"))


@pytest.mark.timeout(180)
def test_two_workers_share_metrics_and_the_live_board(database: Database, tmp_path: Path,
                                                      backbone_dir: Path) -> None:
    senv = build(database, tmp_path, backbone_dir)
    port = free_port()
    tipforce = Path(sys.executable).with_name("tipforce")
    log = (tmp_path / "serve.log").open("wb")
    proc = subprocess.Popen(
        [str(tipforce), "serve", "--workers", "2", "--port", str(port), "--grpc-port", "0",
         "--no-migrate", "--log-level", "warning"],
        env={**os.environ, **server_env(senv.settings)}, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
        while True:
            assert proc.poll() is None, (tmp_path / "serve.log").read_text()[-2000:]
            try:
                if httpx.get(f"{url}/v2/health/live", timeout=1).is_success:
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, "the server did not start"
            time.sleep(0.2)
        x = raw_samples(senv.runtime, 10)
        ws_url = url.replace("http", "ws") + "/v2/models/tiny/stream"
        with ExitStack() as stack, httpx.Client(base_url=url, timeout=10) as c:
            sockets: list[ClientConnection] = []

            def pids() -> set[int]:
                time.sleep(1.2)  # the boards are published twice a second
                return {s["pid"] for s in c.get("/dashboard/api/streams").json()["streams"]}

            # The kernel hands each connection to either process: open streams until
            # both processes hold some (almost always within the first batch).
            while len(sockets) < MAX_STREAMS and (len(sockets) < STREAMS or len(pids()) < 2):
                for _ in range(4):
                    ws = stack.enter_context(connect(ws_url))
                    ws.send(json.dumps({"type": "open", "label": f"robot-{len(sockets)}"}))
                    assert json.loads(ws.recv(timeout=30))["type"] == "opened"
                    sockets.append(ws)
            n = len(sockets)
            for k in range(1, 4):
                for ws in sockets:
                    ws.send(encode_binary(k, x))
                for ws in sockets:
                    raw = ws.recv(timeout=30)
                    assert isinstance(raw, bytes)
                    assert decode_estimates(raw).seq == k
            assert len(pids()) == 2, "both processes should hold streams"
            text = c.get("/metrics").text
            assert _metric(text, "tipforce_active_streams") == n
            assert _metric(text, "tipforce_stream_frames_total") == 3 * n
            for _ in range(6):  # several requests: they reach either process
                board = c.get("/dashboard/api/streams").json()
                assert len(board["streams"]) == n
            for stream in board["streams"]:  # half of them live in the other process
                samples: list[float] = []
                for _ in range(20):  # published on demand: the first poll may find none
                    samples = c.get(f"/dashboard/api/streams/{stream['id']}").json()[
                        "estimate_n"]
                    if samples:
                        break
                    time.sleep(0.3)
                assert len(samples) == 30, stream
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        log.close()
