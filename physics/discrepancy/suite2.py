"""A second, independent test suite for `tipforce diagnose` (simulated data, issue 13).

Written from the physics, sharing no code with ``synthetic.py`` or with the engine's own
operators (``signals.py``): every plant is integrated here on a fine time grid (10–20×
the recording's rate, exact exponential integrators or ``scipy.integrate.solve_ivp``)
and only then sampled. Families of excitation the first suite never used:

- ``ramp_hold``: a strain ramp, then a long hold, sampled slowly (a relaxation test);
- ``step_train``: strain steps up and down with holds between them;
- ``multisine``: a random-phase multisine force on a lightly damped oscillator;
- ``sweep``: a large-stroke displacement sine sweep (a damper test);
- ``growing_noise``: band-limited noise force of growing amplitude on an oscillator.

Rates from 10 Hz to 2 kHz, records from 10 s to 1 h, displacement-in/force-out and
force-in/displacement-out, several noise levels; null cases (nothing concealed) must
answer exactly ``none``. Every recording made here is simulated and says so in its
``source`` column. The excitations and plants are in ``suite2_plants.py``; the cases,
their simulation and their diagnosis here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from physics.discrepancy.suite2_plants import (
    F64,
    _lowpass_exact,
    band_noise,
    bouc_wen,
    linkage_play,
    multisine,
    oscillator,
    powerlaw_stress,
    prony_stress,
    ramp_hold,
    step_train,
    sweep,
)

__all__ = ["ISSUE_CASES", "OVERSAMPLE", "Case2", "Outcome2", "Recording2", "band_noise",
           "bouc_wen", "default_cases2", "multisine", "oscillator", "powerlaw_stress",
           "prony_stress", "ramp_hold", "run_case2", "simulate2", "step_train", "sweep"]

OVERSAMPLE = 16


@dataclass(frozen=True)
class Case2:
    """One case: excitation family, drive, concealed effect, rate, length, noise."""

    name: str
    family: str
    drive: str  # "motion": displacement in, force out; "force": force in, displacement out
    effect: str  # what is concealed ("none" for a null case)
    fs: float
    duration: float
    noise: float  # measurement noise, share of the measured signal's std
    nominal: str
    seed: int = 0
    accept: tuple[str, ...] = ()  # other first answers a physicist would accept
    options: dict[str, float] = field(default_factory=dict)

    @property
    def truth(self) -> tuple[str, ...]:
        return (self.effect, *self.accept)


@dataclass
class Recording2:
    """A simulated recording: the frame, the columns to diagnose, and the case."""

    frame: pd.DataFrame
    measured: str
    motion: str
    case: Case2



# --- cases --------------------------------------------------------------------------------

def _material(case: Case2, rng: np.random.Generator, tf: F64, x: F64) -> F64:
    """Stress of a specimen under strain x (MPa-like units): elastic plus the concealed effect."""
    dtf = tf[1] - tf[0]
    T = tf[-1]
    k_inf = rng.uniform(800, 1200)
    f = k_inf * x + rng.uniform(-0.2, 0.2)
    if case.effect == "viscoelastic_relaxation":
        form = case.options.get("form", 0.0)
        if form == 1.0:
            f = f + powerlaw_stress(x, dtf, k_inf * rng.uniform(0.6, 1.0),
                                    rng.uniform(0.2, 0.5), T * 1e-3)
        else:
            taus = list(np.geomspace(T * 2e-3, T * case.options.get("taumax", 0.3), 3))
            f = f + prony_stress(x, dtf, [k_inf * rng.uniform(0.2, 0.5) for _ in taus], taus)
    return f


def simulate2(case: Case2) -> Recording2:
    """Simulate one case at OVERSAMPLE× its rate, then sample, add noise and sensor effects."""
    rng = np.random.default_rng(case.seed)
    fs, T = case.fs, case.duration
    n = round(T * fs)
    tf = np.arange(n * OVERSAMPLE) / (fs * OVERSAMPLE)
    dtf = tf[1] - tf[0]
    if case.family in ("ramp_hold", "step_train"):
        if case.family == "ramp_hold":
            x = ramp_hold(tf, rng, T, case.options.get("lead", 0.06))
        else:
            x = step_train(tf, rng, T)
        y = _material(case, rng, tf, x)
        measured, motion = "stress", "strain"
    elif case.family == "sweep":
        stroke = rng.uniform(0.02, 0.05)
        x = stroke * sweep(tf, 0.2, 3.0, T)
        v = np.gradient(x, dtf)
        c = rng.uniform(400, 800)
        y = c * v + rng.uniform(-5, 5)
        vmax = float(np.max(np.abs(v)))
        if case.effect == "coulomb_friction":
            # Bingham plastic (MR damper): a yield force, smoothed over a share of the speed.
            fy = case.options.get("yield", 0.4) * c * vmax
            y = y + fy * np.tanh(v / (case.options.get("vsmooth", 1e-3) * vmax))
        elif case.effect == "hysteresis":
            z = bouc_wen(x, A=1.0 / (0.05 * stroke), beta=0.5 / (0.05 * stroke),
                         gamma=0.5 / (0.05 * stroke), n_exp=1.0)
            y = y + 0.4 * c * vmax * z
        elif case.effect in ("backlash", "dead_zone"):
            # A return spring as stiff as the damper at mid-band, attached through a
            # linkage with play (backlash) or with clearance about the middle (dead zone).
            k = c * 2 * np.pi * 1.0
            half = 0.06 * stroke
            if case.effect == "backlash":
                y = y + k * linkage_play(x, half)
            else:
                y = y + k * np.sign(x) * np.maximum(np.abs(x) - 2 * half, 0.0)
        measured, motion = "force", "x"
    elif case.family in ("multisine", "growing_noise"):
        f0 = case.options.get("f0", fs / 10)
        m = 1.0
        k = m * (2 * np.pi * f0) ** 2
        c = 2 * 0.02 * np.sqrt(k * m)
        if case.family == "multisine":
            u = multisine(tf, rng, 0.2 * f0, 2.0 * f0, T)
        else:
            u = band_noise(tf, rng, 2.0 * f0) * (0.2 + 0.8 * tf / T)
        x_lin, _ = oscillator(tf[: 10 * OVERSAMPLE * int(fs)], u[: 10 * OVERSAMPLE * int(fs)],
                              m, c, k)
        # k3 is set so that k3·x³ is a share ("k3", 30 %) of k·x at one std of the linear x.
        scale = 1.0 / (float(np.std(x_lin)) or 1.0)
        k3 = (k * case.options.get("k3", 0.3) * scale**2
              if case.effect == "nonlinear_stiffness" else 0.0)
        x, _ = oscillator(tf, u, m, c, k, k3)
        y = u
        measured, motion = "force", "x"
    else:
        raise ValueError(f"unknown family {case.family!r}")

    # Sensor effects on the measured channel (still on the fine grid).
    if case.effect == "sensor_drift":
        y = y + 0.3 * np.std(y) * (tf / T) * case.options.get("drift", 1.0)
    elif case.effect == "sensor_lag":
        y = _lowpass_exact(y, case.options.get("tau", 8.0) / fs, dtf)
    elif case.effect == "saturation":
        y = np.minimum(y, np.percentile(y, 88))

    idx = np.arange(n) * OVERSAMPLE
    t, xs, ys = tf[idx], x[idx], y[idx]
    if case.drive == "force":
        # Force in, displacement out: the displacement is the noisy measured output.
        xs = xs + rng.normal(0, case.noise * np.std(xs), n)
        ys = ys + rng.normal(0, 0.002 * np.std(ys), n)
    else:
        ys = ys + rng.normal(0, case.noise * np.std(ys), n)
        xs = xs + rng.normal(0, 1e-4 * np.ptp(xs), n)
    frame = pd.DataFrame({"t": t, motion: xs, measured: ys, "source": "simulated"})
    return Recording2(frame=frame, measured=measured, motion=motion, case=case)


def default_cases2(seeds: tuple[int, ...] = (1,)) -> list[Case2]:
    """Return the suite: every family × effect, both drives, rates 10 Hz–2 kHz, 10 s–1 h."""
    cases: list[Case2] = []
    mat = "lumped:spring,offset"
    osc = "lumped:mass,damper,spring,offset"
    dmp = "lumped:mass,damper,spring,offset"
    for seed in seeds:
        for noise in (0.003, 0.02):
            tag = f"noise {100 * noise:g} %"
            cases += [
                Case2(f"ramp_hold/relaxation prony, 2 Hz 30 min, {tag}", "ramp_hold", "motion",
                      "viscoelastic_relaxation", 2.0, 1800.0, noise, mat, seed),
                Case2(f"ramp_hold/relaxation power law, 10 Hz 1 h, {tag}", "ramp_hold",
                      "motion", "viscoelastic_relaxation", 10.0, 3600.0, noise, mat, seed,
                      options={"form": 1.0}),
                Case2(f"ramp_hold/none, 5 Hz 20 min, {tag}", "ramp_hold", "motion", "none",
                      5.0, 1200.0, noise, mat, seed),
                Case2(f"ramp_hold/drift, 5 Hz 20 min, {tag}", "ramp_hold", "motion",
                      "sensor_drift", 5.0, 1200.0, noise, mat, seed),
                Case2(f"step_train/relaxation prony, 20 Hz 10 min, {tag}", "step_train",
                      "motion", "viscoelastic_relaxation", 20.0, 600.0, noise, mat, seed),
                Case2(f"step_train/drift, 20 Hz 10 min, {tag}", "step_train", "motion",
                      "sensor_drift", 20.0, 600.0, noise, mat, seed),
                Case2(f"step_train/lag, 2 kHz 10 s, {tag}", "step_train", "motion",
                      "sensor_lag", 2000.0, 10.0, noise, mat, seed),
                Case2(f"step_train/none, 50 Hz 5 min, {tag}", "step_train", "motion", "none",
                      50.0, 300.0, noise, mat, seed),
                Case2(f"multisine/cubic stiffness, 100 Hz 30 s, {tag}", "multisine", "force",
                      "nonlinear_stiffness", 100.0, 30.0, noise, osc, seed),
                Case2(f"multisine/none, 100 Hz 30 s, {tag}", "multisine", "force", "none",
                      100.0, 30.0, noise, osc, seed),
                Case2(f"growing_noise/cubic stiffness, 200 Hz 40 s, {tag}", "growing_noise",
                      "force", "nonlinear_stiffness", 200.0, 40.0, noise, osc, seed,
                      options={"f0": 20.0}),
                Case2(f"growing_noise/none, 200 Hz 40 s, {tag}", "growing_noise", "force",
                      "none", 200.0, 40.0, noise, osc, seed, options={"f0": 20.0}),
                Case2(f"sweep/Bingham friction, 500 Hz 40 s, {tag}", "sweep", "motion",
                      "coulomb_friction", 500.0, 40.0, noise, dmp, seed, accept=("hysteresis",)),
                Case2(f"sweep/Bouc-Wen hysteresis, 500 Hz 40 s, {tag}", "sweep", "motion",
                      "hysteresis", 500.0, 40.0, noise, dmp, seed, accept=("coulomb_friction",)),
                Case2(f"sweep/saturation, 1 kHz 20 s, {tag}", "sweep", "motion", "saturation",
                      1000.0, 20.0, noise, dmp, seed),
                Case2(f"sweep/none, 1 kHz 20 s, {tag}", "sweep", "motion", "none", 1000.0,
                      20.0, noise, dmp, seed),
                Case2(f"sweep/spring through a linkage with play, 500 Hz 40 s, {tag}", "sweep",
                      "motion", "backlash", 500.0, 40.0, noise, dmp, seed),
                Case2(f"sweep/spring with clearance, 500 Hz 40 s, {tag}", "sweep", "motion",
                      "dead_zone", 500.0, 40.0, noise, dmp, seed),
            ]
    return cases


#: The issue's failing rows reproduced as cases (what a physicist would say is `effect`).
ISSUE_CASES: dict[str, Case2] = {
    "polymer relaxation": Case2("issue/polymer relaxation test", "ramp_hold", "motion",
                                "viscoelastic_relaxation", 1.0, 2400.0, 0.003,
                                "lumped:spring,offset", 5,
                                options={"lead": 0.005, "taumax": 1.0}),
    "hardening oscillator": Case2("issue/hardening oscillator, broadband", "growing_noise",
                                  "force", "nonlinear_stiffness", 100.0, 30.0, 0.003,
                                  "lumped:mass,damper,spring,offset", 5, options={"f0": 10.0}),
    "damper large stroke": Case2("issue/damper at large stroke", "sweep", "motion",
                                 "coulomb_friction", 500.0, 40.0, 0.01,
                                 "lumped:mass,damper,spring,offset", 5, accept=("hysteresis",),
                                 options={"vsmooth": 0.1}),
}


@dataclass
class Outcome2:
    """What the diagnosis said about a case."""

    case: Case2
    ranked: list[str]
    alternatives: list[str]
    before: float
    after: float
    seconds: float
    derivatives: str = ""

    @property
    def passed(self) -> bool:
        if self.case.effect == "none":
            return self.ranked == ["none"]
        return self.ranked[0] in self.case.truth and self.after < 0.8 * self.before


def run_case2(case: Case2,
              diagnose: Callable[..., object] | None = None) -> Outcome2:
    """Simulate one case and diagnose it with the lumped nominal of the case."""
    import time

    from physics.discrepancy.api import diagnose_recordings, frame_recording

    rec = simulate2(case)
    r = frame_recording(rec.frame, name=f"{case.name}.csv", measured=rec.measured,
                        motion=rec.motion)
    start = time.perf_counter()
    d = diagnose_recordings([r], case.nominal, measured=rec.measured, motion=rec.motion)
    seconds = time.perf_counter() - start
    alts = [str(a["effect"]) for a in d.alternatives]
    return Outcome2(case=case, ranked=[f.effect for f in d.findings], alternatives=alts,
                    before=d.holdout_before, after=d.holdout_after, seconds=seconds,
                    derivatives=str(d.derivatives.get("method", "")))
