"""Malformed binary messages are refused: a frame with a protocol violation (the server closes
with 1002), an estimates message with a ValueError; each names what was wrong."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from numpy.typing import NDArray

from client.wire import (
    CloseCode,
    FrameError,
    ProtocolViolation,
    decode_binary,
    decode_estimates,
    encode_binary,
    encode_estimates,
)
from tests.client.wire_cases import (
    WIRE,
    estimates_header,
    floats_le,
    frame_header,
    matrices,
)


def _violation(data: bytes) -> ProtocolViolation:
    with pytest.raises(ProtocolViolation) as err:
        decode_binary(data)
    assert err.value.code == CloseCode.PROTOCOL == 1002
    assert str(err.value) == err.value.reason
    return err.value


@WIRE
@given(data=st.binary(max_size=19))
def test_a_message_shorter_than_the_header_is_a_protocol_violation(data: bytes) -> None:
    reason = _violation(data).reason
    assert f"of {len(data)} bytes" in reason
    assert "20-byte frame header" in reason


@WIRE
@given(magic=st.binary(min_size=4, max_size=4), rows=matrices())
def test_a_frame_with_another_magic_is_a_protocol_violation(
        magic: bytes, rows: NDArray[np.float32]) -> None:
    assume(magic != b"TFS1")
    reason = _violation(magic + encode_binary(1, rows)[4:]).reason
    assert repr(magic) in reason
    assert "not a b'TFS1' samples frame" in reason


@WIRE
@given(kind=st.integers(0, 255).filter(lambda k: k != 1), rows=matrices())
def test_a_frame_of_another_kind_is_a_protocol_violation(
        kind: int, rows: NDArray[np.float32]) -> None:
    data = encode_binary(1, rows)
    reason = _violation(data[:4] + bytes([kind]) + data[5:]).reason
    assert f"kind {kind}," in reason


def test_an_estimates_message_sent_as_a_frame_is_a_protocol_violation() -> None:
    adc = np.ones(3, np.float32)
    _violation(encode_estimates(1, adc, adc))


@WIRE
@given(rows=matrices(), extra=st.binary(min_size=1, max_size=9))
def test_a_frame_with_trailing_bytes_is_a_protocol_violation(
        rows: NDArray[np.float32], extra: bytes) -> None:
    n, width = rows.shape
    expected = 20 + 4 * n * width
    reason = _violation(encode_binary(1, rows) + extra).reason
    assert f"says {n} rows × {width} floats ({expected} bytes)" in reason
    assert f"has {expected + len(extra)} bytes" in reason


@WIRE
@given(rows=matrices(), cut=st.integers(1, 9))
def test_a_truncated_frame_is_a_protocol_violation(rows: NDArray[np.float32], cut: int) -> None:
    data = encode_binary(1, rows, rows[:, 0] if rows.shape[1] else None)
    assume(len(data) - cut >= 20)
    assert f"has {len(data) - cut} bytes" in _violation(data[:-cut]).reason


@WIRE
@given(rows=st.integers(0, 2**32 - 1), width=st.integers(0, 2**16 - 1),
       floats=st.integers(0, 12))
def test_a_header_decodes_only_with_exactly_the_bytes_it_announces(
        rows: int, width: int, floats: int) -> None:
    data = frame_header(width=width, rows=rows) + bytes(4 * floats)
    if rows * width == floats:
        assert decode_binary(data).rows.shape == (rows, width)
    else:
        assert f"{rows} rows × {width} floats" in _violation(data).reason


@pytest.mark.parametrize("rows", [0, 1, 5])
def test_the_label_flag_on_a_zero_width_frame_is_a_bad_width_error(rows: int) -> None:
    # Well-formed (the length matches) but unusable: answered, and the stream goes on.
    with pytest.raises(FrameError) as err:
        decode_binary(frame_header(flags=1, width=0, rows=rows, seq=12))
    assert (err.value.code, err.value.seq) == ("bad_width", 12)
    assert err.value.message == "the FSR flag needs at least one column"


@pytest.mark.parametrize("flags", [2, 3, 0x80, 0xFF])
def test_a_frame_with_an_undefined_flag_bit_is_a_protocol_violation(flags: int) -> None:
    # A later version's flag must not be misread as this version's frame.
    reason = _violation(frame_header(flags=flags, width=2, rows=1) + floats_le([1, 2])).reason
    assert reason == (f"binary frame sets flag bits {flags & 0xFE:#04x}, which this protocol "
                      "does not define (bit 0 only: the label column)")


@pytest.mark.parametrize("flags", [2, 3, 0x80])
def test_an_estimates_message_with_an_undefined_flag_bit_is_refused(flags: int) -> None:
    with pytest.raises(ValueError, match="does not define") as err:
        decode_estimates(estimates_header(flags=flags, n=1) + bytes(16 if flags & 1 else 8))
    assert str(err.value) == (f"estimates message sets flag bits {flags & 0xFE:#04x}, which "
                              "this protocol does not define (bit 0 only: the interval)")


@pytest.mark.parametrize(("magic", "kind"), [(b"TFE2", 2), (b"TFS1", 2), (b"TFE1", 1),
                                             (b"TFE1", 0)])
def test_an_estimates_message_with_another_magic_or_kind_is_refused(
        magic: bytes, kind: int) -> None:
    with pytest.raises(ValueError, match="not an estimates message") as err:
        decode_estimates(estimates_header(magic=magic, kind=kind, n=1) + floats_le([1, 2]))
    assert f"{magic!r} kind {kind}" in str(err.value)


@pytest.mark.parametrize(("flags", "n", "size"), [(0, 2, 12), (0, 2, 20), (1, 2, 16),
                                                  (1, 1, 8), (0, 0, 4), (1, 3, 52),
                                                  (0, 2, 17), (1, 1, 15), (0, 0, 1)])
def test_an_estimates_message_of_the_wrong_size_is_refused(flags: int, n: int,
                                                           size: int) -> None:
    k = 4 if flags else 2
    with pytest.raises(ValueError, match="estimates message has") as err:
        decode_estimates(estimates_header(flags=flags, n=n) + bytes(size))
    assert f"estimates message has {size} bytes of values" in str(err.value)
    assert f"expected {k * n} float32 ({4 * k * n} bytes)" in str(err.value)


@pytest.mark.parametrize("size", [0, 1, 19])
def test_an_estimates_message_shorter_than_its_header_is_refused(size: int) -> None:
    with pytest.raises(ValueError, match="shorter than") as err:
        decode_estimates(estimates_header(n=0)[:size])
    assert f"estimates message of {size} bytes" in str(err.value)
    assert "20-byte header" in str(err.value)


def test_an_estimates_header_alone_is_estimates_of_no_samples() -> None:
    est = decode_estimates(estimates_header(seq=4))
    assert (est.seq, est.adc.shape, est.newton.shape, est.low_n) == (4, (0,), (0,), None)


@WIRE
@given(data=st.binary(max_size=40))
def test_any_bytes_decode_to_estimates_or_a_value_error(data: bytes) -> None:
    try:
        est = decode_estimates(data)
    except ValueError:
        return
    assert data[:5] == b"TFE1\x02"
    assert len(data) == 20 + 4 * est.adc.size * (4 if est.low_n is not None else 2)
