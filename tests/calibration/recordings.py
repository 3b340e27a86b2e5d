""""Real" swab recordings for the calibration tests: physics the nominal simulator lacks.

The calibration code never imports this module. Each concealed difference is made here
and written through the public trial format only (``signals.trial.write_trial``): the
recorded channels (q, dq, τ, wrist wrench, FSR), the regime labels and the sample rate,
with no simulator parameters, switches or seeds in the metadata, so calibrate cannot
read the answer off a file.

- ``fsr_lag``: the FSR's reading behind its load by a first-order lag of 80 ms, written
  here from its definition (the nominal FSR has its own, ≈ 10 ms, lag as well);
- ``relaxation``: a wet sponge that relaxes far more, and more slowly, than the nominal's
  literature estimate (slow Prony fraction 0.45 at τ = 6 s, range 0.10–0.22);
- ``stiffness``: a sponge 40 % softer than the nominal (k₁ = 900 N/m against 1500);
- ``none``: nothing concealed (the nominal simulator's own trials, seeds it never saw).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import lfilter

from physics.benchmark import load_protocol
from physics.simulate import simulate_trial
from signals.swab import FEATURES, LABEL
from signals.trial import Trial, write_trial

F64 = np.ndarray
Change = Callable[[pd.DataFrame], pd.DataFrame]
LAG_S = 0.08
#: Simulator values for the differences that live in the contact (the wrist sees them too).
TRUTH: dict[str, dict[str, float]] = {
    "none": {},
    "fsr_lag": {},
    "relaxation": {"sponge.relax_slow": 0.45, "sponge.tau_slow": 6.0},
    "stiffness": {"sponge.k1": 900.0},
}
CONCEALED = tuple(TRUTH)


def _lowpass(y: F64, tau: float, dt: float) -> F64:
    """Return y through a first-order lag starting at rest at y[0] (scipy's IIR filter)."""
    e = float(np.exp(-dt / tau))
    out, _ = lfilter([1.0 - e], [1.0, -e], y, zi=[e * float(y[0])])
    return np.asarray(out)


def _lagged(frame: pd.DataFrame) -> pd.DataFrame:
    dt = float(np.median(np.diff(frame["t"].to_numpy())))
    out = frame.copy()
    out[LABEL] = np.round(_lowpass(frame[LABEL].to_numpy(np.float64), LAG_S, dt))
    return out


CHANGES: dict[str, Change] = {"fsr_lag": _lagged}


def recording(concealed: str, surface: str, tool: str, seed: int, *,
              duration: float | None = None, protocol: str = "paper", bench_seed: int = 0
              ) -> Trial:
    """Return one "real" recording of the regime with the concealed difference.

    The lab follows the benchmark's protocol (``paper``: the shared plan of benchmark seed
    ``bench_seed``, the F/T tared on for its first 0.1 s), as the paper's trials do.
    """
    if concealed not in TRUTH:
        raise ValueError(f"unknown concealed difference {concealed!r}; one of {CONCEALED}")
    values = dict(TRUTH[concealed])
    if duration is not None:
        values["motion.duration"] = duration
    proto = load_protocol(protocol)
    sim = simulate_trial(surface, tool, seed=seed, overrides=values, effects=proto.effects,
                         plan_seed=proto.plan_seed(bench_seed), tare_seconds=proto.tare_seconds)
    frame = sim.frame.loc[:, ["t", *FEATURES, LABEL]]
    frame = CHANGES.get(concealed, lambda f: f)(frame).reset_index(drop=True)
    meta = {"kind": "recorded", "surface": surface, "tool": tool,
            "trial_id": f"{concealed}_{surface}_{tool}_{seed:04d}",
            "sample_rate_hz": sim.meta["sample_rate_hz"],
            "ft_tare_seconds": proto.tare_seconds}
    return Trial(frame=frame, meta=meta)


def write_recordings(out: Path, concealed: str, *, surface: str = "steel",
                     tool: str = "standard", n: int = 10, first_seed: int = 9000,
                     duration: float | None = None, fmt: str = "csv") -> list[Path]:
    """Write n recordings into out/ (CSV by default, as a lab would export) and list them."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(n):
        trial = recording(concealed, surface, tool, first_seed + i, duration=duration)
        paths.append(write_trial(trial, out / f"{trial.meta['trial_id']}.{fmt}", fmt))  # type: ignore[arg-type]
    return paths
