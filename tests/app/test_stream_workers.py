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
        with ExitStack() as stack:
            sockets: list[ClientConnection] = []
            for i in range(STREAMS):
                ws = stack.enter_context(connect(url.replace("http", "ws")
                                                 + "/v2/models/tiny/stream"))
                ws.send(json.dumps({"type": "open", "label": f"robot-{i}"}))
                assert json.loads(ws.recv(timeout=30))["type"] == "opened"
                sockets.append(ws)
            for k in range(1, 4):
                for ws in sockets:
                    ws.send(encode_binary(k, x))
                for ws in sockets:
                    raw = ws.recv(timeout=30)
                    assert isinstance(raw, bytes)
                    assert decode_estimates(raw).seq == k
            time.sleep(1.5)  # the boards are published twice a second
            with httpx.Client(base_url=url, timeout=10) as c:
                text = c.get("/metrics").text
                assert _metric(text, "tipforce_active_streams") == STREAMS
                assert _metric(text, "tipforce_stream_frames_total") == 3 * STREAMS
                seen_pids = set()
                for _ in range(6):  # several requests: they reach either process
                    board = c.get("/dashboard/api/streams").json()
                    assert len(board["streams"]) == STREAMS
                    seen_pids |= {s["pid"] for s in board["streams"]}
                stream_id = board["streams"][0]["id"]
                samples: list[float] = []
                for _ in range(20):  # a stream of the other process: published on demand
                    body = c.get(f"/dashboard/api/streams/{stream_id}").json()
                    samples = body["estimate_n"]
                    if samples:
                        break
                    time.sleep(0.3)
                assert len(samples) == 30
            assert len(seen_pids) == 2, "both processes should hold streams"
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        log.close()
