"""Per-context prediction intervals by split conformal prediction (numpy only).

Residuals come from leave-one-trial-out fits on the support set: fit the context on
K − 1 trials, score the held-out trial, repeat. In-sample residuals of the final fit
would be optimistic. Samples within a trial are correlated, so the guarantee holds
across trials rather than samples; the Table IV report measures the coverage on test
trials instead of assuming it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from runtime.adapt import AdaptationError, AdaptConfig, Support, combine, fit_context
from runtime.head_np import F64, FilmHead


def conformal_quantile(abs_residuals: F64, alpha: float) -> float:
    """Return the ⌈(n+1)(1−α)⌉-th smallest |residual| (inf when n is too small)."""
    r = np.sort(np.abs(np.asarray(abs_residuals, dtype=np.float64)))
    n = r.size
    k = math.ceil((n + 1) * (1 - alpha))
    return float(r[k - 1]) if 0 < k <= n else math.inf


def loto_residuals(head: FilmHead, parts: Sequence[Support], cfg: AdaptConfig) -> F64:
    """Return residuals (ADC) of each support trial under a context fitted without it."""
    if len(parts) < 2:
        raise AdaptationError("leave-one-trial-out residuals need at least 2 support trials")
    out = []
    for i, held in enumerate(parts):
        rest = combine([p for j, p in enumerate(parts) if j != i], cfg.max_rows)
        res = fit_context(head, rest, replace(cfg, k=len(parts) - 1))
        out.append(held.y_adc - head.predict(held.features, res.z, res.readout))
    return np.concatenate(out)


def interval_half_width(head: FilmHead, parts: Sequence[Support], cfg: AdaptConfig,
                        alpha: float = 0.1) -> float:
    """Return the conformal half-width q (ADC): ŷ ± q covers 1 − α of new samples."""
    return conformal_quantile(np.abs(loto_residuals(head, parts, cfg)), alpha)


def coverage(y: F64, pred: F64, half_width: float) -> float:
    """Return the fraction of labels inside pred ± half_width."""
    return float(np.mean(np.abs(np.asarray(y) - np.asarray(pred)) <= half_width))
