"""``WS /v2/models/{name}/stream``: stream samples in, estimates out (see ``protocol``)."""

from __future__ import annotations

from fastapi import APIRouter, WebSocket

from app.streaming.hub import hub_of
from app.streaming.session import StreamConnection

router = APIRouter(tags=["streaming"])


@router.websocket("/v2/models/{name}/stream")
async def stream(websocket: WebSocket, name: str) -> None:
    """Serve one robot's stream of samples with one estimate per sample."""
    await StreamConnection(websocket, hub_of(websocket.app), name).serve()
