"""The FSR calibration on simulated texture-analyser presses."""

from __future__ import annotations

import numpy as np
import pytest

from physics.calibration import Calibration, fit_calibration, press_profile
from tests.physics.contact_support import regime


def test_calibration_fits_a_fifth_order_polynomial_with_small_rmse() -> None:
    cal = fit_calibration(regime(), np.random.default_rng(0))
    assert cal.coeffs.shape == (6,)
    assert 0.0 < cal.rmse_n < 0.08  # the paper's calibration RMSE
    # Holds and unloading carry hysteresis and creep the loading fit cannot see.
    assert cal.rmse_cycle_n > cal.rmse_n
    assert cal.to_newton(cal.adc_max) == pytest.approx(5.0, abs=0.1)
    assert float(cal.to_newton(120.0)) == pytest.approx(1.0, abs=0.15)


def test_to_newton_extends_linearly_beyond_the_range() -> None:
    cal = fit_calibration(regime(), np.random.default_rng(0))
    top = float(cal.to_newton(cal.adc_max))
    beyond = cal.to_newton(np.array([cal.adc_max + 100.0, cal.adc_max + 200.0]))
    assert beyond[1] - beyond[0] == pytest.approx(beyond[0] - top, rel=1e-9)
    assert beyond[0] > top


def test_calibration_round_trips_and_is_deterministic() -> None:
    a = fit_calibration(regime(), np.random.default_rng(1))
    b = fit_calibration(regime(), np.random.default_rng(1))
    assert np.array_equal(a.coeffs, b.coeffs)
    d = a.to_dict()
    assert d["degree"] == 5
    assert len(d["coeffs"]) == 6
    back = Calibration.from_dict(d)
    adc = np.linspace(0, 600, 7)
    assert np.allclose(back.to_newton(adc), a.to_newton(adc))


def test_ideal_sensor_calibrates_nearly_perfectly() -> None:
    off = {"fsr_hysteresis", "fsr_creep", "fsr_lag", "fsr_noise", "fsr_quantisation"}
    cal = fit_calibration(regime(off=off), np.random.default_rng(0))
    real = fit_calibration(regime(), np.random.default_rng(0))
    assert cal.rmse_n < 0.01
    assert cal.rmse_n < real.rmse_n


def test_press_profile_covers_zero_to_five_newton() -> None:
    t, load, loading = press_profile(regime())
    assert load.min() == 0.0
    assert load.max() == pytest.approx(5.0)
    assert np.all(np.diff(load)[loading[:-1] & loading[1:]] > 0.0)
    assert t.size == load.size
