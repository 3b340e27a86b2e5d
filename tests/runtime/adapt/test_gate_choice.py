"""How ``auto`` chooses between z-only and z + readout, and the held-out figure it reports."""

# Where the boundary must be exact, the fold residuals are given (``_loo_residuals`` stubbed),
# so the cross-validated RMSEs are known numbers: 2.0 for z-only, the readout's as chosen.

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from runtime.adapt import AdaptationOutcome, Candidate, adapt_context, gate
from tests.runtime.adapt.builders import FakeRuntime, changed_readout, labelled_trials, shifted_z

DIGESTS = [f"{i:064x}" for i in range(3)]


def given_folds(z: list[float], z_readout: list[float]) -> Callable[..., Any]:
    """Return a stand-in for the folds: trial i's held-out residuals are all z[i] (or …)."""
    def folds(head: Any, parts: Any, cfgs: Any) -> dict[str, list[Any]]:
        assert len(parts) == len(z)
        return {"z": [np.full(5, r) for r in z], "z+readout": [np.full(5, r) for r in z_readout]}
    return folds


def choose(rt: FakeRuntime, monkeypatch: pytest.MonkeyPatch, z_readout: float, margin: float,
           **kw: Any) -> AdaptationOutcome:
    monkeypatch.setattr(gate, "_loo_residuals", given_folds([2.0] * 3, [z_readout] * 3))
    return adapt_context(rt, labelled_trials(rt, 3, shifted_z(rt)), mode="auto", margin=margin,
                         **kw)


def test_a_readout_that_beats_z_only_by_exactly_the_margin_is_taken(
        rt: FakeRuntime, monkeypatch: pytest.MonkeyPatch) -> None:
    out = choose(rt, monkeypatch, 1.5, 0.25)  # 1.5 = (1 - 0.25) · 2.0
    assert out.mode == "z+readout"
    assert out.readout is not None
    assert out.validation.z == 2.0
    assert out.validation.z_readout == 1.5
    assert "RMSE 1.50 mN·m (z+readout)" in out.reason


def test_a_readout_short_of_the_margin_is_not_taken(
        rt: FakeRuntime, monkeypatch: pytest.MonkeyPatch) -> None:
    out = choose(rt, monkeypatch, float(np.nextafter(1.5, 2.0)), 0.25)
    assert out.mode == "z"
    assert out.readout is None
    assert "(z)" in out.reason


def test_a_readout_better_but_not_by_the_margin_is_not_taken(
        rt: FakeRuntime, monkeypatch: pytest.MonkeyPatch) -> None:
    assert choose(rt, monkeypatch, 1.9, 0.25).mode == "z"
    assert choose(rt, monkeypatch, 1.9, 0.0).mode == "z+readout"


def test_the_new_fit_is_scored_on_the_incumbents_fresh_trials_in_the_chosen_mode(
        rt: FakeRuntime, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(gate, "_loo_residuals", given_folds([1.0, 2.0, 3.0], [0.5, 0.25, 1.0]))
    incumbent = Candidate(z=np.asarray(rt.head.z0), support_digests=frozenset({DIGESTS[1]}))
    out = adapt_context(rt, labelled_trials(rt, 3, shifted_z(rt)), mode="auto",
                        current=incumbent, digests=DIGESTS)
    v = out.validation
    assert out.mode == "z+readout"
    assert v.current_trials == 2
    assert v.new_on_current_trials == pytest.approx(np.sqrt((0.5 ** 2 + 1.0 ** 2) / 2), rel=1e-12)
    z_only = adapt_context(rt, labelled_trials(rt, 3, shifted_z(rt)), mode="z",
                           current=incumbent, digests=DIGESTS)
    assert z_only.validation.new_on_current_trials == pytest.approx(np.sqrt(5.0), rel=1e-12)


def test_auto_takes_the_readout_when_the_readout_is_what_changed(rt: FakeRuntime) -> None:
    out = adapt_context(rt, labelled_trials(rt, 3, None, changed_readout(rt)), mode="auto")
    v = out.validation
    assert out.mode == "z+readout", out.reason
    assert v.z is not None
    assert v.z_readout is not None
    assert v.z_readout <= 0.97 * v.z
    assert out.readout is not None
    assert out.decision == "accepted", out.reason
    # A margin just above the readout's gain sends auto back to z only.
    assert adapt_context(rt, labelled_trials(rt, 3, None, changed_readout(rt)), mode="auto",
                         margin=1 - v.z_readout / v.z + 0.01).mode == "z"


def test_auto_keeps_z_only_when_z_is_what_changed(rt: FakeRuntime) -> None:
    out = adapt_context(rt, labelled_trials(rt, 3, shifted_z(rt)), mode="auto")
    assert out.mode == "z"
    assert out.readout is None
