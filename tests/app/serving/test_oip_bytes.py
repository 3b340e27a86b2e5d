"""Windows from raw little-endian bytes (binary tensor data, gRPC raw contents): FP32 taken
in place when aligned, FP64 converted, and a wrong datatype or byte count refused."""

from __future__ import annotations

import numpy as np
import pytest

from app.serving.oip import window_from_bytes
from registry.services import ModelVersion
from tests.app.serving.oip_cases import LE, N, as_bytes, refused

SHAPE = [2, 3, N]
X = np.linspace(-50, 50, 2 * 3 * N, dtype=np.float32).reshape(SHAPE)


@pytest.mark.parametrize("datatype", ["FP32", "FP64"])
def test_bytes_are_read_little_endian_into_an_fp32_window(swab: ModelVersion,
                                                          datatype: str) -> None:
    out = window_from_bytes("window", SHAPE, datatype, as_bytes(X, datatype), swab)
    assert out.dtype == np.float32
    assert out.shape == tuple(SHAPE)
    np.testing.assert_array_equal(out, X)


def test_aligned_fp32_bytes_are_used_in_place_without_a_copy(swab: ModelVersion) -> None:
    raw = bytearray(as_bytes(X, "FP32"))
    out = window_from_bytes("window", SHAPE, "FP32", memoryview(raw), swab)
    assert np.shares_memory(out, np.frombuffer(raw, np.uint8))


@pytest.mark.parametrize("offset", [1, 2, 3])
def test_unaligned_fp32_bytes_are_copied_to_an_aligned_window(swab: ModelVersion,
                                                              offset: int) -> None:
    # The bytes after a JSON header start wherever the header ended.
    body = bytes(offset) + as_bytes(X, "FP32")
    view = memoryview(body)[offset:]
    assert not np.frombuffer(view, "<f4").flags.aligned
    out = window_from_bytes("window", SHAPE, "FP32", view, swab)
    assert out.flags.aligned
    np.testing.assert_array_equal(out, X)


def test_fp64_bytes_become_a_new_fp32_window(swab: ModelVersion) -> None:
    raw = bytearray(as_bytes(X, "FP64"))
    out = window_from_bytes("window", SHAPE, "FP64", memoryview(raw), swab)
    assert out.dtype == np.float32
    assert not np.shares_memory(out, np.frombuffer(raw, np.uint8))


@pytest.mark.parametrize("datatype", ["INT32", "FP16", "BF16", "BYTES", "fp32", "FP32 ", ""])
def test_a_datatype_other_than_fp32_or_fp64_is_refused(swab: ModelVersion,
                                                       datatype: str) -> None:
    err = refused(window_from_bytes, "window", SHAPE, datatype, bytes(4 * X.size), swab)
    assert err.message == (f"input 'window' has datatype {datatype!r}; send FP32 (FP64 is "
                           "converted)")


@pytest.mark.parametrize("datatype", ["FP32", "FP64"])
@pytest.mark.parametrize("delta", [-1, 1, -4, 4, -8, 8])
def test_a_byte_count_that_does_not_fit_the_shape_is_refused(swab: ModelVersion,
                                                             datatype: str,
                                                             delta: int) -> None:
    need = X.size * int(LE[datatype][-1])
    raw = (as_bytes(X, datatype) + bytes(8))[:need + delta]
    err = refused(window_from_bytes, "window", SHAPE, datatype, raw, swab)
    assert err.message == (f"input 'window' with shape {SHAPE} and datatype {datatype} needs "
                           f"{need} bytes, got {need + delta}")


def test_no_bytes_for_a_window_are_refused(swab: ModelVersion) -> None:
    err = refused(window_from_bytes, "window", [1, 1, N], "FP32", b"", swab)
    assert err.message.endswith(f"needs {4 * N} bytes, got 0")


@pytest.mark.parametrize("value", [1e39, -1e300, np.finfo(np.float64).max])
def test_an_fp64_value_outside_fp32s_range_is_refused(swab: ModelVersion, value: float) -> None:
    x = X.astype(np.float64)
    x[1, 2, 3] = value
    err = refused(window_from_bytes, "window", SHAPE, "FP64", as_bytes(x, "FP64"), swab)
    assert err.message == "input 'window' has a value outside FP32's range (±3.4e38)"
    assert err.details == {"input": "window"}


def test_non_finite_bytes_pass_on_to_the_window_check(swab: ModelVersion) -> None:
    x = X.astype(np.float64)
    x[0, 0, :3] = [np.nan, np.inf, -np.inf]
    out = window_from_bytes("window", SHAPE, "FP64", as_bytes(x, "FP64"), swab)
    assert np.isnan(out[0, 0, 0])
    assert out[0, 0, 1:3].tolist() == [np.inf, -np.inf]
