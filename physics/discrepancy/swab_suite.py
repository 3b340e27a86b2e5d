"""The swab suite (simulated): trials simulated directly, diagnosed against the swab replay.

Each case simulates trials with ``tipforce simulate``'s own switches (every default effect
on, ``truth_set`` applied), and diagnoses them with ``--nominal swab`` whose replay has
the concealed switches off (``conceal``) or a parameter set wrong (``nominal_set``). The
recordings are the simulator's trials as written, never a replay of them: the replay
reproduces a simulated trial exactly (tests/physics/test_replay_faithful.py), so with
nothing concealed the residual is the sensor noise and the answer must be ``none``.
Each case also runs the simulator patch search and reports the replay's held-out RMSE
before and after the patch.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from physics.discrepancy.diagnose import Diagnosis
from physics.discrepancy.suite import Outcome
from physics.discrepancy.synthetic import Case
from physics.trial import Trial


@dataclass(frozen=True)
class SwabCase:
    """One swab case: what the truth simulates and what the nominal replay leaves out."""

    name: str
    truth: str  # the vocabulary name a physicist would give ("none": nothing concealed)
    conceal: str = ""  # --effects of the nominal replay, e.g. "-fsr_lag"
    surface: str = "wood"
    tool: str = "standard"
    measured: str = "fsr"
    truth_set: dict[str, float] = field(default_factory=dict)  # --set of the simulation
    nominal_set: dict[str, float] = field(default_factory=dict)  # --set of the replay
    seeds: tuple[int, ...] = (3, 4)

    @property
    def null(self) -> bool:
        return self.truth == "none"


SWAB_CASES: tuple[SwabCase, ...] = (
    SwabCase("null wood×standard", "none"),
    SwabCase("null steel×hard", "none", surface="steel", tool="hard"),
    SwabCase("null composite×soft", "none", surface="composite", tool="soft"),
    SwabCase("null wood×soft, fz", "none", tool="soft", measured="fz"),
    SwabCase("-sponge_hysteresis", "hysteresis", "-sponge_hysteresis"),
    SwabCase("-fsr_hysteresis", "hysteresis", "-fsr_hysteresis"),
    SwabCase("-sponge_relaxation", "viscoelastic_relaxation", "-sponge_relaxation"),
    SwabCase("-sponge_nonlinear", "nonlinear_stiffness", "-sponge_nonlinear"),
    SwabCase("-fsr_lag", "sensor_lag", "-fsr_lag"),
    SwabCase("-fsr_creep", "viscoelastic_relaxation", "-fsr_creep"),
    SwabCase("-ft_drift, fx (τ 20 s)", "sensor_drift", "-ft_drift", measured="fx",
             truth_set={"ft.drift": 0.5, "ft.drift_tau": 20.0}),
    SwabCase("fsr.adc_per_newton 120 → 108", "parameter_error",
             nominal_set={"fsr.adc_per_newton": 108.0}),
    SwabCase("steel×hard -fsr_lag", "sensor_lag", "-fsr_lag", surface="steel", tool="hard"),
    SwabCase("composite×soft -sponge_relaxation", "viscoelastic_relaxation",
             "-sponge_relaxation", surface="composite", tool="soft"),
    SwabCase("steel×standard -sponge_hysteresis", "hysteresis", "-sponge_hysteresis",
             surface="steel"),
)


@dataclass
class SwabOutcome:
    """A swab case's diagnosis (as the suite's Outcome) plus its simulator patch."""

    case: SwabCase
    outcome: Outcome
    patch: dict[str, object]

    @property
    def patch_before(self) -> float:
        return float(str(self.patch["holdout_rmse_before"]))

    @property
    def patch_after(self) -> float:
        return float(str(self.patch["holdout_rmse_after"]))

    @property
    def patch_text(self) -> str:
        from physics.discrepancy.swab import patch_summary

        return patch_summary(self.patch).split(";")[0].removeprefix(" simulator patch: ")

    @property
    def false_alarm(self) -> bool:
        return self.case.null and self.outcome.ranked != ["none"]

    @property
    def patched(self) -> bool:
        """Non-null: the patch lowers the replay's held-out RMSE by 20 %; null: no patch."""
        if self.case.null:
            return not self.patch["effects"] and not self.patch["set"]
        return self.patch_after < 0.8 * self.patch_before

    @property
    def passed(self) -> bool:
        named = self.outcome.ranked[0] == self.case.truth
        return named and self.outcome.improved and self.patched


def simulate_case(case: SwabCase, *, duration: float | None = None) -> list[Trial]:
    """Return the case's trials, simulated directly with every default effect on."""
    from physics.simulate import simulate_trial

    values = dict(case.truth_set)
    if duration is not None:
        values["motion.duration"] = duration
    return [simulate_trial(case.surface, case.tool, seed=s, overrides=values)
            for s in case.seeds]


def diagnose_case(case: SwabCase, *, duration: float | None = None) -> tuple[Diagnosis, float]:
    """Simulate the case's trials and diagnose them; return the diagnosis and its seconds."""
    from physics.discrepancy.swab import diagnose_swab

    trials = simulate_case(case, duration=duration)
    start = time.perf_counter()
    d = diagnose_swab([Path(f"{case.surface}__{case.tool}_seed{s}") for s in case.seeds],
                      measured=case.measured, holdout=0.25, effects=case.conceal or None,
                      overrides=case.nominal_set, trials=trials)
    return d, time.perf_counter() - start


def run_swab_case(case: SwabCase, *, duration: float | None = None) -> SwabOutcome:
    """Run one swab case: diagnosis, named effects, held-out RMSE, simulator patch."""
    d, seconds = diagnose_case(case, duration=duration)
    concealed = () if case.null else ((case.truth, case.conceal or "set"),)
    outcome = Outcome(case=Case(f"swab {case.name}", concealed, seed=case.seeds[0]),
                      ranked=[f.effect for f in d.findings], before=d.holdout_before,
                      after=d.holdout_after, overlap=1.0, seconds=seconds)
    assert d.patch is not None  # diagnose_swab always searches
    return SwabOutcome(case=case, outcome=outcome, patch=d.patch)
