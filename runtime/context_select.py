"""Label-free context selection and out-of-distribution flagging (numpy + ONNX Runtime).

From a few seconds of robot states (no FSR), pick the bank context whose support data
look most alike. Only contact segments are used (wrist force above the trial's median).
A segment's descriptor (``kind``): ``raw`` — mean, standard deviation and first-difference
standard deviation of the 24 raw inputs; ``features`` — mean and standard deviation of
the 128 LSTM features of the segment encoded from a zero state (after a warm-up
quarter); ``both``. On a dev subset of the simulated benchmark ``raw`` selected better
(60 % vs 35 % of trials over five regimes). Each context keeps the mean descriptor of its
support segments; descriptors are standardised and a shared, shrunk within-context
covariance gives Mahalanobis distances. The nearest context is selected; the distance to
the nearest context is the OOD score (large = not like anything in the bank).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.stats import rankdata

from physics.trial import SAMPLE_RATE_HZ
from runtime.onnx_runtime import Runtime

F64 = NDArray[np.float64]
FORCE_COLUMNS = ("fx", "fy", "fz")


def contact_segments(x: NDArray[np.float32], seg: int, force_idx: Sequence[int]
                     ) -> list[tuple[int, int]]:
    """Return non-overlapping segments whose mean wrist-force magnitude is ≥ the median.

    Free-air segments say nothing about the surface or tool, and the robot's own F/T
    reading tells contact apart without the FSR.
    """
    n = len(x) // seg
    if n == 0:
        return []
    f = np.linalg.norm(x[: n * seg, list(force_idx)].astype(np.float64), axis=1)
    level = f.reshape(n, seg).mean(axis=1)
    keep = np.flatnonzero(level >= np.median(level))
    return [(int(i) * seg, (int(i) + 1) * seg) for i in keep]


def segment_descriptors(rt: Runtime, xs: Sequence[NDArray[np.float32]], *,
                        seconds: float = 2.0, kind: str = "raw") -> list[F64]:
    """Return per-trial (M_i, D) descriptors of the contact segments of ``seconds``."""
    if kind not in ("raw", "features", "both"):
        raise ValueError(f"unknown descriptor kind {kind!r}; expected raw, features or both")
    seg = round(seconds * SAMPLE_RATE_HZ)
    names = list(rt.spec.feature_names)
    force_idx = [names.index(c) for c in FORCE_COLUMNS if c in names] or list(range(len(names)))
    out = []
    for x in xs:
        spans = contact_segments(x, seg, force_idx)
        if not spans:
            out.append(np.zeros((0, 2 * rt.spec.d_h)))
            continue
        batch = np.stack([x[a:b] for a, b in spans])  # (M, seg, F)
        parts = []
        if kind in ("raw", "both"):
            raw = batch.astype(np.float64)
            parts += [raw.mean(axis=1), raw.std(axis=1), np.diff(raw, axis=1).std(axis=1)]
        if kind in ("features", "both"):
            feats, _ = rt.encode_stream(batch)  # (M, seg, d_h), each from a zero state
            tail = feats[:, seg // 4:].astype(np.float64)
            parts += [tail.mean(axis=1), tail.std(axis=1)]
        out.append(np.concatenate(parts, axis=1))
    return out


@dataclass
class Selector:
    """Nearest-context classifier with a shared shrunk covariance."""

    names: list[str]
    means: F64  # (C, D), standardised
    precision: F64  # (D, D)
    centre: F64  # (D,) standardisation of raw descriptors
    scale: F64

    @classmethod
    def fit(cls, bank: Mapping[str, F64], shrinkage: float = 0.2) -> Selector:
        """Fit from each context's support descriptors (M_c, D)."""
        names = sorted(bank)
        if len(names) < 1 or any(len(bank[n]) == 0 for n in names):
            raise ValueError("every bank context needs at least one support segment")
        pooled = np.concatenate([bank[n] for n in names])
        centre, scale = pooled.mean(axis=0), pooled.std(axis=0) + 1e-9
        std = {n: (bank[n] - centre) / scale for n in names}
        means = np.stack([std[n].mean(axis=0) for n in names])
        centred = np.concatenate([std[n] - means[i] for i, n in enumerate(names)])
        d = centred.shape[1]
        cov = centred.T @ centred / max(len(centred) - len(names), 1)
        target = np.trace(cov) / d * np.eye(d)
        cov = (1 - shrinkage) * cov + shrinkage * target
        return cls(names=names, means=means, precision=np.linalg.inv(cov), centre=centre,
                   scale=scale)

    def distances(self, desc: F64) -> F64:
        """Return squared Mahalanobis distances (M, C) of descriptors to each context."""
        diff = ((desc - self.centre) / self.scale)[:, None, :] - self.means[None, :, :]
        out: F64 = np.einsum("mcd,de,mce->mc", diff, self.precision, diff)
        return out

    def select(self, desc: F64) -> list[str]:
        """Return the selected context for each descriptor row."""
        return [self.names[i] for i in self.distances(desc).argmin(axis=1)]

    def rank(self, desc: F64) -> list[str]:
        """Rank the bank for a whole query (rows pooled): nearest first."""
        return [self.names[i] for i in np.argsort(self.distances(desc).mean(axis=0))]

    def ood_score(self, desc: F64) -> F64:
        """Return the distance to the nearest context per row (higher = more unusual)."""
        out: F64 = self.distances(desc).min(axis=1)
        return out


def auroc(positive: F64, negative: F64) -> float:
    """Return P(score of a positive > score of a negative) (ties count half)."""
    pos, neg = np.asarray(positive, np.float64), np.asarray(negative, np.float64)
    if pos.size == 0 or neg.size == 0:
        return float("nan")
    ranks = rankdata(np.concatenate([pos, neg]))  # ties get their average rank
    u = ranks[: pos.size].sum() - pos.size * (pos.size + 1) / 2
    return float(u / (pos.size * neg.size))
