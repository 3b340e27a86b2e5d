"""Opening a stream and switching its context: authorise, resolve, allocate, announce.

``_Open`` is what an opened stream holds (model, engine slot, mode, live-board entry).
``StreamOpening`` is the part of ``StreamConnection`` (app/streaming/session.py) that
checks the socket's API key, resolves the model version and context off the loop,
takes an engine slot and answers ``opened``; a ``context`` message swaps the slot's
context in place.
"""

from __future__ import annotations

import asyncio
import json

from fastapi import WebSocket
from fastapi.security import HTTPAuthorizationCredentials

from app.budgets import Client
from app.deps import admit, bearer_token, identify
from app.errors import RateLimitedError
from app.metrics import ACTIVE_STREAMS
from app.serving.dataplane import Resolution
from app.serving.infer import ContextChoice
from app.serving.models import LoadedModel
from app.serving.signature import estimate_unit
from app.streaming._fastlane import FastStream
from app.streaming.checks import describe, half_width_of, label
from app.streaming.hub import StreamHub
from app.streaming.metrics import FRAMES
from app.streaming.settings import StreamSettings
from client.wire import CloseCode, ContextMsg, ContextRef, FrameError, OpenMsg, ProtocolViolation
from registry.errors import AuthenticationError, PermissionDeniedError, RegistryError

# What an opened stream holds: model, engine, slot, mode, window_t, live (its LiveStream),
# frames (FRAMES' child for its model version), n_features and last_seq. Compiled
# (app/streaming/_fastlane.pyx): the frame path reads its fields on every frame.
_Open = FastStream


class StreamOpening:
    """Open a stream and switch its context, for ``StreamConnection``."""

    ws: WebSocket
    hub: StreamHub
    settings: StreamSettings
    name: str
    id: str
    s: _Open | None
    client: Client | None

    async def _authorise(self, api_key: str | None) -> Client:
        """Check the socket's key (header, else the open message's); return the client its
        budgets are charged to (the verified key, else the peer address)."""
        token = bearer_token(self.ws.headers.get("authorization")) or api_key
        creds = HTTPAuthorizationCredentials(scheme="Bearer", credentials=token) if token else None
        peer = self.ws.client
        client = await identify(self.hub.services, token, peer.host if peer else "unknown")
        try:
            await admit(self.hub.services, client, creds, "read")
        except (AuthenticationError, PermissionDeniedError) as exc:
            raise ProtocolViolation(exc.message, CloseCode.POLICY) from None
        return client

    def _resolve(self, msg: OpenMsg) -> Resolution:
        try:
            return self._context(None, msg)
        except RegistryError as exc:
            raise FrameError(exc.code, exc.message) from None

    def _context(self, model: LoadedModel | None, ref: ContextRef) -> Resolution:
        """Resolve through the data plane: the open's version, or the stream's own."""
        choice = ContextChoice(surface=ref.surface, tool=ref.tool, context_id=ref.context_id,
                               labels=tuple((ref.context or {}).items()), strict=ref.strict)
        version = model.version if model is not None else None
        return self.hub.plane.resolve(self.name, getattr(ref, "version", None), choice,
                                      version=version, what="context label")

    async def _open(self, msg: OpenMsg) -> None:
        client = await self._authorise(msg.api_key)
        budgets = self.hub.services.budgets
        try:
            budgets.open_stream(client)
        except RateLimitedError as exc:
            raise ProtocolViolation(exc.message, CloseCode.TRY_AGAIN) from None
        try:
            await self._opened(msg)
        except BaseException:
            budgets.streams.release(client)
            raise
        self.client = client  # released with the slot (StreamConnection._free)

    async def _opened(self, msg: OpenMsg) -> None:
        res = await asyncio.to_thread(self._resolve, msg)
        model, ctx, params = res.model, res.chosen.context, res.params
        engine = self.hub.engine(model)
        window_t = msg.window_t or engine.window_t
        try:
            slot = engine.allocate()
        except Exception as exc:
            raise FrameError("unavailable", f"{exc}; retry later") from None
        engine.pool.set_context(slot, params, half_width_of(ctx))
        live = self.hub.live.add(id=self.id, model=model.version.ref, context=label(ctx),
                                 mode=msg.mode, label=msg.label,
                                 rate_hz=model.version.sample_rate_hz,
                                 rows=engine.live_rows, slot=slot)
        self.s = _Open(model=model, engine=engine, slot=slot, mode=msg.mode,
                       window_t=window_t, live=live,
                       frames=FRAMES.labels(model=model.version.ref),
                       n_features=len(model.version.features))
        ACTIVE_STREAMS.inc()
        v = model.version
        schema = v.signals
        await self.ws.send_text(json.dumps({
            "type": "opened", "stream_id": self.id, "model": v.ref, "version": v.version,
            "context": describe(ctx), "mode": msg.mode, "window_t": window_t,
            "n_features": engine.n_features, "features": [f.name for f in v.features],
            "sample_rate_hz": v.sample_rate_hz, "idle_timeout_s": self.settings.idle_timeout_s,
            # The model's output → the served estimate: the FSR calibration for the swab,
            # the identity for a label already in its unit.
            "fsr_coeffs": model.fsr_coeffs.tolist(),
            "signal_schema": schema.name,
            "label": {"name": schema.label.name, "unit": schema.label.unit},
            "estimate_unit": estimate_unit(schema),
            "context_labels": list(schema.context_labels),
            "interval": half_width_of(ctx) is not None,
            # As an OIP answer's parameters: the context, or z₀ and why.
            "parameters": res.parameters(),
            "max_rows_per_frame": self.settings.max_rows_per_frame}))

    async def _switch(self, msg: ContextMsg) -> None:
        assert self.s is not None
        s = self.s
        try:
            res = await asyncio.to_thread(self._context, s.model, msg)
        except RegistryError as exc:
            raise FrameError(exc.code, f"{exc.message}; the stream keeps its context "
                                       f"{s.live.context}") from None
        ctx, params = res.chosen.context, res.params
        # FiLM acts after the LSTM, so h/c stay valid under the new context.
        s.engine.pool.set_context(s.slot, params, half_width_of(ctx))
        s.live.context = label(ctx)
        await self.ws.send_text(json.dumps({"type": "context", "context": describe(ctx),
                                            "interval": half_width_of(ctx) is not None,
                                            "parameters": res.parameters()}))
