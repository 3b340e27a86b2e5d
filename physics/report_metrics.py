"""Numbers for the simulator report: ranges, history, regime differences (pure numpy)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter

from physics.interfaces import PHASES
from physics.params import RegimeParams
from physics.robot import UR5E
from physics.trial import FEATURES, JOINT_POSITIONS, JOINT_TORQUES, JOINT_VELOCITIES, Trial

WINDOW_S = 0.5
LAG_STEP = 10  # samples between the window's taps (30 Hz inside the 0.5 s window)
RIDGE_ALPHA = 1.0  # fixed in advance, on standardised inputs; not tuned on validation
CALIBRATED_N = 5.0
_PHASE = {name: i for i, name in enumerate(PHASES)}


@dataclass
class Ranges:
    """Extremes of the channels over a set of trials, against the UR5e limits."""

    fsr_max_calibrated: float  # max ADC where the true force is within 0-5 N
    fsr_p999: float
    fsr_min: float
    torque_ratio: np.ndarray  # (6,) max |τ| / limit
    speed_ratio: np.ndarray  # (6,) max |q̇| / limit


def ranges(trials: list[Trial]) -> Ranges:
    """Return the channel extremes over the trials."""
    fsr = np.concatenate([t.frame["fsr"].to_numpy() for t in trials])
    fn = np.concatenate([t.frame["gt_fn"].to_numpy() for t in trials])
    tau = np.concatenate([t.frame.loc[:, list(JOINT_TORQUES)].to_numpy() for t in trials])
    dq = np.concatenate([t.frame.loc[:, list(JOINT_VELOCITIES)].to_numpy() for t in trials])
    cal = fn <= CALIBRATED_N
    return Ranges(
        fsr_max_calibrated=float(fsr[cal].max()), fsr_p999=float(np.percentile(fsr, 99.9)),
        fsr_min=float(fsr.min()),
        torque_ratio=np.abs(tau).max(axis=0) / UR5E.torque_limit,
        speed_ratio=np.abs(dq).max(axis=0) / UR5E.velocity_limit)


def _windows(x: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """Return rows [x_t, x_{t-l1}, ...] for t >= max lag, shape (N - L, F · len(lags))."""
    start = int(lags.max())
    return np.hstack([x[start - lag: x.shape[0] - lag] for lag in lags])


def _design(trials: list[Trial], lags: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    xs, ys = [], []
    start = round(WINDOW_S * 300)  # both models score the same samples
    for t in trials:
        x = t.frame.loc[:, list(FEATURES)].to_numpy(dtype=np.float64)
        y = t.frame["fsr"].to_numpy(dtype=np.float64)
        w = _windows(x, lags)[start - int(lags.max()):]
        xs.append(w[::stride])
        ys.append(y[start:][::stride])
    return np.vstack(xs), np.concatenate(ys)


def _ridge_rmse(train: list[Trial], val: list[Trial], lags: np.ndarray) -> float:
    x, y = _design(train, lags, stride=3)
    mu, sd = x.mean(axis=0), x.std(axis=0) + 1e-9
    xs = np.hstack([(x - mu) / sd, np.ones((x.shape[0], 1))])
    reg = RIDGE_ALPHA * np.eye(xs.shape[1])
    reg[-1, -1] = 0.0  # the intercept is not penalised
    coef = np.linalg.solve(xs.T @ xs + reg, xs.T @ y)
    xv, yv = _design(val, lags, stride=1)
    pred = np.hstack([(xv - mu) / sd, np.ones((xv.shape[0], 1))]) @ coef
    return float(np.sqrt(np.mean((pred - yv) ** 2)))


def history_rmse(train: list[Trial], val: list[Trial]) -> tuple[float, float]:
    """Return the validation RMSE (ADC) of ridge on the current sample and on a 0.5 s window."""
    current = _ridge_rmse(train, val, np.array([0]))
    window = _ridge_rmse(train, val, np.arange(0, int(WINDOW_S * 300), LAG_STEP))
    return current, window


@dataclass
class RegimeMetrics:
    """How one regime's trials behave: impacts, and what the wrist sees of the tip."""

    impact_spike: float  # N: peak of the force above its 0.1 s running median, first 0.25 s
    impact_rate: float  # peak dF/dt in that window, N/s
    wrist_r2: float  # R² of a linear fit of the true normal force from the wrist force in S
    wrist_slope: float  # N of tip force per N of wrist normal force
    moment_per_newton: float  # median |m_xy| / Fn while sliding, N·m/N


