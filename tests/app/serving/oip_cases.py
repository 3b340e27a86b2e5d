"""Shared by the OIP parser tests: how a refusal must look, and hypothesis strategies for
windows of the swab version (24 channels)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from app.errors import grpc_status_for, status_for
from registry.errors import InvalidError

#: Property tests run on a shared, loaded machine: no deadline; enough examples for edges.
OIP = settings(deadline=None, max_examples=40)
N = 24  # the swab version's channels
LE = {"FP32": "<f4", "FP64": "<f8"}


def refused(parse: Callable[..., Any], *args: Any) -> InvalidError:
    """Return the error ``parse(*args)`` raises: a bad request on both front ends."""
    with pytest.raises(InvalidError) as err:
        parse(*args)
    assert status_for(err.value.code, oip=True) == 400
    assert grpc_status_for(err.value.code) == "INVALID_ARGUMENT"
    return err.value


datatypes = st.sampled_from(["FP32", "FP64"])
#: [B, T, 24] shapes, small enough to keep the examples fast.
shapes = st.tuples(st.integers(1, 3), st.integers(1, 8), st.just(N))
#: Any float32: the parser passes NaN and infinities on (the input check names them), so a
#: round trip must carry every one.
any_f32 = st.floats(width=32)
#: What JSON carries (no NaN or infinities in standard JSON).
finite_f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)


def windows(dtype: str = "FP32", elements: st.SearchStrategy[float] = any_f32
            ) -> st.SearchStrategy[np.ndarray]:
    """Return windows [B, T, 24] of FP32 values (as FP64 for ``dtype`` FP64)."""
    return shapes.flatmap(lambda s: hnp.arrays(np.float32, s, elements=elements)).map(
        lambda x: x.astype(np.float64) if dtype == "FP64" else x)


def as_bytes(x: np.ndarray, dtype: str) -> bytes:
    """Return the row-major little-endian bytes of ``x`` in ``dtype``."""
    return np.ascontiguousarray(x, dtype=LE[dtype]).tobytes()


def triton_request(x: np.ndarray, datatype: str = "FP32", *,
                   binary: bool = True) -> tuple[dict[str, Any], bytes]:
    """Encode ``x`` as Triton's HTTP client does; return the JSON header and the bytes after it.

    Triton's own encoder, not this project's: the parser must read what real clients send.
    """
    import json

    import tritonclient.http as triton
    from tritonclient.http._utils import _get_inference_request

    tensor = triton.InferInput("window", list(x.shape), datatype)
    tensor.set_data_from_numpy(x.astype(LE[datatype]), binary_data=binary)
    body, size = _get_inference_request(
        inputs=[tensor], request_id="", outputs=None, sequence_id=0, sequence_start=False,
        sequence_end=False, priority=0, timeout=None, custom_parameters=None)
    n = len(body) if size is None else size
    return json.loads(body[:n]), body[n:]
