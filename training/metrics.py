"""RMSE / nRMSE / MAE / R² in ADC and newtons, per trial and pooled; Wilcoxon between models.

nRMSE is RMSE over the standard deviation of the labels it is scored on (a scale-free
error, comparable across regimes and with the paper's ADC figures: 1 − R² = nRMSE² when
the predictions are unbiased).

Newtons go through the FSR calibration polynomial the simulator stores in each trial's
metadata (``calibration.coeffs``: 5th order ADC→N, highest power first, as numpy.polyfit).
Without it the nominal 1 N = 120 ADC is used and the result says so (``newton_source``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats

from physics.trial import ADC_PER_NEWTON

#: Where a trial's calibration coefficients may sit in its metadata, in lookup order.
CALIBRATION_KEYS = (("calibration", "coeffs"), ("fsr_calibration", "coeffs"),
                    ("calibration_coeffs",))


def rmse(y: np.ndarray, p: np.ndarray) -> float:
    """Root mean squared error."""
    return float(np.sqrt(np.mean((np.asarray(p, np.float64) - y) ** 2)))


def mae(y: np.ndarray, p: np.ndarray) -> float:
    """Mean absolute error."""
    return float(np.mean(np.abs(np.asarray(p, np.float64) - y)))


def r2(y: np.ndarray, p: np.ndarray) -> float:
    """Coefficient of determination (1 − SSE/SST); NaN if the labels are constant."""
    y = np.asarray(y, np.float64)
    sst = float(np.sum((y - y.mean()) ** 2))
    return 1.0 - float(np.sum((np.asarray(p, np.float64) - y) ** 2)) / sst if sst > 0 else np.nan


def calibration_coeffs(meta: Mapping[str, Any]) -> list[float] | None:
    """Return the ADC→N polynomial coefficients stored in trial metadata, if any."""
    for path in CALIBRATION_KEYS:
        node: Any = meta
        for key in path:
            node = node.get(key) if isinstance(node, Mapping) else None
        if isinstance(node, Sequence) and len(node) > 0:
            return [float(c) for c in node]
    return None


def to_newton(adc: np.ndarray, meta: Mapping[str, Any]) -> tuple[np.ndarray, str]:
    """Convert ADC counts to newtons; return the values and the conversion used."""
    coeffs = calibration_coeffs(meta)
    if coeffs is None:
        return np.asarray(adc, np.float64) / ADC_PER_NEWTON, f"nominal 1 N = {ADC_PER_NEWTON:g} ADC"
    return np.polyval(coeffs, np.asarray(adc, np.float64)), "calibration polynomial"


@dataclass
class TrialPrediction:
    """Labels and predictions (ADC) of one trial at samples ``t`` (of ``n`` in the trial)."""

    name: str
    t: np.ndarray
    n: int
    y_adc: np.ndarray
    p_adc: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)


def nrmse(y: np.ndarray, p: np.ndarray) -> float:
    """RMSE divided by the labels' standard deviation; NaN if the labels are constant."""
    std = float(np.std(np.asarray(y, np.float64)))
    return rmse(y, p) / std if std > 0 else float("nan")


def scores(y: np.ndarray, p: np.ndarray) -> dict[str, float]:
    """Return rmse, nrmse, mae and r2 of one set of labels and predictions."""
    return {"rmse": rmse(y, p), "nrmse": nrmse(y, p), "mae": mae(y, p), "r2": r2(y, p)}


def evaluate(preds: Sequence[TrialPrediction]) -> dict[str, Any]:
    """Return pooled and per-trial scores in ADC and newtons."""
    per_trial, ys, ps, yn, pn, sources = [], [], [], [], [], set()
    for tp in preds:
        y_n, src = to_newton(tp.y_adc, tp.meta)
        p_n, _ = to_newton(tp.p_adc, tp.meta)
        sources.add(src)
        per_trial.append({"trial": tp.name, "n": len(tp.t), **scores(tp.y_adc, tp.p_adc),
                          **{f"{k}_n": v for k, v in scores(y_n, p_n).items()}})
        ys.append(tp.y_adc)
        ps.append(tp.p_adc)
        yn.append(y_n)
        pn.append(p_n)
    y, p = np.concatenate(ys), np.concatenate(ps)
    pooled = {**scores(y, p), **{f"{k}_n": v for k, v in
                                 scores(np.concatenate(yn), np.concatenate(pn)).items()},
              "bias": float(np.mean(p - y))}
    return {"pooled": pooled, "per_trial": per_trial, "newton_source": sorted(sources)}


def wilcoxon_p(a: Sequence[float], b: Sequence[float]) -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired per-trial scores (NaN if all equal)."""
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    if len(d) < 2 or np.allclose(d, 0):
        return float("nan")
    return float(stats.wilcoxon(a, b).pvalue)