def _wrist_force_in_s(trial: Trial) -> np.ndarray:
    from physics.robot import forward

    q = trial.frame.loc[:, list(JOINT_POSITIONS)].to_numpy()
    rot = forward(q)[:, :3, :3]
    f = trial.frame.loc[:, ["fx", "fy", "fz"]].to_numpy()
    return np.asarray(np.einsum("nij,nj->ni", rot, f))


def regime_metrics(trials: list[Trial]) -> RegimeMetrics:
    """Return the regime's metrics, averaged over its trials."""
    over, rate, mom = [], [], []
    fz_all, fn_all = [], []
    for trial in trials:
        f = trial.frame
        fn = f["gt_fn"].to_numpy()
        phase = f["gt_phase"].to_numpy()
        touching = np.flatnonzero(fn > 0.0)
        if touching.size:
            s = touching[0]
            win = slice(s, s + 75)
            smooth = median_filter(fn, size=31, mode="nearest")
            over.append(float(np.max(fn[win] - smooth[win])))
            rate.append(float(np.max(np.abs(np.diff(fn[win]))) * 300.0))
        fz = _wrist_force_in_s(trial)[:, 2]
        contact = fn > 0.05
        fz_all.append(fz[contact] - np.median(fz[~contact]))  # tare on the free-air samples
        fn_all.append(fn[contact])
        sliding = phase == _PHASE["sliding"]
        m = np.hypot(f["mx"].to_numpy(), f["my"].to_numpy())
        if (sliding & contact).any():
            mom.append(float(np.median(m[sliding & contact] / fn[sliding & contact])))
    fz_c, fn_c = np.concatenate(fz_all), np.concatenate(fn_all)
    a = np.column_stack([fz_c, np.ones_like(fz_c)])
    coef, *_ = np.linalg.lstsq(a, fn_c, rcond=None)
    resid = fn_c - a @ coef
    r2 = 1.0 - float(resid.var() / max(fn_c.var(), 1e-12))
    return RegimeMetrics(
        impact_spike=float(np.mean(over)) if over else float("nan"),
        impact_rate=float(np.mean(rate)) if rate else float("nan"),
        wrist_r2=r2, wrist_slope=float(coef[0]),
        moment_per_newton=float(np.median(mom)) if mom else float("nan"))


@dataclass
class PressLoop:
    """A controlled press and release of one regime at its nominal parameters."""

    depth: np.ndarray  # (N,) commanded depth, m
    force: np.ndarray  # (N,) true normal force, N
    loss: float  # dissipated fraction of the work put in
    area_mj: float


PRESS_FORCE = 3.0  # N: the middle of the 1-5 N range
PRESS_TILT = np.deg2rad(32.0)
PRESS_TIME = 2.0  # s down, then the same up


def press_loop(params: RegimeParams, seed: int = 0) -> PressLoop:
    """Press the tool straight down to 3 N (quasi-static plan) and release; return the loop."""
    from physics.contact import simulate_contact, static_penetration
    from physics.contact.probe import depth_profile

    depth = static_penetration(PRESS_FORCE, float(PRESS_TILT), params)
    t = np.arange(round(2 * PRESS_TIME * 300) + 1) / 300.0
    x = depth * (1.0 - np.abs(t - PRESS_TIME) / PRESS_TIME)
    kin = depth_profile(t, x, tilt=float(PRESS_TILT), heading=float(np.pi / 2))
    fn = simulate_contact(kin, params, np.random.default_rng(seed)).normal
    dx = np.diff(x, prepend=x[0])
    w_in = float(np.sum(fn * np.clip(dx, 0, None)))
    w_out = float(-np.sum(fn * np.clip(dx, None, 0)))
    return PressLoop(depth=x, force=fn, loss=(w_in - w_out) / max(w_in, 1e-12),
                     area_mj=1e3 * (w_in - w_out))
