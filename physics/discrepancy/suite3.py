"""A third, independent suite for `tipforce diagnose` (simulated data, issue 28).

Plant forms the first two suites lack, built from the physics without the engine's code
(``suite3_plants.py``): a two-mass drive with play in its shaft, a cable transmission with
slack and bearing friction, a single ramp-and-hold of an elastomer (the common laboratory
test: one load change), and a torque-mode drive whose amplifier hits its current limit.
Each plant runs on a grid OVERSAMPLE× the recording's rate; the recording is then sampled,
its encoder quantised and sensor noise added. Null cases must answer exactly ``none``.

Pass rules (a physicist's): play cases name ``backlash`` first with a play width within
30 % of the plant's lost motion; a single ramp-and-hold names relaxation first, or drift
first with relaxation listed beside it within the margin and the experiment that tells
them apart (one load change cannot always separate the two) — never drift alone; the
current limit names ``saturation``; every effect case cuts the held-out RMSE ≥ 20 %.
Real recordings for these plant forms (the mis-tool instrument: input disc angle → jaw
angle) are run by ``bench/diagnose_suite3.py`` beside these cases.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from physics.discrepancy.suite3_plants import (
    F64,
    cable,
    maxwell,
    moves,
    nutting,
    ramp_then_hold,
    strokes,
    torque_drive,
    two_mass,
)

OVERSAMPLE = 8
#: A play case passes when the fitted play width is within this share of the lost motion.
WIDTH_TOLERANCE = 0.30
ENCODER = 2 * np.pi / 8000  # output encoder step, rad (a 2000-line quadrature encoder)


@dataclass(frozen=True)
class Case3:
    """One case: the plant family, what it hides, how it is sampled and what passes."""

    name: str
    family: str  # two_mass | cable | ramp_hold | current_limit
    effect: str  # the concealed effect, "none" for a null case
    fs: float
    duration: float
    noise: float  # measured-signal noise, share of its std
    seed: int = 0
    accept: tuple[str, ...] = ()
    options: dict[str, float] = field(default_factory=dict)

    @property
    def truth(self) -> tuple[str, ...]:
        return (self.effect, *self.accept)


@dataclass
class Recording3:
    """A simulated recording with its columns, nominal and the plant's true lost motion."""

    frame: pd.DataFrame
    measured: str
    motion: str
    nominal: str
    lost_motion: float = 0.0  # play cases: the input travel between the loop's branches


def _two_mass(case: Case3, rng: np.random.Generator, tf: F64) -> tuple[F64, F64, float]:
    half = case.options.get("half_gap", 0.0)
    motor = strokes(tf, rng, 0.8, (0.15, 0.4, 1.0))
    shaft, dry = 40.0, 0.002
    load = two_mass(tf, motor, inertia=2e-4, shaft=shaft, half_gap=half, viscous=2e-3,
                    dry=dry)
    # The dry friction holds the load in the gap, and twists the shaft by dry/shaft.
    return motor, load, 2 * half + (2 * dry / shaft if half > 0 else 0.0)


def _cable(case: Case3, rng: np.random.Generator, tf: F64) -> tuple[F64, F64, float]:
    slack = case.options.get("slack", 0.0)
    tf_n = case.options.get("bearing", 0.0)
    kc, kl = 2.0, 0.004  # the return spring never beats the bearing: the output waits
    inp = strokes(tf, rng, 1.0, (0.1, 0.3, 0.8))
    out = cable(inp, slack=slack, stretch=kc, bearing=tf_n, spring=kl)
    return inp, out, 2 * slack + 2 * tf_n / kc


def _material(case: Case3, rng: np.random.Generator, tf: F64) -> tuple[F64, F64]:
    T = case.duration
    dtf = float(tf[1] - tf[0])
    start = case.options.get("lead", 0.0) * T
    rise = case.options.get("rise", 0.01) * T
    strain = ramp_then_hold(tf, start, rise, rng.uniform(0.01, 0.03))
    k_eq = rng.uniform(1.0, 3.0)  # MPa per unit strain, say
    stress = k_eq * strain
    if case.effect == "viscoelastic_relaxation" or case.options.get("relax", 0.0):
        if case.options.get("powerlaw", 0.0):
            stress = stress + nutting(strain, dtf, k_eq * rng.uniform(0.8, 1.5),
                                      rng.uniform(0.15, 0.35), 2.0)
        else:
            taus = list(np.geomspace(0.01 * T, 0.4 * T, 3))
            stress = stress + maxwell(strain, dtf, [k_eq * rng.uniform(0.3, 0.6) for _ in taus],
                                      taus)
    if case.effect == "sensor_drift":
        stress = stress + 0.4 * float(np.std(stress)) * tf / T
    return strain, stress


