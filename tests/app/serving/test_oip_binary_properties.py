"""Properties of the OIP tensor parser: what Triton's client encodes (binary tensor data or
JSON) parses back to the same window, dtype and shape; every malformed tensor is refused."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given
from hypothesis import strategies as st

from app.serving.oip import window_from_bytes, window_from_values
from registry.services import ModelVersion
from tests.app.serving.conftest import Registered
from tests.app.serving.oip_cases import (
    LE,
    OIP,
    N,
    as_bytes,
    datatypes,
    finite_f32,
    refused,
    shapes,
    triton_request,
    windows,
)


@OIP
@given(data=st.data(), datatype=datatypes)
def test_triton_binary_tensors_parse_back_to_the_same_window(registered: Registered,
                                                             data: st.DataObject,
                                                             datatype: str) -> None:
    x = data.draw(windows(datatype))
    header, raw = triton_request(x, datatype)
    (tensor,) = header["inputs"]
    assert tensor["parameters"]["binary_data_size"] == len(raw)
    out = window_from_bytes(tensor["name"], tensor["shape"], tensor["datatype"],
                            memoryview(raw), registered.swab)
    assert out.dtype == np.float32
    assert out.shape == x.shape
    np.testing.assert_array_equal(out, x.astype(np.float32))  # NaN in the same places
    if datatype == "FP32":  # taken as sent: every bit, NaN payloads too
        assert out.tobytes() == x.tobytes()


@OIP
@given(data=st.data(), datatype=datatypes)
def test_triton_json_tensors_parse_back_to_the_same_window(registered: Registered,
                                                           data: st.DataObject,
                                                           datatype: str) -> None:
    x = data.draw(windows(datatype, elements=finite_f32))  # JSON has no NaN
    header, raw = triton_request(x, datatype, binary=False)
    assert raw == b""
    (tensor,) = header["inputs"]
    out = window_from_values(tensor["name"], tensor["shape"], tensor["data"], registered.swab)
    assert out.dtype == np.float32
    assert out.shape == x.shape
    np.testing.assert_array_equal(out, x.astype(np.float32))


@OIP
@given(shape=shapes, datatype=datatypes, cut=st.integers(1, 64),
       extra=st.binary(min_size=1, max_size=16))
def test_bytes_short_of_the_shape_or_past_it_are_refused(registered: Registered,
                                                         shape: tuple[int, int, int],
                                                         datatype: str, cut: int,
                                                         extra: bytes) -> None:
    raw = as_bytes(np.zeros(shape), datatype)
    need = len(raw)
    for wrong in (raw[:-cut], raw + extra):  # at least 96 bytes: the cut leaves some
        err = refused(window_from_bytes, "window", list(shape), datatype, wrong,
                      registered.swab)
        assert err.message == (f"input 'window' with shape {list(shape)} and datatype "
                               f"{datatype} needs {need} bytes, got {len(wrong)}")


@OIP
@given(shape=shapes, other=shapes, datatype=datatypes)
def test_bytes_of_another_shape_are_refused(registered: Registered, shape: tuple[int, ...],
                                            other: tuple[int, ...], datatype: str) -> None:
    assume(np.prod(shape) != np.prod(other))
    raw = as_bytes(np.zeros(other), datatype)
    err = refused(window_from_bytes, "window", list(shape), datatype, raw, registered.swab)
    assert f"needs {int(np.prod(shape)) * int(LE[datatype][-1])} bytes" in err.message
    assert err.message.endswith(f"got {len(raw)}")


@OIP
@given(datatype=st.text(max_size=8).filter(lambda d: d not in LE), shape=shapes)
def test_a_datatype_other_than_fp32_or_fp64_is_refused(registered: Registered, datatype: str,
                                                       shape: tuple[int, ...]) -> None:
    raw = as_bytes(np.zeros(shape), "FP32")
    err = refused(window_from_bytes, "window", list(shape), datatype, raw, registered.swab)
    assert f"has datatype {datatype!r}; send FP32" in err.message


bad_dims = st.integers(max_value=0)
bad_shapes = st.one_of(
    st.lists(st.integers(1, 4), max_size=6).filter(lambda s: len(s) != 3),
    st.tuples(bad_dims, st.integers(1, 4), st.just(N)).map(list),
    st.tuples(st.integers(1, 4), bad_dims, st.just(N)).map(list),
    st.tuples(st.integers(1, 4), st.integers(1, 4), bad_dims).map(list))


@OIP
@given(shape=bad_shapes, datatype=datatypes)
def test_zero_negative_or_missing_dimensions_are_refused(swab: ModelVersion,
                                                         shape: list[int],
                                                         datatype: str) -> None:
    raw = bytes(4 * N)
    for err in (refused(window_from_bytes, "window", shape, datatype, raw, swab),
                refused(window_from_values, "window", shape, [0.0] * N, swab)):
        assert err.message.startswith(f"input shape {shape} is not [B, T, {N}]")
