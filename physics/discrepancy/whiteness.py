"""Residual whiteness (Ljung-style): autocorrelation against the 99 % band of white noise."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physics.discrepancy.signals import F64


@dataclass
class Whiteness:
    """Autocorrelation summary of a residual."""

    lags: int
    outside_band: float  # share of lags 1..L whose |acf| exceeds 2.58/sqrt(N)
    acf_lag1: float
    ljung_box_q: float

    def to_dict(self) -> dict[str, float]:
        """Return the summary as plain numbers."""
        return {"lags": float(self.lags), "outside_band": round(self.outside_band, 4),
                "acf_lag1": round(self.acf_lag1, 4), "ljung_box_q": round(self.ljung_box_q, 1)}


def whiteness(residual: F64, lags: int = 25) -> Whiteness:
    """Return the autocorrelation of a residual at lags 1..L and the Ljung–Box statistic."""
    r = residual - residual.mean()
    n = len(r)
    denom = float(r @ r) or 1.0
    acf = np.array([float(r[:-k] @ r[k:]) / denom for k in range(1, lags + 1)])
    band = 2.58 / np.sqrt(n)
    q = n * (n + 2) * float(np.sum(acf**2 / (n - np.arange(1, lags + 1))))
    return Whiteness(lags=lags, outside_band=float(np.mean(np.abs(acf) > band)),
                     acf_lag1=float(acf[0]), ljung_box_q=q)
