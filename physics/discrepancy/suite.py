"""The concealed-effect suite: simulated cases, one run per case, and the confusion matrix."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from physics.discrepancy.api import diagnose_recordings, frame_recording
from physics.discrepancy.diagnose import Diagnosis
from physics.discrepancy.effects import VOCABULARY
from physics.discrepancy.synthetic import FORMS, Case, simulate


def default_cases(seeds: Iterable[int] = (1,)) -> list[Case]:
    """Return every effect in every form, the none/parameter cases, pairs and partial cases."""
    cases: list[Case] = []
    for seed in seeds:
        for effect, forms in FORMS.items():
            for form in forms:
                one_sided = form == "hertz"
                effects = () if effect == "none" else ((effect, form),)
                cases.append(Case(f"{effect}/{form}", effects, seed=seed, one_sided=one_sided))
        cases += [
            Case("none/one-sided", (), seed=seed + 100, one_sided=True),
            Case("pair friction+relaxation", (("coulomb_friction", "coulomb"),
                                              ("viscoelastic_relaxation", "zener")), seed=seed),
            Case("pair stiffness+lag", (("nonlinear_stiffness", "cubic"),
                                        ("sensor_lag", "first_order")), seed=seed),
            Case("pair hysteresis+drift", (("hysteresis", "bouc_wen"),
                                           ("sensor_drift", "linear")), seed=seed),
            Case("friction only in contact", (("coulomb_friction", "stribeck"),), where="contact",
                 seed=seed),
            Case("drift only late", (("sensor_drift", "linear"),), where="late", seed=seed),
            Case("relaxation only late", (("viscoelastic_relaxation", "zener"),), where="late",
                 seed=seed),
        ]
    return cases


@dataclass
class Outcome:
    """What the diagnosis said about one case and whether it passes."""

    case: Case
    ranked: list[str]
    before: float
    after: float
    overlap: float  # share-weighted fraction of located segments inside the active region
    seconds: float

    @property
    def predicted(self) -> str:
        return self.ranked[0]

    @property
    def named(self) -> bool:
        truth = self.case.truth
        return set(truth) <= set(self.ranked[: len(truth)])

    @property
    def improved(self) -> bool:
        return self.case.truth == ("none",) or self.after < 0.8 * self.before

    @property
    def located(self) -> bool:
        return self.case.truth == ("none",) or self.overlap >= 0.5

    @property
    def passed(self) -> bool:
        return self.named and self.improved and self.located


def overlap(d: Diagnosis, active: np.ndarray) -> float:
    """Return the share of the located segments' energy in segments that meet the active region."""
    prob = d.prob
    total = sum(s.share for s in d.segments) or 1.0
    acc = 0.0
    for s in d.segments:
        mask = (prob.t >= s.t_start) & (prob.t <= s.t_end)
        acc += s.share if np.any(active[mask]) else 0.0
    return acc / total


def run_case(case: Case) -> Outcome:
    """Simulate one case, diagnose it, and score the answer."""
    import time

    sim = simulate(case)
    rec = frame_recording(sim.frame, name=f"{case.name}.csv", measured="force", motion="x")
    start = time.perf_counter()
    d = diagnose_recordings([rec], sim.nominal, measured="force", motion="x")
    seconds = time.perf_counter() - start
    return Outcome(case=case, ranked=[f.effect for f in d.findings], before=d.holdout_before,
                   after=d.holdout_after, overlap=overlap(d, sim.active), seconds=seconds)


def confusion(outcomes: list[Outcome]) -> tuple[list[str], np.ndarray]:
    """Return the labels and the true-first-effect × predicted-first-effect count matrix."""
    labels = list(VOCABULARY)
    m = np.zeros((len(labels), len(labels)), dtype=int)
    for o in outcomes:
        if len(o.case.truth) != 1:
            continue
        m[labels.index(o.case.truth[0]), labels.index(o.predicted)] += 1
    return labels, m


# The swab cases (simulated trials against the swab replay) are in swab_suite.py.
