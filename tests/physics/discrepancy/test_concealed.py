"""Concealed-effect cases (simulated): each effect is ranked first, located and fitted.

One functional form per effect here; bench/diagnose_suite.py runs every form and seed
and writes the confusion matrix into docs/results/discrepancy.md.
"""

from __future__ import annotations

import pytest

from physics.discrepancy.suite import run_case
from physics.discrepancy.synthetic import Case

CASES = [
    Case("friction", (("coulomb_friction", "stribeck"),), seed=2),
    Case("hysteresis", (("hysteresis", "bouc_wen"),), seed=2),
    Case("relaxation", (("viscoelastic_relaxation", "powerlaw"),), seed=2),
    Case("stiffness", (("nonlinear_stiffness", "hertz"),), seed=2, one_sided=True),
    Case("lag", (("sensor_lag", "first_order"),), seed=2),
    Case("drift", (("sensor_drift", "exp"),), seed=2),
    Case("saturation", (("saturation", "hard_hi"),), seed=2),
    Case("parameter", (("parameter_error", "spring"),), seed=2),
    Case("none", (), seed=2),
    Case("pair", (("coulomb_friction", "coulomb"), ("viscoelastic_relaxation", "zener")),
         seed=2),
    Case("friction in contact", (("coulomb_friction", "tanh"),), where="contact", seed=2),
    Case("drift late", (("sensor_drift", "linear"),), where="late", seed=2),
]


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_concealed_effect_is_named_located_and_fitted(case: Case) -> None:
    o = run_case(case)
    assert o.named, f"{case.name}: truth {case.truth}, ranked {o.ranked}"
    if case.truth == ("none",):
        assert o.ranked == ["none"]
        return
    assert o.located, f"{case.name}: located segments overlap the effect by {o.overlap:.2f}"
    assert o.after < 0.8 * o.before, f"{case.name}: held-out RMSE {o.before} -> {o.after}"
