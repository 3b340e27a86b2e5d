"""Memory operators and derivatives behave like the physics they stand for."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from physics.discrepancy.signals import (
    delay,
    lowpass,
    play_bank,
    powerlaw_state,
    relaxation_state,
    savgol_derivatives,
)


def test_savgol_derivatives_of_a_noisy_sine_are_close() -> None:
    dt = 1e-3
    t = np.arange(5000) * dt
    x = np.sin(2 * np.pi * t) + np.random.default_rng(0).normal(0, 1e-6, t.size)
    _, v, a = savgol_derivatives(x, dt, 31)
    w = 2 * np.pi
    assert np.max(np.abs(v - w * np.cos(w * t))[50:-50]) < 0.01 * w
    assert np.max(np.abs(a + w**2 * np.sin(w * t))[50:-50]) < 0.05 * w**2


def test_relaxation_state_solves_the_maxwell_equation() -> None:
    dt, tau = 1e-3, 0.05
    t = np.arange(2000) * dt
    x = np.minimum(t / 0.2, 1.0)  # ramp, then hold: the state relaxes during the hold
    q = relaxation_state(x, tau, dt)
    sol = solve_ivp(lambda s, y: [np.interp(s, t, np.gradient(x, dt)) - y[0] / tau],
                    (0, t[-1]), [0.0], t_eval=t, max_step=dt)
    assert np.max(np.abs(q - sol.y[0])) < 0.02 * np.max(np.abs(q))
    assert q[-1] < 1e-3 * q.max()  # fully relaxed at the end of the hold


def test_lowpass_has_unit_gain_and_lags() -> None:
    x = np.r_[np.zeros(10), np.ones(990)]
    y = lowpass(x, 0.01, 1e-3)
    assert abs(y[-1] - 1.0) < 1e-6
    assert abs(y[20] - (1 - np.exp(-1.0))) < 0.05


def test_stop_operator_is_bounded_and_rate_independent() -> None:
    t = np.linspace(0, 1, 1000)
    x = np.sin(2 * np.pi * 3 * t)
    slow = play_bank(x, np.array([0.2]))[:, 0]
    fast = play_bank(x[::4], np.array([0.2]))[:, 0]
    assert np.max(np.abs(slow)) <= 0.2 + 1e-12
    # The same path sampled more coarsely gives the same outputs: no time scale inside.
    np.testing.assert_allclose(slow[::4][100:], fast[100:], atol=0.05)


def test_powerlaw_and_delay_shapes() -> None:
    x = np.r_[np.zeros(10), np.ones(490)]
    y = powerlaw_state(x, 0.5, 0.01, 1e-3)
    assert y[10] > y[100] > y[-1] >= 0  # a step response that fades
    np.testing.assert_array_equal(delay(x, 5)[15:], x[10:-5])
