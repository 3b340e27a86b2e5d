"""Every binary estimates message of one tick, encoded at once into one buffer.

The layout is ``client.wire``'s (``encode_estimates``: the reference, and the test
compares the two byte for byte): a 20-byte ``TFE1`` header, then n float32 values each
of ADC and newton, and with the interval flag the low and high bound. When the frames
of a tick have the same length, which is what robots send, the headers and payloads of
all of them are written by a few numpy assignments into one (B, bytes) array whose rows
are the messages; the socket path sends the rows as they are (no per-frame packing).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from client.wire import ESTIMATE_MAGIC, FLAG_INTERVAL, HEADER_BYTES, KIND_ESTIMATES

F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]
_HEAD = np.dtype([("magic", "S4"), ("kind", "u1"), ("flags", "u1"), ("reserved", "<u2"),
                  ("seq", "<u8"), ("n", "<u4")])
assert _HEAD.itemsize == HEADER_BYTES


def estimates_messages(seqs: NDArray[np.uint64], adc: F32, newton: F32,
                       low: F32 | None = None, high: F32 | None = None) -> U8:
    """Return the (B, 20 + 4·k·n) messages of B frames of n estimates (k = 2 or 4)."""
    b, n = adc.shape
    parts = [adc, newton] if low is None or high is None else [adc, newton, low, high]
    out = np.empty((b, HEADER_BYTES + 4 * len(parts) * n), np.uint8)
    head = out[:, :HEADER_BYTES].view(_HEAD)[:, 0]
    head["magic"] = ESTIMATE_MAGIC
    head["kind"] = KIND_ESTIMATES
    head["flags"] = FLAG_INTERVAL if len(parts) == 4 else 0
    head["reserved"] = 0
    head["seq"] = seqs
    head["n"] = n
    body = out[:, HEADER_BYTES:].view("<f4").reshape(b, len(parts), n)
    for i, p in enumerate(parts):
        body[:, i] = p
    return out
