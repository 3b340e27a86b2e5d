"""Whether to trust smoothed derivatives, recording by recording (issues 13 and 28).

Smoothed derivatives attenuate ẍ and ẋ in band while the measured force is left as it
is, which for a lightly damped resonance sampled ~10× above it wipes out the very
nonlinearity being sought. The check is on held-in data and needs no model of the
effect: the nominal parameters fitted with the Savitzky–Golay derivatives are put into
the prefiltered equation (the same low-pass on force and on every term, derivatives
taken exactly in the frequency domain). If the derivatives were sound, those parameters
fit it about as well as its own least-squares fit does. Each recording is judged on its
own rows, so a batch may keep smoothed derivatives for some files and prefilter others.
"""

from __future__ import annotations

import numpy as np

from physics.discrepancy.builder import LumpedBuilder
from physics.discrepancy.problem import Problem, Recording
from physics.discrepancy.signals import F64

#: A recording is prefiltered only when the parameters fitted with smoothed derivatives
#: miss its prefiltered equation by this much (share of variance) and by this factor:
#: biased derivatives, not noise, then dominate the nominal residual.
PREFILTER_MARGIN = 0.25
PREFILTER_FACTOR = 2.0


def motion_band(x: F64, dt: float) -> float:
    """Return the frequency below which 99 % of the (detrended) motion's power lies."""
    n = len(x)
    power = np.abs(np.fft.rfft(x - np.linspace(x[0], x[-1], n))) ** 2
    f = np.fft.rfftfreq(n, dt)
    cum = np.cumsum(power) / (float(power.sum()) or 1.0)
    return float(f[min(int(np.searchsorted(cum, 0.99)), len(f) - 1)])


def _shares(prob: Problem, coef: F64, rows: np.ndarray) -> tuple[float, float, F64]:
    """Return (own fit, given coefficients) unexplained shares on rows, and the own fit."""
    B = prob.free.matrix
    yt = (prob.y - prob.base)[rows]
    own, *_ = np.linalg.lstsq(B[rows], yt, rcond=None)
    den = float(np.sum((yt - yt.mean()) ** 2)) or 1.0
    return (float(np.sum((yt - B[rows] @ own) ** 2)) / den,
            float(np.sum((yt - B[rows] @ coef) ** 2)) / den, np.asarray(own, dtype=np.float64))


def prefilter_choice(recs: list[Recording], sg: Problem, build: LumpedBuilder,
                     windows: list[int]) -> Problem | None:
    """Return the problem with the prefilter on the recordings whose derivatives are biased."""
    dt = sg.dt
    nyquist = 0.5 / dt
    lo = max(motion_band(r.x, dt) for r in recs if r.x is not None)
    if lo <= 0 or lo >= 0.8 * nyquist:
        return None
    sg_train = ~sg.holdout_mask
    fitted, *_ = np.linalg.lstsq(sg.free.matrix[sg_train], (sg.y - sg.base)[sg_train],
                                 rcond=None)
    coef = np.asarray(fitted, dtype=np.float64)
    n = len(recs)
    cutoffs = [float(c) for c in np.geomspace(lo, 0.8 * nyquist, 4)]
    # Per cutoff and recording: (own fit, smoothed-derivative parameters) shares.
    scores: dict[float, list[tuple[float, float]]] = {}
    for c in cutoffs:
        prob = build.prefiltered([c] * n, windows)
        train = ~prob.holdout_mask
        _, _, own = _shares(prob, coef, train)  # the joint own fit of this cutoff
        scores[c] = []
        for i in range(n):
            rows = train & (prob.file_id == i)
            _, u_sg, _ = _shares(prob, coef, rows)
            _, u_own, _ = _shares(prob, own, rows)
            scores[c].append((u_own, u_sg))
    chosen: list[float | None] = []
    for i in range(n):
        best = min(cutoffs, key=lambda c: scores[c][i][0])
        u_own, u_sg = scores[best][i]
        biased = u_sg - u_own >= PREFILTER_MARGIN and u_sg >= PREFILTER_FACTOR * u_own
        chosen.append(best if biased else None)
    sg.derivatives["prefilter_check"] = {
        f"{c:.4g} Hz": {"own_fit": round(float(np.mean([a for a, _ in v])), 5),
                        "savgol_parameters": round(float(np.mean([b for _, b in v])), 5)}
        for c, v in scores.items()}
    if all(c is None for c in chosen):
        return None
    prob = build.prefiltered(chosen, windows)
    prob.nominal_parameters = dict(prob.refit.values)
    prob.raw = sg
    per_file = []
    for i, (name, cut) in enumerate(zip(sg.files, chosen, strict=True)):
        u_own, u_sg = scores[cut if cut is not None else cutoffs[0]][i]
        per_file.append({"file": name, "method": "prefilter" if cut is not None else "savgol",
                         "window_samples": windows[i],
                         **({"cutoff_hz": round(cut, 6)} if cut is not None else {}),
                         "own_fit": round(u_own, 5), "savgol_parameters": round(u_sg, 5)})
    used = [c for c in chosen if c is not None]
    u_own, u_sg = (float(np.mean([scores[c][i][k] for i, c in enumerate(chosen) if c]))
                   for k in (0, 1))
    prob.derivatives = {
        "method": "prefilter" if len(used) == n else "mixed",
        "cutoff_hz": round(used[0], 6) if len(set(used)) == 1 else [round(c, 6) for c in used],
        "why": (f"the mass/damper/spring fitted with smoothed derivatives leave "
                f"{100 * u_sg:.0f} % of the prefiltered force unexplained, its own fit "
                f"{100 * u_own:.0f} %: the smoothed derivatives are biased here"),
        "per_file": per_file,
        "savgol": dict(sg.derivatives)}
    return prob
