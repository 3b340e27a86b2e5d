"""Builders shared by the wire-format tests: headers packed from the documented layout, and
hypothesis strategies for rows and estimates."""

from __future__ import annotations

import struct

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from numpy.typing import ArrayLike, NDArray

from client.wire import Frame

#: The documented 20-byte little-endian header of both binary messages (client/wire.py):
#: magic, kind (uint8), flags (uint8), width or 2 reserved bytes (uint16), seq (uint64),
#: rows or n (uint32). Packed here from the documentation, not from the module's own struct.
HEADER = struct.Struct("<4sBBHQI")

#: Property tests run on a shared, loaded machine: no deadline; enough examples to find edges.
WIRE = settings(deadline=None, max_examples=60)

#: Every float32, NaN and infinities included: the binary codecs must carry each bit.
any_f32 = st.floats(width=32)
#: The values a JSON message carries (json.dumps has no NaN in standard JSON).
finite_f32 = st.floats(width=32, allow_nan=False, allow_infinity=False, min_value=-1e6,
                       max_value=1e6)
seqs = st.integers(min_value=0, max_value=2**64 - 1)


def frame_header(*, magic: bytes = b"TFS1", kind: int = 1, flags: int = 0, width: int = 0,
                 seq: int = 0, rows: int = 0) -> bytes:
    """Return a samples-frame header with the given fields (defaults: an empty frame)."""
    return HEADER.pack(magic, kind, flags, width, seq, rows)


def estimates_header(*, magic: bytes = b"TFE1", kind: int = 2, flags: int = 0,
                     seq: int = 0, n: int = 0) -> bytes:
    """Return an estimates header with the given fields (reserved bytes zero)."""
    return HEADER.pack(magic, kind, flags, 0, seq, n)


def floats_le(values: ArrayLike) -> bytes:
    """Return ``values`` as little-endian float32 bytes (the body of either message)."""
    return np.asarray(values, dtype="<f4").tobytes()


def bits(a: ArrayLike) -> NDArray[np.uint32]:
    """Return the float32 bit patterns of ``a`` (compares NaN payloads and -0.0 exactly)."""
    return np.ascontiguousarray(a, dtype=np.float32).view(np.uint32)


def matrices(*, min_rows: int = 0, max_rows: int = 6, min_width: int = 0, max_width: int = 6,
             elements: st.SearchStrategy[float] = any_f32
             ) -> st.SearchStrategy[NDArray[np.float32]]:
    """Return a strategy of (rows, width) float32 arrays."""
    shape = st.tuples(st.integers(min_rows, max_rows), st.integers(min_width, max_width))
    return hnp.arrays(np.float32, shape, elements=elements)


@st.composite
def with_column(draw: st.DrawFn, elements: st.SearchStrategy[float] = any_f32, min_rows: int = 0
                ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Return rows and a label column of as many values."""
    rows = draw(matrices(min_rows=min_rows, elements=elements))
    column = draw(hnp.arrays(np.float32, (rows.shape[0],), elements=elements))
    return rows, column


def arrays(k: int, elements: st.SearchStrategy[float] = any_f32
           ) -> st.SearchStrategy[NDArray[np.float32]]:
    """Return a strategy of (k, n) float32 arrays: k estimate arrays of one length n."""
    return hnp.arrays(np.float32, st.tuples(st.just(k), st.integers(0, 8)), elements=elements)


def assert_rows_and_labels(f: Frame, rows: NDArray[np.float32], fsr: NDArray[np.float32]
                           ) -> None:
    """Assert a decoded frame holds exactly these float32 rows and labels, bit for bit."""
    assert f.rows.dtype == np.float32
    assert f.rows.shape == rows.shape
    assert f.fsr is not None
    assert f.fsr.dtype == np.float32
    assert f.fsr.shape == fsr.shape
    np.testing.assert_array_equal(bits(f.rows), bits(rows))
    np.testing.assert_array_equal(bits(f.fsr), bits(fsr))
