"""One L-BFGS fit of a context on cached features: what it minimises and every field it reports."""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from runtime.adapt import AdaptationError, AdaptConfig, Support, adapt, encode, fit_context
from runtime.adapt import fit as fit_module
from runtime.head_np import loss_and_grad, loss_and_grad_projected
from tests.runtime.adapt.builders import (
    Clock,
    FakeRuntime,
    changed_readout,
    labelled_trials,
    shifted_z,
    support,
)


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def test_the_fit_is_a_stationary_point_of_the_penalised_loss(rt: FakeRuntime) -> None:
    sup, head = support(rt, z=shifted_z(rt)), rt.head
    cfg = AdaptConfig(l2_z=0.05, tol=1e-14)
    res = fit_context(head, sup, cfg)
    _, dz, _, _ = loss_and_grad(head, sup.features, sup.y_norm, res.z, head.readout_w,
                                head.readout_b)
    assert np.linalg.norm(dz + 2 * cfg.l2_z * res.z) < 1e-5
    assert np.linalg.norm(res.z) > 0.1  # the pull towards 0 did not win outright
    assert res.support_rmse < 0.5 * res.support_rmse_start


def test_a_z_only_fit_reports_every_field(rt: FakeRuntime, clock: Clock) -> None:
    head = rt.head
    sup = support(rt, z=shifted_z(rt), encode_seconds=0.25)
    res = fit_context(head, sup, AdaptConfig(k=7, max_iter=50))
    assert res.mode == "z"
    assert res.k == 7
    assert res.z.shape == (head.d_z,)
    assert res.readout is None
    assert res.n_rows == 30
    assert isinstance(res.n_iter, int)
    assert 1 <= res.n_iter <= 50
    assert res.support_rmse_start == pytest.approx(
        rmse(sup.y_adc, head.predict(sup.features, np.zeros(head.d_z))), rel=1e-12)
    np.testing.assert_allclose(res.residuals, sup.y_adc - head.predict(sup.features, res.z),
                               rtol=1e-12)
    assert res.support_rmse == pytest.approx(rmse(sup.y_adc, sup.y_adc - res.residuals),
                                             rel=1e-12)
    assert res.encode_seconds == 0.25
    assert res.fit_seconds == 0.0  # the clock stood still
    assert res.seconds == 0.25


def test_a_baseline_start_begins_at_z0(rt: FakeRuntime) -> None:
    head, sup = rt.head, support(rt, z=shifted_z(rt))
    at_z0 = rmse(sup.y_adc, head.predict(sup.features, head.z0))
    at_zero = rmse(sup.y_adc, head.predict(sup.features, np.zeros(head.d_z)))
    assert at_z0 != pytest.approx(at_zero, rel=1e-3)
    assert fit_context(head, sup, AdaptConfig(init="baseline")).support_rmse_start == \
        pytest.approx(at_z0, rel=1e-12)
    assert fit_context(head, sup, AdaptConfig(init="zero")).support_rmse_start == \
        pytest.approx(at_zero, rel=1e-12)


def test_max_iter_bounds_the_iterations(rt: FakeRuntime) -> None:
    res = fit_context(rt.head, support(rt, z=shifted_z(rt)), AdaptConfig(max_iter=1))
    assert res.n_iter == 1


@pytest.mark.parametrize("l2_readout", [1e-3, 10.0])
def test_a_readout_fit_owns_the_ridge_readout_of_its_z(rt: FakeRuntime,
                                                       l2_readout: float) -> None:
    head = rt.head
    sup = support(rt, readout=changed_readout(rt))
    res = fit_context(head, sup, AdaptConfig(mode="z+readout", l2_readout=l2_readout))
    z_only = fit_context(head, sup, AdaptConfig(mode="z"))
    assert res.mode == "z+readout"
    assert res.readout is not None
    w, c = loss_and_grad_projected(head, sup.features, sup.y_norm, res.z, l2_readout)[2:]
    np.testing.assert_allclose(res.readout[0], w, rtol=1e-12)
    assert res.readout[1] == pytest.approx(c, rel=1e-12)
    assert not np.shares_memory(res.readout[0], head.readout_w)
    own = head.predict(sup.features, res.z, res.readout)
    np.testing.assert_allclose(res.residuals, sup.y_adc - own, rtol=1e-12)
    assert res.support_rmse == pytest.approx(rmse(sup.y_adc, own), rel=1e-12)
    assert res.support_rmse < z_only.support_rmse
    # The start is z = 0 under the shared readout, as for z only.
    assert res.support_rmse_start == pytest.approx(z_only.support_rmse_start, rel=1e-12)


