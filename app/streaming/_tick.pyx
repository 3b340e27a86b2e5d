# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""The per-row work of a stream tick, compiled: pool rows in and out, and the answers.

Why by hand and in Cython: a tick of the 300-robot load steps ~45 frames, and around its
one ONNX Runtime call it made ~25 numpy calls (fancy-index gathers and scatters of the
pool's rows, the FSR calibration polynomial, the estimates messages, the dashboard's ring
rows). Each costs a few µs whatever its size: ~200 µs a tick, 0.45 µs a sample, a fifth
of the model's own cost (docs/results/streaming.md). numpy has no call that does a
tick's answers in one pass; these loops do, in the numpy functions' exact arithmetic:

* ``take_rows`` / ``put_rows``: ``out[:] = src[idx]`` and ``dst[idx] = src`` for
  float32 rows (``StatePool``'s gathers and scatters).
* ``answer_rows``: for (B, n) forces in ADC, the newton values (``np.polyval`` in
  float64, cast to float32, as ``LoadedModel.to_newton``), the interval bounds where the
  slot has a half-width, and every frame's binary estimates message (client.wire's
  layout) in one buffer, frame j at ``spans[j, 0]:spans[j, 1]``, with room in front of
  each for the WebSocket header (the socket path sends them where they are).
* ``record_rows``: ``LiveRows.record_many``: each frame's values into its ring row.