def _drive(case: Case3, rng: np.random.Generator, tf: F64) -> tuple[F64, F64]:
    ref = moves(tf, rng, 1.5, (100.0, 250.0))
    limit = case.options.get("limit", 1e9)
    angle, current = torque_drive(tf, ref, inertia=2e-4, viscous=1e-3, kt=0.05, limit=limit)
    motion = ref if case.options.get("motion_is_reference", 0.0) else angle
    return motion, current


def simulate3(case: Case3) -> Recording3:
    """Simulate one case on the fine grid, then sample it, quantise and add noise."""
    rng = np.random.default_rng(case.seed)
    n = round(case.duration * case.fs)
    tf = np.arange(n * OVERSAMPLE) / (case.fs * OVERSAMPLE)
    lost = 0.0
    if case.family in ("two_mass", "cable"):
        fn = _two_mass if case.family == "two_mass" else _cable
        x, y, lost = fn(case, rng, tf)
        measured, motion, nominal = "theta_out", "theta_in", "lumped:spring,offset"
    elif case.family == "ramp_hold":
        x, y = _material(case, rng, tf)
        measured, motion, nominal = "stress", "strain", "lumped:spring,offset"
    elif case.family == "current_limit":
        x, y = _drive(case, rng, tf)
        measured, motion, nominal = "current", "angle", "lumped:mass,damper,offset"
    else:
        raise ValueError(f"unknown family {case.family!r}")
    idx = np.arange(n) * OVERSAMPLE
    t, xs, ys = tf[idx], x[idx], y[idx]
    if case.family in ("two_mass", "cable"):
        # Both angles from encoders: quantised, the output's also a little noisy.
        xs = np.round(xs / (ENCODER / 2)) * (ENCODER / 2)
        ys = np.round((ys + rng.normal(0, case.noise * np.std(ys), n)) / ENCODER) * ENCODER
    else:
        ys = ys + rng.normal(0, case.noise * np.std(ys), n)
        if case.family == "current_limit" and not case.options.get("motion_is_reference"):
            xs = np.round(xs / (ENCODER / 4)) * (ENCODER / 4)
        if case.family == "ramp_hold":
            # An extensometer's noise, a share of the held strain.
            xs = xs + rng.normal(0, case.options.get("strain_noise", 0.0) * np.max(xs), n)
    if case.options.get("from_hold", 0.0):
        # The logger started after the ramp: the record begins under the held strain.
        keep = t >= case.options["from_hold"] * case.duration
        t, xs, ys = t[keep] - t[keep][0], xs[keep], ys[keep]
    frame = pd.DataFrame({"t": t, motion: xs, measured: ys, "source": "simulated"})
    return Recording3(frame=frame, measured=measured, motion=motion, nominal=nominal,
                      lost_motion=lost)


