"""Malformed OIP requests over HTTP, encoded as Triton's client does and then broken: each
is a 400 whose error names what was wrong (the KServe V2 status for a bad request)."""

from __future__ import annotations

import json
from typing import Any

import httpx
import numpy as np
from hypothesis import assume, given
from hypothesis import strategies as st

from registry.services import ModelVersion
from tests.app.serving.oip_cases import LE, OIP, N, as_bytes, datatypes, shapes, triton_request

URL = "/v2/models/swab/infer"
HEADER = "Inference-Header-Content-Length"


def post(http: httpx.Client, header: dict[str, Any], raw: bytes) -> str:
    """POST a binary-tensor request; return its error, asserting the 400."""
    text = json.dumps(header).encode()
    r = http.post(URL, content=text + raw,
                  headers={HEADER: str(len(text)), "Content-Type": "application/octet-stream"})
    assert r.status_code == 400, r.text
    assert set(r.json()) == {"error"}
    error: str = r.json()["error"]
    return error


def _tensor(header: dict[str, Any], **fields: Any) -> dict[str, Any]:
    (tensor,) = header["inputs"]
    return {**header, "inputs": [{**tensor, **fields}]}


@OIP
@given(shape=shapes, datatype=datatypes, cut=st.integers(1, 64),
       extra=st.binary(min_size=1, max_size=16))
def test_truncated_bytes_or_trailing_bytes_are_a_400(http: httpx.Client,
                                                     shape: tuple[int, ...], datatype: str,
                                                     cut: int, extra: bytes) -> None:
    header, raw = triton_request(np.zeros(shape), datatype)
    n = len(raw)
    for wrong in (raw[:-cut], raw + extra):
        assert (f"input 'window' declares binary_data_size {n} but {len(wrong)} bytes follow "
                "the JSON header") in post(http, header, wrong)


@OIP
@given(shape=shapes, other=shapes, datatype=datatypes)
def test_a_binary_data_size_that_does_not_fit_the_shape_is_a_400(
        http: httpx.Client, shape: tuple[int, ...], other: tuple[int, ...],
        datatype: str) -> None:
    header, _ = triton_request(np.zeros(shape), datatype)
    raw = as_bytes(np.zeros(other), datatype)
    need = int(np.prod(shape)) * int(LE[datatype][-1])
    broken = _tensor(header, parameters={"binary_data_size": len(raw)})
    assume(len(raw) != need)
    assert (f"input 'window' with shape {list(shape)} and datatype {datatype} needs {need} "
            f"bytes, got {len(raw)}") in post(http, broken, raw)


@OIP
@given(shape=shapes, datatype=st.sampled_from(["INT32", "FP16", "BYTES", "fp32", "BOOL"]))
def test_a_datatype_other_than_fp32_or_fp64_is_a_400(http: httpx.Client,
                                                     shape: tuple[int, ...],
                                                     datatype: str) -> None:
    header, raw = triton_request(np.zeros(shape), "FP32")
    assert "inputs.0.datatype" in post(http, _tensor(header, datatype=datatype), raw)


@OIP
@given(dims=st.lists(st.integers(-3, 0), min_size=1, max_size=3), datatype=datatypes)
def test_zero_or_negative_dimensions_are_a_400(http: httpx.Client, dims: list[int],
                                               datatype: str) -> None:
    header, raw = triton_request(np.zeros((1, 1, N)), datatype)
    shape = [*dims, 1, N][:3] if len(dims) < 3 else dims
    assert f"input shape {shape} is not [B, T, {N}] with B, T ≥ 1" in post(
        http, _tensor(header, shape=shape), raw)


@OIP
@given(where=st.tuples(st.integers(0, 1), st.integers(0, 63), st.integers(0, N - 1)),
       value=st.sampled_from([np.nan, np.inf, -np.inf]), datatype=datatypes)
def test_non_finite_values_are_a_400_naming_the_first(http: httpx.Client, swab: ModelVersion,
                                                      where: tuple[int, int, int],
                                                      value: float, datatype: str) -> None:
    x = np.zeros((2, 64, N))
    x[where] = value
    header, raw = triton_request(x, datatype)
    b, t, f = where
    assert (f"NaN or infinite values, first at window {b}, sample {t}, feature "
            f"{swab.features[f].name!r}") in post(http, header, raw)


def test_an_fp64_value_past_fp32s_range_is_a_400(http: httpx.Client) -> None:
    x = np.zeros((1, 64, N))
    x[0, 3, 5] = 1e300
    header, raw = triton_request(x, "FP64")
    assert "input 'window' has a value outside FP32's range" in post(http, header, raw)


def test_a_json_integer_past_floats_range_is_a_400_not_a_500(http: httpx.Client) -> None:
    data = [0] * (64 * N - 1) + [10**400]
    r = http.post(URL, json={"inputs": [{"name": "window", "shape": [1, 64, N],
                                         "datatype": "FP32", "data": data}]})
    assert r.status_code == 400, r.text
    assert "outside FP32's range" in r.json()["error"]
