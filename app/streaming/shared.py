"""The live board of every server process of one `tipforce serve --workers N`.

Each worker process batches its own streams, so the dashboard's request may reach a
process that does not hold the stream it shows. Every process publishes, twice a
second, a small JSON file into a directory all of them share (a fresh one per start,
``TIPFORCE_STREAM_SHARED_DIR``): its stream summaries and engine counters, and the
recent samples of the streams someone is watching (a request for a stream that lives
elsewhere leaves a ``watch-<id>`` mark that its owner sees). Files are replaced
atomically (write, then rename), and a file older than ``STALE_S`` is ignored, so a
process that died drops out of the board.
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from app.streaming.live import LiveBoard

log = logging.getLogger(__name__)
PERIOD_S = 0.5
STALE_S = 5.0
WATCH_S = 10.0


def _write(path: Path, body: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(body))
    tmp.replace(path)


def _read(path: Path) -> dict[str, Any] | None:
    try:
        if time.time() - path.stat().st_mtime > STALE_S:
            return None
        body: dict[str, Any] = json.loads(path.read_text())
        return body
    except (OSError, ValueError):  # gone or being replaced: the next poll sees it
        return None


def _floats(values: np.ndarray) -> list[float | None]:
    return [None if np.isnan(v) else round(float(v), 4) for v in values]


class SharedBoard:
    """Publish this process's board into ``root``; read the boards of all processes."""

    def __init__(self, root: Path, board: LiveBoard,
                 counters: Callable[[], dict[str, Any]]) -> None:
        self.root, self.board, self.counters = root, board, counters
        self.root.mkdir(parents=True, exist_ok=True)
        self.pid = os.getpid()
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="tf-live-publish",
                                        daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop publishing and remove this process's files."""
        self._halt.set()
        for path in self.root.glob(f"*-{self.pid}.json"):
            path.unlink(missing_ok=True)

    def _loop(self) -> None:
        while not self._halt.wait(PERIOD_S):
            try:
                self.publish()
            except Exception:  # the board is a view: never let it take the server down
                log.exception("publishing the live board failed")

    def publish(self) -> None:
        """Write this process's summaries, and the samples of its watched streams."""
        streams = self.board.list()
        _write(self.root / f"board-{self.pid}.json",
               {"pid": self.pid, "streams": [s.summary() for s in streams],
                **self.counters()})
        now = time.time()
        for s in streams:
            mark = self.root / f"watch-{s.id}"
            try:
                watched = now - mark.stat().st_mtime < WATCH_S
            except OSError:
                continue
            if watched:
                first, est, fsr = s.since(0)
                _write(self.root / f"stream-{s.id}-{self.pid}.json",
                       {**s.summary(), "first": first, "estimate_n": _floats(est),
                        "fsr_n": _floats(fsr)})

    def boards(self) -> list[dict[str, Any]]:
        """Return the fresh boards of all processes (this one's too)."""
        return [b for p in sorted(self.root.glob("board-*.json")) if (b := _read(p))]

    def remote_samples(self, stream_id: str, after: int) -> dict[str, Any] | None:
        """Return a stream of another process (summary, first, samples after ``after``).

        Marks the stream as watched, so its owner starts publishing its samples; the
        first request may find none yet (None), the next poll does.
        """
        if not any(s["id"] == stream_id for b in self.boards() for s in b["streams"]):
            return None
        (self.root / f"watch-{stream_id}").touch()
        for path in self.root.glob(f"stream-{stream_id}-*.json"):
            body = _read(path)
            if body is not None:
                skip = max(after - body["first"], 0)
                body["first"] = body["first"] + skip
                body["estimate_n"] = body["estimate_n"][skip:]
                body["fsr_n"] = body["fsr_n"][skip:]
                return body
        return {"pending": True}
