"""The FSR: power law, range, hysteresis, creep, lag and the ADC."""

from __future__ import annotations

import numpy as np
import pytest

from physics.interfaces import ContactResult
from physics.params import RegimeParams
from physics.sensors import fsr_adc
from tests.physics.contact_support import regime, times

FSR_EFFECTS = ("fsr_hysteresis", "fsr_creep", "fsr_lag", "fsr_noise", "fsr_quantisation")


def _contact(force: np.ndarray, eta: float = 1.0) -> ContactResult:
    n = force.size
    return ContactResult(force=np.column_stack([np.zeros((n, 2)), force]), normal=force,
                         sponge_compression=np.zeros(n), stem_deflection=np.zeros((n, 3)),
                         surface_deflection=np.zeros(n), load_distribution=np.full(n, eta))


def _adc(t: np.ndarray, force: np.ndarray, p: RegimeParams, eta: float = 1.0,
         seed: int = 0) -> np.ndarray:
    return fsr_adc(t=t, contact=_contact(force, eta), params=p, rng=np.random.default_rng(seed))


def _triangle(t: np.ndarray, top: float = 5.0) -> np.ndarray:
    half = t[-1] / 2
    return np.asarray(top * (1.0 - np.abs(t - half) / half))


def test_adc_counts_are_integers_in_range_about_120_per_newton() -> None:
    t = times(20.0)
    adc = _adc(t, _triangle(t), regime())
    assert np.array_equal(adc, np.round(adc))
    assert adc.min() >= 0.0
    assert adc.max() <= 1023.0
    assert 500.0 <= adc.max() <= 700.0  # 0-5 N → 0 to ~600 ADC
    ideal = _adc(t, _triangle(t), regime(off=FSR_EFFECTS))
    assert np.interp(1.0, _triangle(t)[: t.size // 2], ideal[: t.size // 2]) == pytest.approx(
        120.0, rel=0.01)


def test_power_law_exponent_bends_the_curve() -> None:
    t = times(10.0)
    f = np.linspace(0.0, 5.0, t.size)
    soft = _adc(t, f, regime(off=FSR_EFFECTS, fsr__exponent=0.85))
    hard = _adc(t, f, regime(off=FSR_EFFECTS, fsr__exponent=1.15))
    assert soft[-1] == pytest.approx(120.0 * 5.0 ** 0.85)
    assert hard[-1] == pytest.approx(120.0 * 5.0 ** 1.15)


def test_hysteresis_reads_high_on_unloading_independent_of_rate() -> None:
    quiet = ("fsr_creep", "fsr_lag", "fsr_noise", "fsr_quantisation")
    p = regime(off=quiet)
    gaps = []
    for seconds in (4.0, 40.0):
        t = times(seconds)
        f = _triangle(t)
        adc = _adc(t, f, p)
        up = np.interp(2.5, f[: t.size // 2], adc[: t.size // 2])
        down = np.interp(2.5, f[t.size // 2:][::-1], adc[t.size // 2:][::-1])
        gaps.append(down / up - 1.0)
    assert gaps[0] == pytest.approx(p["fsr.hysteresis"], rel=0.02)
    assert gaps[1] == pytest.approx(gaps[0], rel=1e-3)
    t = times(4.0)
    flat = _adc(t, _triangle(t), regime(off=FSR_EFFECTS))
    assert np.allclose(flat, flat[::-1], atol=1e-6)


def test_creep_grows_per_decade_under_a_held_load() -> None:
    t = times(30.0)
    f = np.where(t > 0.1, 3.0, 0.0)
    quiet = ("fsr_hysteresis", "fsr_lag", "fsr_noise", "fsr_quantisation")
    p = regime(off=quiet)
    adc = _adc(t, f, p)
    at = {s: adc[int(s * 300)] for s in (1.1, 10.1, 30.0)}
    c = p["fsr.creep"]
    assert at[10.1] / at[1.1] == pytest.approx((1 + c * np.log10(11)) / (1 + c * np.log10(2)),
                                               rel=1e-3)
    assert at[30.0] > at[10.1] > at[1.1]
    off = _adc(t, f, regime(off=(*quiet, "fsr_creep")))
    assert off[int(1.1 * 300)] == off[-1]


def test_lag_delays_a_step_and_settles_over_seconds() -> None:
    t = times(10.0)
    f = np.where(t >= 1.0, 3.0, 0.0)
    quiet = ("fsr_hysteresis", "fsr_creep", "fsr_noise", "fsr_quantisation")
    p = regime(off=quiet)
    adc = _adc(t, f, p)
    final = 120.0 * 3.0
    i = int(1.0 * 300)
    assert adc[i] < 0.5 * final  # the fast lag (20 ms) holds the first sample back
    assert adc[i + 30] < final * (1 - 0.5 * p["fsr.settle_weight"])  # slow part after 0.1 s
    assert adc[-1] == pytest.approx(final, rel=0.02)
    off = _adc(t, f, regime(off=(*quiet, "fsr_lag")))
    assert off[i] == pytest.approx(final)


def test_load_distribution_scales_the_reading() -> None:
    t = times(5.0)
    f = np.full(t.size, 3.0)
    p = regime(off=FSR_EFFECTS)
    assert _adc(t, f, p, eta=0.8)[-1] == pytest.approx(0.8 * _adc(t, f, p, eta=1.0)[-1])


def test_fsr_is_deterministic() -> None:
    t = times(5.0)
    p = regime()
    assert np.array_equal(_adc(t, _triangle(t), p, seed=4), _adc(t, _triangle(t), p, seed=4))


def test_foam_loops_follow_the_indentation_loss_factor_and_yield_force() -> None:
    from physics.params import load_regime
    from physics.sensors.fsr_mount import load_effects

    t = times(4.0)
    f = _triangle(t)  # a press and its release, 0 → 5 → 0 N
    x = 1e-3 * f / 5.0  # the imposed indentation, 0 → 1 mm → 0
    up, down = t.size // 4, 3 * t.size // 4  # 2.5 N while pressing, 2.5 N while releasing
    dt = float(t[1] - t[0])
    loss = load_regime("wood", "standard", effects={"sponge_loss": True},
                       overrides={"fsr.loss_factor": 0.1, "fsr.loss_width": 1e-4})
    u = load_effects(f, dt, loss, x)
    assert u[up] == pytest.approx(1.1 * f[up], rel=1e-6)  # slider at +1 beyond 0.1 mm
    assert u[down] == pytest.approx(0.9 * f[down], rel=1e-6)
    jenkins = load_regime("wood", "standard", effects={"sponge_yield": True},
                          overrides={"fsr.yield_force": 0.2, "fsr.yield_width": 1e-4})
    u = load_effects(f, dt, jenkins, x)
    assert u[up] - f[up] == pytest.approx(0.2, rel=1e-6)  # a constant yield force
    assert u[down] - f[down] == pytest.approx(-0.2, rel=1e-6)
    assert u.min() >= 0.0  # foam cannot pull on the FSR
    assert u[-1] == 0.0  # no load, no stress
    # Without an indentation (a load alone) the loops have no path and are skipped.
    assert np.array_equal(load_effects(f, dt, jenkins), f)
