"""The binary frame and estimate codecs."""

from __future__ import annotations

import numpy as np
import pytest

from client.wire import (
    HEADER_BYTES,
    FrameError,
    FrameMsg,
    ProtocolViolation,
    decode_binary,
    decode_estimates,
    encode_binary,
    encode_estimates,
    frame_from_json,
)


def test_frame_round_trip_with_and_without_fsr() -> None:
    rows = np.arange(10 * 24, dtype=np.float32).reshape(10, 24)
    fsr = np.linspace(0, 500, 10, dtype=np.float32)
    data = encode_binary(2**40 + 3, rows, fsr)
    assert len(data) == HEADER_BYTES + 4 * 10 * 25
    f = decode_binary(data)
    assert f.seq == 2**40 + 3
    assert f.binary
    np.testing.assert_array_equal(f.rows, rows)
    assert f.fsr is not None
    np.testing.assert_array_equal(f.fsr, fsr)
    g = decode_binary(encode_binary(1, rows))
    assert g.fsr is None
    assert g.rows.shape == (10, 24)


def test_header_layout_is_documented_little_endian() -> None:
    data = encode_binary(258, np.ones((2, 3), np.float32))
    assert data[:4] == b"TFS1"
    assert data[4] == 1
    assert data[5] == 0
    assert int.from_bytes(data[6:8], "little") == 3
    assert int.from_bytes(data[8:16], "little") == 258
    assert int.from_bytes(data[16:20], "little") == 2


@pytest.mark.parametrize("data", [b"TFS1", b"XXXX" + bytes(16),
                                  encode_binary(1, np.ones((2, 24), np.float32))[:-4]])
def test_malformed_binary_is_a_protocol_violation(data: bytes) -> None:
    with pytest.raises(ProtocolViolation):
        decode_binary(data)


def test_estimates_round_trip() -> None:
    adc = np.array([1.0, 2.0], np.float32)
    est = decode_estimates(encode_estimates(9, adc, adc / 120))
    assert est.seq == 9
    assert est.low_n is None
    np.testing.assert_array_equal(est.adc, adc)
    both = decode_estimates(encode_estimates(9, adc, adc, (adc - 1, adc + 1)))
    assert both.low_n is not None
    assert both.high_n is not None
    np.testing.assert_array_equal(both.high_n, adc + 1)


def test_ragged_json_frame_is_a_frame_error() -> None:
    with pytest.raises(FrameError) as err:
        frame_from_json(FrameMsg(type="frame", seq=1, samples=[[1.0, 2.0], [1.0]]))
    assert err.value.code == "bad_width"