def test_the_fit_runs_on_one_blas_thread(rt: FakeRuntime, monkeypatch: pytest.MonkeyPatch
                                         ) -> None:
    calls: list[dict[str, Any]] = []
    real = fit_module.threadpool_limits

    def spy(**kw: Any) -> Any:
        calls.append(kw)
        return real(**kw)

    monkeypatch.setattr(fit_module, "threadpool_limits", spy)
    fit_context(rt.head, support(rt), AdaptConfig())
    assert calls == [{"limits": 1, "user_api": "blas"}]


def test_an_unknown_fit_mode_is_refused(rt: FakeRuntime) -> None:
    with pytest.raises(AdaptationError, match=r"unknown adaptation mode 'auto'; expected one of "
                       r"\('z', 'z\+readout'\)"):
        fit_context(rt.head, support(rt), AdaptConfig(mode="auto"))  # type: ignore[arg-type]


def test_a_support_without_samples_is_refused_naming_the_label_column(rt: FakeRuntime) -> None:
    empty = Support(np.zeros((0, 12)), np.zeros(0), np.zeros(0))
    with pytest.raises(AdaptationError) as caught:
        fit_context(rt.head, empty, AdaptConfig())
    assert str(caught.value).startswith("no labelled support samples")
    assert "adaptation needs trials with the model's label column" in str(caught.value)


def test_one_sample_can_be_fitted(rt: FakeRuntime) -> None:
    res = fit_context(rt.head, support(rt, n=1), AdaptConfig())
    assert res.n_rows == 1


def test_the_fit_logs_what_it_did(rt: FakeRuntime, caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG, logger="runtime.adapt.fit")
    res = fit_context(rt.head, support(rt, z=shifted_z(rt)), AdaptConfig())
    [record] = [r for r in caplog.records if r.name == "runtime.adapt.fit"]
    assert record.levelno == logging.DEBUG
    message = record.getMessage()
    assert message.startswith(f"adapted z on 30 rows: support RMSE {res.support_rmse_start:.2f} "
                              f"→ {res.support_rmse:.2f} ADC in {res.n_iter} iterations, ")
    assert message.endswith(" s")


def test_adapt_fits_the_first_k_trials(rt: FakeRuntime) -> None:
    trials = labelled_trials(rt, 4, shifted_z(rt))
    cfg = AdaptConfig(k=3, mode="z+readout")
    res = adapt(rt, trials, cfg)  # type: ignore[arg-type]
    alone = fit_context(rt.head, encode(rt, trials[:3], cfg), cfg)  # type: ignore[arg-type]
    assert res.k == 3
    assert res.n_rows == 120
    assert res.readout is not None
    np.testing.assert_allclose(res.z, alone.z, rtol=1e-12)


def test_adapt_defaults_to_five_trials_z_only(rt: FakeRuntime) -> None:
    res = adapt(rt, labelled_trials(rt, 5, shifted_z(rt)))  # type: ignore[arg-type]
    assert (res.k, res.mode, res.n_rows) == (5, "z", 200)
    assert res.readout is None


def test_adapt_refuses_fewer_than_k_trials(rt: FakeRuntime) -> None:
    with pytest.raises(AdaptationError, match="adaptation needs k=3 support trials, got 2"):
        adapt(rt, labelled_trials(rt, 2), AdaptConfig(k=3))  # type: ignore[arg-type]


def test_a_z_only_fit_never_solves_for_a_readout(rt: FakeRuntime) -> None:
    # A dead trunk (every ReLU off) makes the unregularised readout problem singular: a
    # z-only fit must not touch it.
    dead = replace(rt.head, ln_b=np.full(rt.head.ln_b.shape, -50.0))
    sup = support(rt)
    with pytest.raises(np.linalg.LinAlgError):
        fit_context(dead, sup, AdaptConfig(mode="z+readout", l2_readout=0.0))
    res = fit_context(dead, sup, AdaptConfig(mode="z", l2_readout=0.0))
    assert res.readout is None
    np.testing.assert_allclose(res.residuals, sup.y_adc - dead.predict(sup.features, res.z))
