"""Round trips of the binary codecs: every field and every float32 bit comes back."""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import given
from numpy.typing import NDArray

from client.wire import (
    HEADER_BYTES,
    decode_binary,
    decode_estimates,
    encode_binary,
    encode_estimates,
)
from tests.client.wire_cases import (
    HEADER,
    WIRE,
    arrays,
    assert_rows_and_labels,
    bits,
    frame_header,
    matrices,
    seqs,
    with_column,
)


@WIRE
@given(seq=seqs, rows=matrices())
def test_a_frame_without_labels_decodes_to_its_seq_and_exact_rows(
        seq: int, rows: NDArray[np.float32]) -> None:
    data = encode_binary(seq, rows)
    assert len(data) == HEADER_BYTES + 4 * rows.size
    f = decode_binary(data)
    assert f.seq == seq
    assert f.binary is True
    assert f.fsr is None
    assert f.rows.dtype == np.float32
    assert f.rows.shape == rows.shape
    np.testing.assert_array_equal(bits(f.rows), bits(rows))


@WIRE
@given(seq=seqs, case=with_column())
def test_a_frame_with_a_label_column_decodes_to_rows_and_labels_apart(
        seq: int, case: tuple[NDArray[np.float32], NDArray[np.float32]]) -> None:
    rows, fsr = case
    data = encode_binary(seq, rows, fsr)
    assert HEADER.unpack_from(data)[2:4] == (1, rows.shape[1] + 1)  # flags, width
    f = decode_binary(data)
    assert (f.seq, f.binary) == (seq, True)
    assert_rows_and_labels(f, rows, fsr)


def test_the_frame_header_is_the_documented_layout() -> None:
    rows = np.arange(6, dtype=np.float32).reshape(2, 3)
    data = encode_binary(2**63 + 5, rows, np.array([7, 8], np.float32))
    assert HEADER.unpack_from(data) == (b"TFS1", 1, 1, 4, 2**63 + 5, 2)
    body = np.frombuffer(data, "<f4", offset=HEADER_BYTES)
    np.testing.assert_array_equal(body, [0, 1, 2, 7, 3, 4, 5, 8])  # row-major, label last


def test_big_endian_or_column_major_rows_are_sent_as_little_endian_rows() -> None:
    want = np.array([[1.5, -2.25, 3.0], [0.1, 1e30, -0.0]], np.float32)
    sent = encode_binary(4, want, want[:, 0])
    for rows in (want.astype(">f4"), np.asfortranarray(want)):
        assert encode_binary(4, rows, want[:, 0].astype(">f4")) == sent
        assert encode_binary(4, rows) == encode_binary(4, want)


def test_rows_and_labels_given_as_lists_are_sent_as_float32() -> None:
    want = np.array([[1.5, -2.25], [0.1, 7.0]], np.float32)
    rows: Any = want.tolist()  # what an untyped caller may pass: numpy converts it
    labels: Any = [3.0, 4.0]
    assert encode_binary(1, rows, labels) == encode_binary(1, want, np.array(labels, np.float32))
    assert encode_binary(1, rows) == encode_binary(1, want)


def test_a_frame_of_one_label_column_and_no_features_decodes() -> None:
    f = decode_binary(encode_binary(3, np.zeros((2, 0), np.float32), np.array([5, 6], np.float32)))
    assert f.rows.shape == (2, 0)
    assert f.fsr is not None
    np.testing.assert_array_equal(f.fsr, [5, 6])


def test_a_header_alone_is_a_frame_of_no_rows() -> None:
    f = decode_binary(frame_header(width=24, seq=9))
    assert (f.seq, f.rows.shape, f.fsr) == (9, (0, 24), None)


def test_a_zero_width_frame_decodes_for_the_stream_to_refuse() -> None:
    # rows × 0 floats is a well-formed frame; the stream's checks answer bad_width.
    f = decode_binary(frame_header(width=0, rows=5, seq=1))
    assert (f.seq, f.rows.shape, f.fsr) == (1, (5, 0), None)


@WIRE
@given(seq=seqs, parts=arrays(2))
def test_estimates_without_an_interval_decode_to_their_seq_and_exact_values(
        seq: int, parts: NDArray[np.float32]) -> None:
    adc, newton = parts
    data = encode_estimates(seq, adc, newton)
    assert HEADER.unpack_from(data) == (b"TFE1", 2, 0, 0, seq, adc.size)
    assert len(data) == HEADER.size + 8 * adc.size
    est = decode_estimates(data)
    assert est.seq == seq
    assert (est.low_n, est.high_n) == (None, None)
    for got, want in ((est.adc, adc), (est.newton, newton)):
        assert got.shape == want.shape
        np.testing.assert_array_equal(bits(got), bits(want))
    assert est.value is est.newton


@WIRE
@given(seq=seqs, parts=arrays(4))
def test_estimates_with_an_interval_decode_to_all_four_arrays_in_order(
        seq: int, parts: NDArray[np.float32]) -> None:
    adc, newton, low, high = parts
    data = encode_estimates(seq, adc, newton, (low, high))
    assert HEADER.unpack_from(data) == (b"TFE1", 2, 1, 0, seq, adc.size)
    est = decode_estimates(data)
    assert est.seq == seq
    assert est.low_n is not None
    assert est.high_n is not None
    for got, want in ((est.adc, adc), (est.newton, newton), (est.low_n, low),
                      (est.high_n, high)):
        assert got.shape == want.shape
        np.testing.assert_array_equal(bits(got), bits(want))


def test_big_endian_estimates_are_sent_as_little_endian_float32() -> None:
    adc = np.array([1.5, 2.5, -3.0], np.float32)
    newton = adc / np.float32(4)
    want = encode_estimates(1, adc, newton, (adc - 1, adc + 1))
    big = adc.astype(">f4")
    assert encode_estimates(1, big, newton.astype(">f4"),
                            (adc - 1, (adc + 1).astype(">f4"))) == want
    assert encode_estimates(1, big, newton.astype(">f4")) == encode_estimates(1, adc, newton)
