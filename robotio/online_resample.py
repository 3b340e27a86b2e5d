"""Live resampling: a robot's stream onto the trial format's 300 Hz grid as it arrives.

The causal counterpart of the offline importer's ``robotio.resample`` (which needs the
whole recording): a short FIR low-pass with its state carried between batches, then
linear interpolation onto ``t0 + k / 300``.
"""

from __future__ import annotations

import numpy as np

from physics.trial import SAMPLE_RATE_HZ

#: Anti-aliasing FIR length at 500 Hz: 21 taps delay the stream by 10 samples = 20 ms.
ONLINE_TAPS = 21


class OnlineResampler:
    """Causal resampling of a live stream onto a 300 Hz grid, batch by batch.

    The offline importer uses the zero-phase ``resample_poly``, which needs the whole
    recording; live, each sample is needed as soon as it arrives. So: a short linear-phase
    FIR low-pass (``scipy.signal.firwin``, cutoff 120 Hz, below the 150 Hz Nyquist of the
    output) with its state carried between batches (``lfilter`` with ``zi``), its constant
    group delay taken off the stamps, then linear interpolation onto ``t0 + k / 300``.
    At or below 300 Hz input (CB3 at 125 Hz) no filter is needed; only interpolation.
    """

    def __init__(self, in_rate_hz: float, width: int, out_rate_hz: float = SAMPLE_RATE_HZ,
                 taps: int = ONLINE_TAPS) -> None:
        from scipy.signal import firwin

        self.out_rate = out_rate_hz
        self.b: np.ndarray | None = None
        self.delay_s = 0.0
        if in_rate_hz > 1.01 * out_rate_hz:
            self.b = firwin(taps, 0.8 * out_rate_hz / 2, fs=in_rate_hz)
            self.delay_s = (taps - 1) / 2 / in_rate_hz
        self.width = width
        self.zi: np.ndarray | None = None
        self.t0: float | None = None
        self.prev: tuple[float, np.ndarray] | None = None
        self.next_k = 0

    def push(self, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Add raw samples; return the new 300 Hz stamps and rows (possibly none)."""
        from scipy.signal import lfilter, lfilter_zi

        if len(t) == 0:
            return np.empty(0), np.empty((0, self.width))
        if self.b is not None:
            if self.zi is None:  # start in steady state on the first sample: no transient
                self.zi = lfilter_zi(self.b, np.ones(1))[:, None] * x[:1]
            y, self.zi = lfilter(self.b, np.ones(1), x, axis=0, zi=self.zi)
        else:
            y = x
        td = t - self.delay_s
        if self.prev is None:
            self.t0 = float(td[0])
            tt, yy = td, y
        else:
            tt = np.concatenate([[self.prev[0]], td])
            yy = np.vstack([self.prev[1][None], y])
        self.prev = (float(td[-1]), y[-1].copy())
        assert self.t0 is not None
        k_end = int(np.floor((tt[-1] - self.t0) * self.out_rate + 1e-9))
        ks = np.arange(self.next_k, k_end + 1)
        self.next_k = k_end + 1
        tg = self.t0 + ks / self.out_rate
        rows = np.column_stack([np.interp(tg, tt, yy[:, j]) for j in range(self.width)])
        return tg, rows.reshape(len(tg), self.width)
