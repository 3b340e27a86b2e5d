"""The served app and the well-behaved clients of bench/abuse.py (a health check, a robot)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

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
