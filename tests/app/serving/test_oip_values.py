"""Windows from JSON (or protobuf) numbers: the input's name and shape checked, the values
reshaped to it as FP32, and every malformed tensor refused with an error naming what."""

from __future__ import annotations

import numpy as np
import pytest

from app.serving.oip import window_from_bytes, window_from_values
from registry.services import ModelVersion
from tests.app.serving.conftest import Registered
from tests.app.serving.oip_cases import N, refused

SHAPE_RULE = f"is not [B, T, {N}] with B, T ≥ 1 (swab@1 takes {N} inputs)"
BAD_SHAPES = [[N], [64, N], [1, 1, 64, N], [0, 64, N], [1, 0, N], [1, 64, 0], [-1, 64, N],
              [1, -64, N], [1, 64, -N], [0, 0, 0]]


def test_flat_values_are_reshaped_to_the_shape_as_fp32(swab: ModelVersion) -> None:
    x = np.arange(2 * 3 * N, dtype=np.float64).reshape(2, 3, N) / 7
    out = window_from_values("window", [2, 3, N], x.reshape(-1).tolist(), swab)
    assert out.dtype == np.float32
    assert out.shape == (2, 3, N)
    np.testing.assert_array_equal(out, x.astype(np.float32))


def test_values_nested_like_the_shape_are_taken(swab: ModelVersion) -> None:
    x = np.linspace(-1, 1, 2 * N, dtype=np.float32).reshape(1, 2, N)
    np.testing.assert_array_equal(window_from_values("window", [1, 2, N], x.tolist(), swab), x)


def test_the_smallest_window_one_sample_of_one_window_is_taken(swab: ModelVersion) -> None:
    assert window_from_values("window", [1, 1, N], [0.5] * N, swab).shape == (1, 1, N)
    assert window_from_bytes("window", (1, 1, N), "FP32", bytes(4 * N), swab).shape == (1, 1, N)


@pytest.mark.parametrize("name", ["x", "Window", "window ", ""])
def test_an_input_of_another_name_is_refused_naming_the_one_input(swab: ModelVersion,
                                                                   name: str) -> None:
    for err in (refused(window_from_values, name, [1, 1, N], [0.0] * N, swab),
                refused(window_from_bytes, name, [1, 1, N], "FP32", bytes(4 * N), swab)):
        assert err.details == {"input": name, "expected": "window"}
        assert f"unknown input {name!r}" in err.message
        assert f"swab@1's one input is named 'window', shape [B, T, {N}] with T ≥ 64" \
            in err.message


@pytest.mark.parametrize("shape", BAD_SHAPES)
def test_a_shape_not_of_three_positive_dimensions_is_refused(swab: ModelVersion,
                                                             shape: list[int]) -> None:
    for err in (refused(window_from_values, "window", shape, [0.0] * N, swab),
                refused(window_from_bytes, "window", shape, "FP32", bytes(4 * N), swab)):
        assert err.message == f"input shape {shape} {SHAPE_RULE}"


def test_the_shape_rule_names_the_versions_channel_count(registered: Registered) -> None:
    err = refused(window_from_values, "window", [1, 20, 0], [], registered.rig)
    assert err.message == "input shape [1, 20, 0] is not [B, T, 3] with B, T ≥ 1 (rig@1 " \
        "takes 3 inputs)"


NOT_NUMBERS = "input data must be numbers (flat row-major, or nested like the shape)"


@pytest.mark.parametrize(("data", "got"), [
    (["a"] * N, "; got strings"), (["1.5"] * N, "; got strings"),
    ([True] * N, "; got true/false"), ([1 + 2j] * N, "; got complex numbers"),
    ([{}] * N, "; got dict {}"), ([None, "x"] + [0.0] * (N - 2), "; got str 'x'"),
    ([None, True] + [0.0] * (N - 2), "; got bool True"),
    ([10**400, "2.0"] + [0.0] * (N - 2), "; got str '2.0'"),
    ([10**400, False] + [0.0] * (N - 2), "; got bool False"),
    ([[1.0, 2.0], [3.0]], ""), ([[0.0] * N, "x"], "")])
def test_values_that_are_not_numbers_are_refused(swab: ModelVersion, data: object,
                                                 got: str) -> None:
    # Numeric strings and booleans too: numpy would read them as numbers without a word.
    err = refused(window_from_values, "window", [1, 1, N], data, swab)
    assert err.message == NOT_NUMBERS + got


@pytest.mark.parametrize(("count", "shape"), [(47, [1, 2, N]), (49, [1, 2, N]), (0, [1, 1, N]),
                                              (N, [2, 1, N])])
def test_a_value_count_that_does_not_fill_the_shape_is_refused(swab: ModelVersion, count: int,
                                                               shape: list[int]) -> None:
    err = refused(window_from_values, "window", shape, [0.0] * count, swab)
    need = shape[0] * shape[1] * N
    assert err.message == f"input has {count} values but shape {shape} needs {need}"


def test_a_shape_too_large_for_int64_is_counted_exactly(swab: ModelVersion) -> None:
    shape = [2**40, 2**40, N]
    err = refused(window_from_values, "window", shape, [0.0] * N, swab)
    assert err.message.endswith(f"needs {2**80 * N}")


@pytest.mark.parametrize("value", [10**400, -(10**400), 1e39, -3.5e38])
def test_a_number_outside_fp32s_range_is_refused_not_an_internal_error(
        swab: ModelVersion, value: float) -> None:
    err = refused(window_from_values, "window", [1, 1, N], [0.0] * (N - 1) + [value], swab)
    assert err.message == "input 'window' has a value outside FP32's range (±3.4e38)"
    assert err.details == {"input": "window"}


def test_nested_data_of_mixed_python_numbers_is_checked_value_by_value(
        swab: ModelVersion) -> None:
    # An object array (a null or an int past int64 among floats) nested like the shape: each
    # value is checked, not each row.
    ok = window_from_values("window", [1, 2, N], [[[None] + [1.0] * (N - 1), [2**70] * N]], swab)
    assert np.isnan(ok[0, 0, 0])
    assert ok[0, 1, 0] == np.float32(2**70)
    err = refused(window_from_values, "window", [1, 2, N], [[[10**400] * N, [0.0] * N]], swab)
    assert err.message == "input 'window' has a value outside FP32's range (±3.4e38)"


def test_json_nulls_are_missing_samples_for_the_window_check(swab: ModelVersion) -> None:
    out = window_from_values("window", [1, 1, N], [None, 2**70] + [0.0] * (N - 2), swab)
    assert np.isnan(out[0, 0, 0])
    assert out[0, 0, 1] == np.float32(2**70)


def test_nan_and_infinities_pass_on_to_the_window_check(swab: ModelVersion) -> None:
    data = [float("nan"), float("inf"), float("-inf")] + [0.0] * (N - 3)
    out = window_from_values("window", [1, 1, N], data, swab)
    assert np.isnan(out[0, 0, 0])
    assert out[0, 0, 1:3].tolist() == [np.inf, -np.inf]
