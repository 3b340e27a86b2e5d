"""Types of the compiled frame path (app/streaming/_fastlane.pyx)."""

import asyncio
from collections import deque
from logging import Logger
from typing import Any

from picows import WSFrame, WSListener, WSTransport

def now() -> float: ...

class FastStream:
    model: Any
    engine: Any
    live: Any
    frames: Any
    mode: str
    last_seq: int
    slot: int
    window_t: int
    n_features: int
    def __init__(self, *, model: Any, engine: Any, slot: int, mode: str, window_t: int,
                 live: Any, frames: Any, n_features: int = 0, last_seq: int = -1) -> None: ...

class FastSocket:
    transport: Any
    inbox: deque[dict[str, Any]]
    backlog: deque[dict[str, Any]]
    conn: Any
    _waiter: asyncio.Future[None] | None
    fast_busy: bool

class FastConn:
    ws: Any
    s: FastStream | None
    _fast_s: FastStream | None
    settings: Any
    _last_message: float

class FastListener(WSListener):
    sock: Any
    _parts_kind: Any
    def on_ws_frame(self, transport: WSTransport, frame: WSFrame) -> None: ...
    def on_other_frame(self, transport: WSTransport, frame: WSFrame) -> None: ...

def fast_frame(conn: FastConn, data: bytes) -> bool: ...
def fast_answer(conn: FastConn, seq: int, message: Any) -> bool: ...
def answer_frames(raw: list[Any], messages: list[tuple[Any, Any]], where: Any,
                  errors: dict[int, BaseException], rejected_type: type[BaseException],
                  log: Logger) -> list[float]: ...
def group_raw(raw: list[Any]) -> list[tuple[Any, Any, Any, Any]]: ...
