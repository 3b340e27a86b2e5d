"""JSON frames and estimates, and the errors the stream answers with: fields, dtypes, the
documented rounding (ADC to 3 decimals, newton to 5) and what each error names."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from numpy.typing import NDArray

from client.wire import (
    CloseCode,
    FrameError,
    FrameMsg,
    ProtocolViolation,
    estimates_from_json,
    estimates_json,
    frame_from_json,
)
from tests.client.wire_cases import (
    WIRE,
    arrays,
    assert_rows_and_labels,
    bits,
    finite_f32,
    seqs,
    with_column,
)


def _frame_error(**fields: object) -> FrameError:
    with pytest.raises(FrameError) as err:
        frame_from_json(FrameMsg(type="frame", seq=7, **fields))  # type: ignore[arg-type]
    assert err.value.seq == 7
    return err.value


@WIRE
@given(case=with_column(elements=finite_f32, min_rows=1))
def test_a_json_frame_becomes_float32_rows_and_labels(
        case: tuple[NDArray[np.float32], NDArray[np.float32]]) -> None:
    rows, fsr = case
    f = frame_from_json(FrameMsg(type="frame", seq=3, samples=rows.tolist(), fsr=fsr.tolist()))
    assert (f.seq, f.binary) == (3, False)
    assert_rows_and_labels(f, rows, fsr)


def test_a_json_frame_without_labels_has_none() -> None:
    f = frame_from_json(FrameMsg(type="frame", seq=0, samples=[[1.0, 2.0, 3.0]] * 2))
    assert f.fsr is None
    assert f.rows.shape == (2, 3)


def test_ragged_json_samples_are_a_bad_width_error_asking_for_equal_rows() -> None:
    err = _frame_error(samples=[[1.0, 2.0], [1.0]])
    assert err.code == "bad_width"
    assert "samples are ragged" in err.message
    assert err.message.endswith("send rows of equal width")


def test_no_samples_at_all_are_a_bad_width_error() -> None:
    err = _frame_error(samples=[])
    assert err.code == "bad_width"
    assert err.message == "samples must be a list of rows"


@pytest.mark.parametrize(("n", "width", "labels"), [(2, 3, 3), (2, 3, 1), (3, 2, 2), (1, 1, 0)])
def test_labels_not_one_per_sample_are_a_bad_fsr_error_naming_both_counts(
        n: int, width: int, labels: int) -> None:
    err = _frame_error(samples=[[0.0] * width] * n, fsr=[1.0] * labels)
    assert err.code == "bad_fsr"
    assert f"fsr has {labels} values for {n} samples" in err.message


@WIRE
@given(seq=seqs, parts=arrays(4, elements=finite_f32))
def test_json_estimates_round_trip_to_the_documented_decimals(
        seq: int, parts: NDArray[np.float32]) -> None:
    adc, newton, low, high = parts
    msg = json.loads(json.dumps(estimates_json(seq, adc, newton, (low, high))))
    assert set(msg) == {"type", "seq", "adc", "newton", "low_n", "high_n"}
    assert (msg["type"], msg["seq"]) == ("estimates", seq)
    est = estimates_from_json(msg)
    assert est.seq == seq
    assert est.low_n is not None
    assert est.high_n is not None
    for got, want, decimals in ((est.adc, adc, 3), (est.newton, newton, 5),
                                (est.low_n, low, 5), (est.high_n, high, 5)):
        assert got.dtype == np.float32
        np.testing.assert_array_equal(bits(got), bits(np.round(want, decimals)))


def test_json_estimates_round_adc_to_3_decimals_and_newton_to_5() -> None:
    v = np.array([1.2345678, -0.0000456, 2.5], np.float32)
    msg = estimates_json(1, v, v, (v, v))
    assert msg["adc"] == pytest.approx([1.235, 0.0, 2.5], abs=1e-7)
    for key in ("newton", "low_n", "high_n"):
        assert msg[key] == pytest.approx([1.23457, -0.00005, 2.5], abs=1e-7)


def test_json_estimates_keep_the_interval_bounds_apart() -> None:
    one = np.ones(2, np.float32)
    msg = estimates_json(2, one, one, (one * 3, one * 4))
    assert (msg["low_n"], msg["high_n"]) == ([3.0, 3.0], [4.0, 4.0])


def test_json_estimates_without_an_interval_have_no_bounds() -> None:
    adc = np.array([100.0, 200.0], np.float32)
    msg = estimates_json(5, adc, adc / np.float32(100))
    assert msg == {"type": "estimates", "seq": 5, "adc": [100.0, 200.0], "newton": [1.0, 2.0]}
    est = estimates_from_json(msg)
    assert (est.seq, est.low_n, est.high_n) == (5, None, None)
    np.testing.assert_array_equal(est.adc, adc)
    np.testing.assert_array_equal(est.value, adc / 100)
    assert est.adc.dtype == est.newton.dtype == np.float32


def test_a_frame_error_message_carries_its_code_text_and_seq() -> None:
    err = FrameError("bad_rows", "frame has 0 samples", 4)
    assert str(err) == "frame has 0 samples"
    assert err.to_message() == {"type": "error", "code": "bad_rows",
                                "message": "frame has 0 samples", "seq": 4}
    assert FrameError("unavailable", "retry later").to_message()["seq"] is None


def test_a_protocol_violation_closes_with_1002_unless_told_another_code() -> None:
    v = ProtocolViolation("not a message of this protocol")
    assert (v.reason, v.code, str(v)) == ("not a message of this protocol", 1002,
                                          "not a message of this protocol")
    assert ProtocolViolation("too big", CloseCode.TOO_BIG).code == 1009