def default_cases3(seeds: tuple[int, ...] = (1,)) -> list[Case3]:
    """Return the suite: play in two plant forms, single ramp-and-holds, the current limit."""
    out: list[Case3] = []
    for seed in seeds:
        out += [
            Case3("two-mass drive, play ±0.01 rad, 500 Hz 30 s", "two_mass", "backlash", 500.0,
                  30.0, 0.002, seed, options={"half_gap": 0.01}),
            Case3("two-mass drive, play ±0.004 rad, 1 kHz 30 s", "two_mass", "backlash",
                  1000.0, 30.0, 0.002, seed, options={"half_gap": 0.004}),
            Case3("two-mass drive, no play, 500 Hz 30 s", "two_mass", "none", 500.0, 30.0,
                  0.002, seed),
            Case3("cable, slack ±0.02 rad + bearing friction, 200 Hz 40 s", "cable",
                  "backlash", 200.0, 40.0, 0.002, seed,
                  options={"slack": 0.02, "bearing": 0.01}),
            Case3("cable, bearing friction only, 200 Hz 40 s", "cable", "backlash", 200.0,
                  40.0, 0.002, seed, accept=("coulomb_friction",), options={"bearing": 0.03}),
            Case3("cable, taut and free, 200 Hz 40 s", "cable", "none", 200.0, 40.0, 0.002,
                  seed),
            Case3("single ramp-and-hold at the start, Prony, 2 Hz 30 min, strain noise 0.3 %",
                  "ramp_hold", "viscoelastic_relaxation", 2.0, 1800.0, 0.003, seed,
                  accept=("sensor_drift",), options={"strain_noise": 0.003}),
            Case3("single ramp-and-hold after a lead-in, power law, 5 Hz 20 min, strain noise "
                  "0.5 %", "ramp_hold", "viscoelastic_relaxation", 5.0, 1200.0, 0.003, seed,
                  accept=("sensor_drift",),
                  options={"lead": 0.05, "powerlaw": 1.0, "strain_noise": 0.005}),
            Case3("single ramp-and-hold at the start, power law, 1 Hz 40 min, noise 1 %, "
                  "strain noise 0.5 %", "ramp_hold", "viscoelastic_relaxation", 1.0, 2400.0,
                  0.01, seed, accept=("sensor_drift",),
                  options={"powerlaw": 1.0, "rise": 0.005, "strain_noise": 0.005}),
            Case3("single ramp-and-hold logged from the hold on, Prony, 2 Hz 30 min",
                  "ramp_hold", "viscoelastic_relaxation", 2.0, 1800.0, 0.003, seed,
                  accept=("sensor_drift",), options={"from_hold": 0.02}),
            Case3("single ramp-and-hold, elastic, sensor drift, 2 Hz 30 min, strain noise 0.3 %",
                  "ramp_hold", "sensor_drift", 2.0, 1800.0, 0.003, seed,
                  options={"lead": 0.1, "strain_noise": 0.003}),
            Case3("single ramp-and-hold, elastic, 2 Hz 30 min, strain noise 0.3 %", "ramp_hold",
                  "none", 2.0, 1800.0, 0.003, seed, options={"lead": 0.05, "strain_noise": 0.003}),
            Case3("drive at its current limit, planned motion, 1 kHz 8 s",
                  "current_limit", "saturation", 1000.0, 8.0, 0.01, seed,
                  options={"limit": 0.7, "motion_is_reference": 1.0}),
            Case3("drive at its current limit, measured motion, 1 kHz 8 s",
                  "current_limit", "none", 1000.0, 8.0, 0.01, seed, options={"limit": 0.7}),
        ]
    return out


@dataclass
class Outcome3:
    """What the diagnosis said about a case, and whether a physicist would accept it."""

    case: Case3
    ranked: list[str]
    alternatives: list[str]
    experiments: list[str]
    before: float
    after: float
    seconds: float
    play_width: float = float("nan")
    lost_motion: float = 0.0
    decided_by: str = ""

    @property
    def width_ok(self) -> bool:
        if self.case.effect != "backlash" or self.ranked[0] != "backlash":
            return True
        return abs(self.play_width - self.lost_motion) <= WIDTH_TOLERANCE * self.lost_motion

    @property
    def named(self) -> bool:
        first = self.ranked[0]
        if self.case.family == "ramp_hold" and self.case.effect == "viscoelastic_relaxation":
            # Relaxation first, or drift first with relaxation beside it (and the test).
            return first == self.case.effect or (
                first == "sensor_drift" and self.case.effect in self.alternatives
                and bool(self.experiments))
        return first in self.case.truth

    @property
    def passed(self) -> bool:
        if self.case.effect == "none":
            return self.ranked == ["none"]
        return self.named and self.width_ok and self.after < 0.8 * self.before


def run_case3(case: Case3) -> Outcome3:
    """Simulate one case and diagnose it with its lumped nominal."""
    from physics.discrepancy.api import diagnose_recordings, frame_recording

    rec = simulate3(case)
    r = frame_recording(rec.frame, name=f"{case.name}.csv", measured=rec.measured,
                        motion=rec.motion)
    start = time.perf_counter()
    d = diagnose_recordings([r], rec.nominal, measured=rec.measured, motion=rec.motion)
    seconds = time.perf_counter() - start
    top = d.findings[0]
    return Outcome3(case=case, ranked=[f.effect for f in d.findings],
                    alternatives=[str(a["effect"]) for a in d.alternatives],
                    experiments=[str(a.get("experiment", "")) for a in d.alternatives],
                    before=d.holdout_before, after=d.holdout_after, seconds=seconds,
                    play_width=float(top.parameters.get("play_width", float("nan"))),
                    lost_motion=rec.lost_motion,
                    decided_by=top.decided_by)
