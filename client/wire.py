"""The stream protocol of ``WS /v2/models/{name}/stream``: messages, close codes, binary codec.

Client → server (JSON text unless noted)::

    {"type": "open", "version": "production", "surface": "steel", "tool": "hard",
     "mode": "stateful", "label": "robot-7"}                        # first message
    {"type": "open", "context": {"instrument": "Tool_4_Maryland", "jaw": "L",
     "condition": "Pitch_2"}}                                        # any schema's labels
    {"type": "frame", "seq": 1, "samples": [[F floats], ...], "fsr": [...]}
    <binary frame>                                                   # same, compact
    {"type": "context", "surface": "wood", "tool": "soft"}          # switch context
    {"type": "reset"}                                                # zero h/c
    {"type": "close"}

A sample has F values: the version's input channels in order (24 for the swab; the
``opened`` answer lists them). A context is named by the version's context labels
(``context``; ``surface`` and ``tool`` for the swab), or by ``context_id``.

Server → client: ``opened``, ``estimates`` (one value per sample in ``stateful`` mode,
one per window in ``window`` mode; binary when the frame was binary), ``error`` (the
stream stays usable), ``context``, ``reset``, ``closed``. Estimates carry the model's
output (``adc``) and the served value (``newton``): ADC counts and newton for the swab;
for another schema both are the label in its own unit (``opened``'s ``label``).

Binary frame, little-endian, 20-byte header then row-major float32 rows::

    offset size  field
    0      4     magic b"TFS1"
    4      1     kind: 1 = samples
    5      1     flags: bit 0 = the last column of each row is the label (the FSR in ADC
                 for the swab; display only)
    6      2     width: float32 values per row (F, or F + 1 with the label column)
    8      8     seq (uint64)
    16     4     rows (uint32; in window mode rows = windows × T)
    20     4·rows·width  the rows

Binary estimates: ``b"TFE1"``, kind 2 (uint8), flags (uint8, bit 0: interval present),
2 reserved bytes, seq (uint64), n (uint32), then float32 arrays of n values each: ADC,
newton, and with bit 0 the interval's low and high bound in newton.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

F32 = NDArray[np.float32]
Mode = Literal["stateful", "window"]

FRAME_MAGIC = b"TFS1"
ESTIMATE_MAGIC = b"TFE1"
KIND_SAMPLES = 1
KIND_ESTIMATES = 2
FLAG_FSR = 1
FLAG_INTERVAL = 1
# Flag bits a later version may define: a frame that sets one is refused, not misread.
UNDEFINED_FLAGS = 0xFF & ~FLAG_FSR
_FRAME_HEAD = struct.Struct("<4sBBHQI")
_EST_HEAD = struct.Struct("<4sBBHQI")
HEADER_BYTES = _FRAME_HEAD.size  # 20


class CloseCode:
    """WebSocket close codes the server uses (4xxx are this protocol's own)."""

    NORMAL = 1000
    GOING_AWAY = 1001
    PROTOCOL = 1002  # not a message of this protocol, or one sent out of turn
    POLICY = 1008  # authentication or permission
    TOO_BIG = 1009
    INTERNAL = 1011
    TRY_AGAIN = 1013  # over a per-client budget (streams held, opens per second)
    IDLE = 4008  # idle timeout: the stream's state was freed


class _Msg(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ContextRef(_Msg):
    """How a message names a context: its labels, surface + tool (the swab's), or an id.

    None of them: the baseline. ``context`` maps each of the version's context labels to
    a value, e.g. ``{"instrument": "Tool_4_Maryland", "jaw": "L", "condition": "4"}``.
    """

    surface: str | None = None
    tool: str | None = None
    # A database id: a larger number names nothing (and would overflow the query).
    context_id: int | None = Field(default=None, ge=1, le=2**31 - 1)
    context: dict[str, str] | None = Field(default=None, max_length=32)
    strict: bool = Field(default=False, description="a named regime without a context is "
                         "an error (not_found), not served with z₀")


class OpenMsg(ContextRef):
    """Open a stream on a version (number or alias; default: the latest) of the path's model."""

    type: Literal["open"]
    version: str | None = None
    mode: Mode = "stateful"
    window_t: int | None = Field(default=None, ge=1, le=10_000,
                                 description="window mode: samples per window (default the "
                                             "model's T)")
    label: str = Field(default="", max_length=64, description="e.g. the robot's name")
    api_key: str | None = Field(default=None, description="when no Authorization header")


class FrameMsg(_Msg):
    """One or more samples (stateful) or whole windows flattened to rows (window mode)."""

    type: Literal["frame"]
    seq: int = Field(ge=0)
    samples: list[list[float]]
    fsr: list[float] | None = None


class ContextMsg(ContextRef):
    """Switch the stream's context; h/c are context-free, so the state is kept."""

    type: Literal["context"]


class ResetMsg(_Msg):
    """Zero the stream's recurrent state (a new trial on the same robot)."""

    type: Literal["reset"]


class CloseMsg(_Msg):
    """End the stream; the server answers ``closed`` and closes with code 1000."""

    type: Literal["close"]


ClientMessage = Annotated[OpenMsg | FrameMsg | ContextMsg | ResetMsg | CloseMsg,
                          Field(discriminator="type")]
CLIENT_MESSAGE: TypeAdapter[OpenMsg | FrameMsg | ContextMsg | ResetMsg | CloseMsg] = (
    TypeAdapter(ClientMessage))


class ProtocolViolation(Exception):
    """A message breaks the protocol itself: the server closes the socket."""

    def __init__(self, reason: str, code: int = CloseCode.PROTOCOL) -> None:
        super().__init__(reason)
        self.reason, self.code = reason, code


class FrameError(Exception):
    """A frame is well-formed but unusable: answered with an error, the stream goes on."""

    def __init__(self, code: str, message: str, seq: int | None = None) -> None:
        super().__init__(message)
        self.code, self.message, self.seq = code, message, seq

    def to_message(self) -> dict[str, object]:
        """Return the ``error`` message sent to the client."""
        return {"type": "error", "code": self.code, "message": self.message, "seq": self.seq}


@dataclass(frozen=True)
class Frame:
    """A decoded frame: rows (n, width) float32, and the FSR column when sent."""

    seq: int
    rows: F32
    fsr: F32 | None
    binary: bool


def decode_binary(data: bytes) -> Frame:
    """Decode a binary frame; a bad header or length is a protocol violation."""
    if len(data) < HEADER_BYTES:
        raise ProtocolViolation(f"binary message of {len(data)} bytes is shorter than the "
                                f"{HEADER_BYTES}-byte frame header")
    magic, kind, flags, width, seq, rows = _FRAME_HEAD.unpack_from(data)
    if magic != FRAME_MAGIC or kind != KIND_SAMPLES:
        raise ProtocolViolation(f"binary message starts with {magic!r} kind {kind}, not a "
                                f"{FRAME_MAGIC!r} samples frame")
    if flags & UNDEFINED_FLAGS:
        raise ProtocolViolation(f"binary frame sets flag bits {flags & UNDEFINED_FLAGS:#04x}, "
                                "which this protocol does not define (bit 0 only: the label "
                                "column)")
    expected = HEADER_BYTES + 4 * rows * width
    if len(data) != expected:
        raise ProtocolViolation(f"binary frame says {rows} rows × {width} floats "
                                f"({expected} bytes) but has {len(data)} bytes")
    body = np.frombuffer(data, dtype="<f4", offset=HEADER_BYTES).reshape(rows, width)
    if flags & FLAG_FSR:
        if width < 1:
            raise FrameError("bad_width", "the FSR flag needs at least one column", seq)
        return Frame(seq=seq, rows=body[:, :-1], fsr=body[:, -1], binary=True)
    return Frame(seq=seq, rows=body, fsr=None, binary=True)


def encode_binary(seq: int, rows: F32, fsr: F32 | None = None) -> bytes:
    """Encode rows (n, width) (and an FSR column) as a binary frame."""
    body = np.asarray(rows, dtype="<f4")
    flags = 0
    if fsr is not None:
        body = np.column_stack([body, np.asarray(fsr, dtype="<f4")])
        flags |= FLAG_FSR
    body = np.ascontiguousarray(body)
    return _FRAME_HEAD.pack(FRAME_MAGIC, KIND_SAMPLES, flags, body.shape[1], seq,
                            body.shape[0]) + body.tobytes()


def frame_from_json(msg: FrameMsg) -> Frame:
    """Turn a JSON frame into arrays; ragged rows are a frame error."""
    try:
        rows = np.asarray(msg.samples, dtype=np.float32)
    except ValueError as exc:
        raise FrameError("bad_width", f"samples are ragged ({exc}); send rows of equal "
                         "width", msg.seq) from None
    if rows.ndim != 2:
        raise FrameError("bad_width", "samples must be a list of rows", msg.seq)
    fsr = None if msg.fsr is None else np.asarray(msg.fsr, dtype=np.float32)
    if fsr is not None and fsr.shape != (rows.shape[0],):
        raise FrameError("bad_fsr", f"fsr has {fsr.size} values for {rows.shape[0]} samples",
                         msg.seq)
    return Frame(seq=msg.seq, rows=rows, fsr=fsr, binary=False)


def encode_estimates(seq: int, adc: F32, newton: F32,
                     interval: tuple[F32, F32] | None = None) -> bytes:
    """Encode estimates as a binary message."""
    parts = [adc, newton, *(interval or ())]
    flags = FLAG_INTERVAL if interval is not None else 0
    head = _EST_HEAD.pack(ESTIMATE_MAGIC, KIND_ESTIMATES, flags, 0, seq, len(adc))
    return head + b"".join(np.asarray(p, dtype="<f4").tobytes() for p in parts)


@dataclass(frozen=True)
class Estimates:
    """Estimates of one frame as the client sees them.

    ``adc`` is the model's output and ``newton`` the served value: ADC counts and newton
    for the swab; for another schema both are the label in its own unit.
    """

    seq: int
    adc: F32
    newton: F32
    low_n: F32 | None = None
    high_n: F32 | None = None

    @property
    def value(self) -> F32:
        """Return the served estimate (newton for the swab, else the label's unit)."""
        return self.newton


def decode_estimates(data: bytes) -> Estimates:
    """Decode a binary estimates message; a malformed one is a ValueError naming the fault."""
    if len(data) < _EST_HEAD.size:
        raise ValueError(f"estimates message of {len(data)} bytes is shorter than its "
                         f"{_EST_HEAD.size}-byte header")
    magic, kind, flags, _, seq, n = _EST_HEAD.unpack_from(data)
    if magic != ESTIMATE_MAGIC or kind != KIND_ESTIMATES:
        raise ValueError(f"not an estimates message: {magic!r} kind {kind}")
    if flags & ~FLAG_INTERVAL:
        raise ValueError(f"estimates message sets flag bits {flags & ~FLAG_INTERVAL:#04x}, "
                         "which this protocol does not define (bit 0 only: the interval)")
    k = 4 if flags & FLAG_INTERVAL else 2
    size = len(data) - _EST_HEAD.size  # checked in bytes: a partial float is refused too
    if size != 4 * k * n:
        raise ValueError(f"estimates message has {size} bytes of values, expected {k * n} "
                         f"float32 ({4 * k * n} bytes)")
    parts = np.frombuffer(data, dtype="<f4", offset=_EST_HEAD.size).reshape(k, n)
    if k == 4:
        return Estimates(seq, parts[0], parts[1], parts[2], parts[3])
    return Estimates(seq, parts[0], parts[1])


def estimates_json(seq: int, adc: F32, newton: F32,
                   interval: tuple[F32, F32] | None = None) -> dict[str, object]:
    """Return estimates as a JSON message."""
    msg: dict[str, object] = {"type": "estimates", "seq": seq,
                              "adc": np.round(adc, 3).tolist(),
                              "newton": np.round(newton, 5).tolist()}
    if interval is not None:
        msg["low_n"] = np.round(interval[0], 5).tolist()
        msg["high_n"] = np.round(interval[1], 5).tolist()
    return msg


def estimates_from_json(msg: dict[str, object]) -> Estimates:
    """Return a JSON ``estimates`` message as arrays."""
    def arr(key: str) -> F32 | None:
        v = msg.get(key)
        return None if v is None else np.asarray(v, dtype=np.float32)

    adc, newton = arr("adc"), arr("newton")
    assert adc is not None
    assert newton is not None
    return Estimates(int(msg["seq"]), adc, newton, arr("low_n"), arr("high_n"))  # type: ignore[call-overload]