tests/app/test_stream_tick.py checks each against the numpy code it replaces.
"""

import sys

import numpy as np

from libc.stdint cimport int64_t, uint8_t, uint32_t, uint64_t
from libc.string cimport memcpy
from libc.math cimport NAN, isnan

from client.wire import ESTIMATE_MAGIC, FLAG_INTERVAL, HEADER_BYTES, KIND_ESTIMATES

cdef Py_ssize_t _HEAD = 20
cdef uint8_t _KIND = 2
cdef uint8_t _FLAG_IV = 1
assert sys.byteorder == "little"  # the messages' floats are written as they are in memory
assert (ESTIMATE_MAGIC == b"TFE1" and HEADER_BYTES == _HEAD and KIND_ESTIMATES == _KIND
        and FLAG_INTERVAL == _FLAG_IV)


cdef inline void _check_rows(Py_ssize_t nrows, const int64_t[::1] idx, str name) except *:
    cdef Py_ssize_t j
    for j in range(idx.shape[0]):
        if idx[j] < 0 or idx[j] >= nrows:
            raise IndexError(f"{name}: row {idx[j]} out of range for {nrows} rows")


def take_rows(const float[:, ::1] src, const int64_t[::1] idx, float[:, ::1] out) -> None:
    """``out[:] = src[idx]`` (float32 rows)."""
    _copy_rows(out, src, idx, True, "take_rows")


def put_rows(float[:, ::1] dst, const int64_t[::1] idx, const float[:, ::1] src) -> None:
    """``dst[idx] = src`` (float32 rows; a repeated index: the last row wins, as numpy)."""
    _copy_rows(dst, src, idx, False, "put_rows")


cdef void _copy_rows(float[:, ::1] dst, const float[:, ::1] src, const int64_t[::1] idx,
                     bint gather, str name) except *:
    """gather: ``dst[j] = src[idx[j]]``; else ``dst[idx[j]] = src[j]``."""
    cdef Py_ssize_t j, w = src.shape[1]
    cdef Py_ssize_t packed = dst.shape[0] if gather else src.shape[0]  # the batch side
    if packed != idx.shape[0] or dst.shape[1] != w:
        raise ValueError(f"{name}: {'out' if gather else 'src'} is {packed}×"
                         f"{dst.shape[1] if gather else w}, expected {idx.shape[0]}×"
                         f"{w if gather else dst.shape[1]}")
    _check_rows(src.shape[0] if gather else dst.shape[0], idx, name)
    if w == 0:
        return
    for j in range(idx.shape[0]):
        if gather:
            memcpy(&dst[j, 0], &src[idx[j], 0], w * sizeof(float))
        else:
            memcpy(&dst[idx[j], 0], &src[j, 0], w * sizeof(float))


cdef inline float _newton(const double[::1] c, float adc) noexcept nogil:
    # np.polyval: y = zeros_like(x); y = y * x + p for each coefficient (float64), then
    # .astype(float32). Compiled with -ffp-contract=off (setup.py), so no fused multiply-add
    # changes a rounding.
    cdef double x = adc, y = 0.0
    cdef Py_ssize_t k
    for k in range(c.shape[0]):
        y = y * x + c[k]
    return <float>y


cdef inline void _put_u32(uint8_t* p, uint32_t v) noexcept nogil:
    p[0] = v & 0xFF
    p[1] = (v >> 8) & 0xFF
    p[2] = (v >> 16) & 0xFF
    p[3] = (v >> 24) & 0xFF


def answer_rows(const float[:, ::1] adc, const int64_t[::1] slots,
                const uint64_t[::1] seqs, const double[::1] coeffs,
                const float[::1] half_width, float[:, ::1] newton, Py_ssize_t headroom=0):
    """Write the newton values into ``newton`` and return (messages, spans).

    ``adc``: the (B, n) forces; ``half_width[slots[j]]`` the interval half-width of frame
    j's slot in ADC (NaN: no interval). ``messages`` (uint8) holds frame j's estimates
    message at ``spans[j, 0]:spans[j, 1]`` (``spans``: (B, 2) int64), each after
    ``headroom`` free bytes, where a WebSocket frame header can be written in front of it
    (picows' ``send_reuse_external_buffer``).
    """
    cdef Py_ssize_t b = adc.shape[0], n = adc.shape[1], j, k
    if (slots.shape[0] != b or seqs.shape[0] != b or newton.shape[0] != b
            or newton.shape[1] != n):
        raise ValueError(f"answer_rows: {b} frames of {n} forces, but {slots.shape[0]} slots, "
                         f"{seqs.shape[0]} seqs and newton {newton.shape[0]}×{newton.shape[1]}")
    if headroom < 0 or headroom % 4:
        raise ValueError(f"answer_rows: headroom must be a multiple of 4, got {headroom}")
    _check_rows(half_width.shape[0], slots, "answer_rows")
    spans_a = np.empty((b, 2), np.int64)
    cdef int64_t[:, ::1] spans = spans_a
    cdef int64_t at = 0
    for j in range(b):
        spans[j, 0] = at + headroom
        at += headroom + _HEAD + 4 * n * (2 if isnan(half_width[slots[j]]) else 4)
        spans[j, 1] = at
    out_a = np.empty(at, np.uint8)
    cdef uint8_t[::1] out = out_a
    cdef uint8_t* p
    cdef float* f
    cdef float q, a
    cdef uint64_t seq
    with nogil:
        for j in range(b):
            p = &out[0] + spans[j, 0]
            q = half_width[slots[j]]
            p[0] = 84  # "TFE1"
            p[1] = 70
            p[2] = 69
            p[3] = 49
            p[4] = _KIND
            p[5] = 0 if isnan(q) else _FLAG_IV
            p[6] = 0
            p[7] = 0
            seq = seqs[j]
            _put_u32(p + 8, <uint32_t>seq)  # the low 32 bits
            _put_u32(p + 12, <uint32_t>(seq >> 32))
            _put_u32(p + 16, <uint32_t>n)
            # float32 at offsets ≡ 0 (mod 4), little-endian as on x86-64 and aarch64
            f = <float*>(p + _HEAD)
            for k in range(n):
                a = adc[j, k]
                newton[j, k] = _newton(coeffs, a)
            if n:
                memcpy(f, &adc[j, 0], n * sizeof(float))
                memcpy(f + n, &newton[j, 0], n * sizeof(float))
            if not isnan(q):
                for k in range(n):
                    a = adc[j, k]
                    f[2 * n + k] = _newton(coeffs, a - q)  # float32 a - q, as numpy
                    f[3 * n + k] = _newton(coeffs, a + q)
    return out_a, spans_a


def record_rows(float[:, ::1] est, float[:, ::1] fsr, int64_t[::1] count,
                int64_t[::1] frames, double[::1] last_seen, const int64_t[::1] slots,
                const float[:, ::1] values, const float[:, ::1] fsr_values, double now
                ) -> None:
    """Append frame j (``values[j]``, FSR ``fsr_values[j]`` or NaN if None) to ring row
    ``slots[j]`` of ``est``/``fsr``, and count it (``LiveRows.record_many``).

    Only the newest ``history`` (the rows' width) samples of a longer frame are written.
    """
    cdef Py_ssize_t b = values.shape[0], n = values.shape[1], h = est.shape[1], j, k, s
    cdef bint with_fsr = fsr_values is not None
    if (slots.shape[0] != b or fsr.shape[1] != h or fsr.shape[0] != est.shape[0]
            or (with_fsr and (fsr_values.shape[0] != b or fsr_values.shape[1] != n))):
        raise ValueError("record_rows: slots, values, FSR and the ring rows disagree in shape")
    _check_rows(min(est.shape[0], count.shape[0], frames.shape[0], last_seen.shape[0]),
                slots, "record_rows")
    cdef int64_t seen, pos
    with nogil:
        for j in range(b):
            s = slots[j]
            seen = count[s]
            if h:
                for k in range(n - h if n > h else 0, n):
                    pos = (seen + k) % h
                    est[s, pos] = values[j, k]
                    fsr[s, pos] = fsr_values[j, k] if with_fsr else NAN
            count[s] = seen + n
            frames[s] += 1
            last_seen[s] = now
