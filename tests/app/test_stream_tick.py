"""The compiled tick kernels against the numpy code and the reference encoder they replace."""

from __future__ import annotations

import numpy as np
import pytest

from app.streaming._tick import answer_rows, put_rows, record_rows, take_rows
from client.wire import decode_estimates, encode_estimates

COEFFS = np.array([2.5e-7, -1.1e-4, 1 / 120.0, 0.02])  # a cubic FSR calibration


def _newton(adc: np.ndarray, coeffs: np.ndarray = COEFFS) -> np.ndarray:
    """``LoadedModel.to_newton``."""
    return np.polyval(coeffs, adc.astype(np.float64)).astype(np.float32)


def test_take_and_put_rows_equal_fancy_indexing() -> None:
    rng = np.random.default_rng(0)
    src = rng.standard_normal((9, 5)).astype(np.float32)
    idx = np.array([4, 0, 8, 4], np.int64)
    out = np.empty((4, 5), np.float32)
    take_rows(src, idx, out)
    np.testing.assert_array_equal(out, src[idx])
    dst, ref = src.copy(), src.copy()
    new = rng.standard_normal((3, 5)).astype(np.float32)
    put_rows(dst, idx[:3], new)
    ref[idx[:3]] = new
    np.testing.assert_array_equal(dst, ref)


def test_row_kernels_refuse_bad_indices_and_shapes() -> None:
    src = np.zeros((3, 2), np.float32)
    with pytest.raises(IndexError, match="row 3 out of range for 3 rows"):
        take_rows(src, np.array([0, 3]), np.empty((2, 2), np.float32))
    with pytest.raises(IndexError, match="row -1"):
        put_rows(src, np.array([-1]), np.zeros((1, 2), np.float32))
    with pytest.raises(ValueError, match="out is 2×3, expected 2×2"):
        take_rows(src, np.array([0, 1]), np.empty((2, 3), np.float32))


@pytest.mark.parametrize(("b", "n"), [(1, 1), (5, 10), (17, 64)])
@pytest.mark.parametrize("headroom", [0, 16])
def test_answer_rows_writes_the_reference_messages(b: int, n: int, headroom: int) -> None:
    """Newton as ``to_newton``; each message byte for byte client.wire's, intervals mixed."""
    rng = np.random.default_rng(b * 100 + n)
    adc = (rng.standard_normal((b, n)) * 400 + 900).astype(np.float32)
    half_width = rng.uniform(5, 50, 20).astype(np.float32)
    half_width[::3] = np.nan  # those slots have no interval
    slots = rng.choice(20, b, replace=False).astype(np.int64)
    seqs = rng.integers(0, 2**63, b, dtype=np.uint64)
    seqs[0] = 2**64 - 1
    newton = np.empty_like(adc)
    buf, spans = answer_rows(adc, slots, seqs, COEFFS, half_width, newton, headroom)
    np.testing.assert_array_equal(newton, _newton(adc))  # bit for bit
    assert spans[0, 0] == headroom
    assert (spans[1:, 0] - spans[:-1, 1] == headroom).all()
    assert spans[-1, 1] == len(buf)
    for j in range(b):
        q = half_width[slots[j]]
        interval = None if np.isnan(q) else (_newton(adc[j] - q), _newton(adc[j] + q))
        ref = encode_estimates(int(seqs[j]), adc[j], newton[j], interval)
        got = buf[spans[j, 0]:spans[j, 1]].tobytes()
        assert got == ref
        assert decode_estimates(got).seq == int(seqs[j])


def _record_reference(est: np.ndarray, fsr: np.ndarray, count: np.ndarray,
                      frames: np.ndarray, last: np.ndarray, slots: np.ndarray,
                      values: np.ndarray, fsr_values: np.ndarray | None, now: float) -> None:
    """The numpy ``LiveRows.record_many`` that ``record_rows`` replaced."""
    h, n = est.shape[1], values.shape[1]
    seen = count[slots]
    if n > h:
        values, seen = values[:, -h:], seen + n - h
        fsr_values = None if fsr_values is None else fsr_values[:, -h:]
    pos = (seen[:, None] + np.arange(values.shape[1])) % h
    est[slots[:, None], pos] = values
    fsr[slots[:, None], pos] = np.nan if fsr_values is None else fsr_values
    count[slots] += n
    frames[slots] += 1
    last[slots] = now


@pytest.mark.parametrize("with_fsr", [False, True])
def test_record_rows_equals_the_numpy_ring_write(with_fsr: bool) -> None:
    rng = np.random.default_rng(3)
    h, cap = 7, 6
    mine = [np.zeros((cap, h), np.float32), np.zeros((cap, h), np.float32),
            np.zeros(cap, np.int64), np.zeros(cap, np.int64), np.zeros(cap)]
    ref = [a.copy() for a in mine]
    for step, n in enumerate([3, 5, 1, 9, 7, 2]):  # frames shorter and longer than h
        slots = rng.choice(cap, 4, replace=False).astype(np.int64)
        values = rng.standard_normal((4, n)).astype(np.float32)
        fsr = rng.standard_normal((4, n)).astype(np.float32) if with_fsr else None
        record_rows(*mine, slots, values, fsr, float(step))
        _record_reference(*ref, slots, values, fsr, float(step))
        for a, b in zip(mine, ref, strict=True):
            np.testing.assert_array_equal(a, b)
