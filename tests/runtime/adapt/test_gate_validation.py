"""What the gate scores: each trial held out, the incumbent on its fresh trials, z₀ on all."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.adapt import AdaptConfig, Candidate, adapt_context, combine, fit_context
from tests.runtime.adapt.builders import (
    FakeRuntime,
    changed_readout,
    held_out,
    labelled_trials,
    pooled,
    shifted_z,
)

DIGESTS = [f"{i:064x}" for i in range(4)]


def test_cv_scores_every_trial_by_a_fit_that_never_saw_it(rt: FakeRuntime) -> None:
    trials = labelled_trials(rt, 3, shifted_z(rt))
    cfg = AdaptConfig(tol=1e-13)  # the folds stop at CV_TOL, far looser than this
    out = adapt_context(rt, trials, mode="auto", cfg=cfg)
    v = out.validation
    assert v.folds == 3
    assert v.z == pytest.approx(pooled(held_out(rt, trials, "z", cfg)[1]), rel=1e-12)
    assert v.z_readout == pytest.approx(pooled(held_out(rt, trials, "z+readout", cfg)[1]),
                                        rel=1e-12)
    assert v.z != v.z_readout
    # Held out, not in sample: the served fit explains its own support better.
    assert out.rmse_after < v.z


def test_z0_is_scored_on_every_support_sample(rt: FakeRuntime) -> None:
    trials = labelled_trials(rt, 3, shifted_z(rt))
    out = adapt_context(rt, trials, mode="z")
    parts, _ = held_out(rt, trials, "z")
    everything = combine(parts)
    z0 = everything.y_adc - rt.head.predict(everything.features, rt.head.z0)
    assert out.validation.z0 == pytest.approx(pooled([z0]), rel=1e-12)
    assert out.rmse_before == out.validation.z0


@pytest.mark.parametrize("mode", ["z", "z+readout"])
def test_the_served_fit_is_the_fit_on_all_support_trials(rt: FakeRuntime, mode: str) -> None:
    trials = labelled_trials(rt, 3, shifted_z(rt))
    out = adapt_context(rt, trials, mode=mode)  # type: ignore[arg-type]
    parts, _ = held_out(rt, trials, "z")
    final = fit_context(rt.head, combine(parts), AdaptConfig(k=3, mode=mode))  # type: ignore[arg-type]
    assert out.requested == mode
    assert out.mode == mode
    np.testing.assert_allclose(out.z, final.z, rtol=1e-12)
    assert all(type(v) is float for v in out.z)
    assert out.rmse_after == pytest.approx(final.support_rmse, rel=1e-12)
    assert out.n_rows == final.n_rows == 120
    if final.readout is None:
        assert out.readout is None
    else:
        assert out.readout is not None
        np.testing.assert_allclose(out.readout[0], final.readout[0], rtol=1e-12)
        assert out.readout[1] == pytest.approx(final.readout[1], rel=1e-12)
        assert type(out.readout[1]) is float


def test_the_incumbent_is_scored_on_the_trials_it_was_not_fitted_on(rt: FakeRuntime) -> None:
    trials = labelled_trials(rt, 4, shifted_z(rt), seed=2)
    own = changed_readout(rt)
    incumbent = Candidate(z=shifted_z(rt, seed=9), readout=own,
                          support_digests=frozenset({DIGESTS[0], DIGESTS[2]}))
    out = adapt_context(rt, trials, mode="z", current=incumbent, digests=DIGESTS)
    v = out.validation
    parts, held = held_out(rt, trials, "z")
    fresh = [1, 3]
    served = [parts[i].y_adc - rt.head.predict(parts[i].features, incumbent.z, own)
              for i in fresh]
    assert v.current_trials == 2
    assert v.current == pytest.approx(pooled(served), rel=1e-12)
    # The new fit is scored like for like: held out, on those same two trials only.
    assert v.new_on_current_trials == pytest.approx(pooled([held[i] for i in fresh]), rel=1e-12)
    assert v.new_on_current_trials != pytest.approx(pooled(held), rel=1e-6)
    assert "vs the current revision" in out.reason
    assert "on the 2 trial(s) it was not fitted on" in out.reason


def test_an_incumbent_fitted_on_every_trial_is_scored_in_sample(rt: FakeRuntime) -> None:
    trials = labelled_trials(rt, 4, shifted_z(rt), seed=2)
    incumbent = Candidate(z=shifted_z(rt, seed=9), support_digests=frozenset(DIGESTS))
    out = adapt_context(rt, trials, mode="z", current=incumbent, digests=DIGESTS)
    v = out.validation
    parts, held = held_out(rt, trials, "z")
    served = [p.y_adc - rt.head.predict(p.features, incumbent.z) for p in parts]
    assert v.current_trials == 4
    assert v.current == pytest.approx(pooled(served), rel=1e-12)
    assert v.new_on_current_trials == pytest.approx(pooled(held), rel=1e-12)
    assert "on these trials" in out.reason


def test_a_better_incumbent_keeps_its_place(rt: FakeRuntime) -> None:
    z = shifted_z(rt)
    trials = labelled_trials(rt, 3, z, seed=1)
    incumbent = Candidate(z=z, support_digests=frozenset({"f" * 64}))
    kept = adapt_context(rt, trials, mode="z", current=incumbent, digests=DIGESTS[:3])
    assert kept.validation.current_trials == 3
    assert kept.validation.z is not None
    assert kept.validation.z < 0.97 * kept.validation.z0  # it beats z₀ ...
    assert kept.decision == "rejected", kept.reason  # ... but not the incumbent
    poor = Candidate(z=np.asarray(rt.head.z0))
    beaten = adapt_context(rt, trials, mode="z", current=poor, digests=DIGESTS[:3])
    assert beaten.decision == "accepted", beaten.reason
    assert beaten.validation.current is not None


def test_a_regime_z_explains_is_accepted_and_no_gain_is_rejected(rt: FakeRuntime) -> None:
    out = adapt_context(rt, labelled_trials(rt, 3, shifted_z(rt)))
    assert out.requested == "auto"
    assert out.mode == "z"
    assert out.decision == "accepted", out.reason
    assert out.accepted
    same = adapt_context(rt, labelled_trials(rt, 3))  # labels from z₀ itself: the gate is on
    assert same.decision == "rejected", same.reason
    assert not same.accepted


def test_two_trials_are_enough_to_validate(rt: FakeRuntime) -> None:
    out = adapt_context(rt, labelled_trials(rt, 2, shifted_z(rt)), mode="auto")
    assert out.validation.folds == 2
    assert out.validation.z is not None
    assert out.validation.z_readout is not None
    assert out.decision == "accepted", out.reason


@pytest.mark.parametrize("mode", ["auto", "z", "z+readout"])
def test_one_trial_is_fitted_but_not_validated(rt: FakeRuntime, mode: str) -> None:
    out = adapt_context(rt, labelled_trials(rt, 1, shifted_z(rt)), mode=mode)  # type: ignore[arg-type]
    assert out.decision == "rejected"
    assert "needs at least 2 support trials; got 1" in out.reason
    assert out.validation.z is None
    assert out.validation.z_readout is None
    assert out.validation.folds == 1
    assert out.mode == ("z" if mode == "auto" else mode)
    assert out.n_rows == 40


def test_gate_off_accepts_but_still_measures_and_says_what_it_would_have_done(
        rt: FakeRuntime) -> None:
    trials = labelled_trials(rt, 3)
    gated = adapt_context(rt, trials, mode="z")
    out = adapt_context(rt, trials, mode="z", gate=False)
    assert gated.decision == "rejected"
    assert out.decision == "accepted"
    assert out.reason == f"gate off (would have been rejected): {gated.reason}"
    assert out.validation == gated.validation
