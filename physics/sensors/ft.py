"""The wrist force/torque sensor (OnRobot HEX-E) at the flange, and the true tip wrench.

F_meas = Rᵀ·(F_contact + m·(g − a)) + bias(t) + noise, then the on-board low-pass and the
paper's 0.5 N / 0.025 N·m resolution. Moments are about the flange origin: the contact
force acts at the deflected tip, L·z_F + δ_stem; the tool's weight and inertia at its
centre of mass com_z·z_F (z_F the flange z axis in S, pointing from the flange to the tip).
The acceleration of the centre of mass is taken as the flange's (rotational terms are
< 1 % of it at wiping rates).

* noise: white, per axis (HEX-E: Fxy 0.035 N, Fz 0.15 N, torques 0.0015 N·m) × the
  robot-vibration factor; the levels are what the filtered output shows;
* drift: an Ornstein–Uhlenbeck zero offset per axis, stationary rms ``ft.drift`` (N;
  torques × ``ft.drift_arm``), correlation time ``ft.drift_tau`` (minutes): a trial starts
  at a random offset and wanders slowly;
* low-pass: Butterworth at ``ft.lowpass_hz`` (15 Hz driver default), causal, started at
  rest on the first sample.

Effect switches: ``tool_gravity_inertia``, ``ft_noise``, ``ft_drift``, ``ft_lowpass``,
``ft_quantisation``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, lfilter, lfilter_zi

from physics.contact.stem import StemParams, flange_force
from physics.interfaces import ContactResult, TipKinematics
from physics.params import RegimeParams
from physics.sensors.fsr import sample_step

F64 = NDArray[np.float64]


def _check(n: int, rotation: np.ndarray, accel: np.ndarray | None = None) -> None:
    if rotation.shape != (n, 3, 3):
        raise ValueError(f"rotation must be (N, 3, 3) with N = {n}, got {rotation.shape}")
    if accel is not None and accel.shape != (n, 3):
        raise ValueError(f"accel must be (N, 3) with N = {n}, got {accel.shape}")


def _tip_lever(contact: ContactResult, rotation: F64, params: RegimeParams) -> F64:
    """Return the flange → deflected tip vector in S, (N, 3)."""
    length = params["tool.stem_length"] + params["tool.grip_offset"]  # as in joint_path
    return np.asarray(rotation[:, :, 2] * length + contact.stem_deflection)


def true_tip_wrench_at_flange(kin: TipKinematics, contact: ContactResult, rotation: F64,
                              params: RegimeParams) -> F64:
    """Return the contact wrench on the robot at the flange, in S: (N, 6) [F, M about flange].

    The environment's force on the tip as the stem passes it on (in-plane through the tip
    mass, see ``physics.contact.stem``), with its moment about the flange (the tool's own
    weight and inertia are the robot's payload, not part of it). τ = Jᵀ·wrench.
    """
    _check(kin.t.shape[0], rotation)
    force = flange_force(np.asarray(contact.force, dtype=np.float64),
                         np.asarray(kin.tilt, dtype=np.float64), StemParams.from_params(params),
                         sample_step(kin.t))
    moment = np.cross(_tip_lever(contact, rotation, params), force)
    return np.asarray(np.column_stack([force, moment]))


def _in_flange(rotation: F64, vectors: F64) -> F64:
    return np.asarray(np.einsum("nji,nj->ni", rotation, vectors))  # Rᵀ·v per sample


def _drift(n: int, dt: float, rms: F64, tau: float, draws: F64) -> F64:
    """Return an OU zero offset (n, 6) with stationary rms per axis, exact AR(1) steps."""
    a = math.exp(-dt / tau)
    start = draws[0] * rms
    innov = draws[1:n] * rms * math.sqrt(1.0 - a * a)
    out = np.empty((n, 6))
    out[0] = start
    if n > 1:
        rest, _ = lfilter([1.0], [1.0, -a], innov, axis=0, zi=(a * start)[None, :])
        out[1:] = rest
    return out


def _lowpass_design(params: RegimeParams, dt: float) -> tuple[F64, F64]:
    fs = 1.0 / dt
    cutoff = min(params["ft.lowpass_hz"], 0.45 * fs)
    b, a = butter(int(params["ft.lowpass_order"]), cutoff, fs=fs)
    return np.asarray(b), np.asarray(a)


def _noise_gain(b: F64, a: F64) -> float:
    """Return the rms gain of the filter for white noise (√Σh²)."""
    impulse = np.zeros(4096)
    impulse[0] = 1.0
    h = lfilter(b, a, impulse)
    return float(np.sqrt(np.sum(h * h)))


def wrist_ft(*, kin: TipKinematics, contact: ContactResult, rotation: F64, accel: F64,
             params: RegimeParams, rng: np.random.Generator) -> F64:
    """Return the wrist F/T reading (N, 6) [fx fy fz mx my mz] in the flange frame."""
    n = kin.t.shape[0]
    _check(n, rotation, accel)
    dt = sample_step(kin.t)
    wrench = true_tip_wrench_at_flange(kin, contact, rotation, params)
    force, moment = wrench[:, :3].copy(), wrench[:, 3:].copy()
    if params.enabled("tool_gravity_inertia"):
        g = np.array([0.0, 0.0, -params["ft.gravity"]])
        load = params["tool.mass"] * (g[None, :] - accel)  # weight + d'Alembert force
        force += load
        moment += np.cross(rotation[:, :, 2] * params["tool.com_z"], load)
    reading = np.column_stack([_in_flange(rotation, force), _in_flange(rotation, moment)])

    # Random draws happen whatever the switches, so one effect never shifts another's.
    drift_draws = rng.standard_normal((n + 1, 6))
    noise_draws = rng.standard_normal((n, 6))
    drift_rms = params["ft.drift"] * np.array([1.0, 1.0, 1.0] + [params["ft.drift_arm"]] * 3)
    if params.enabled("ft_drift"):
        reading += _drift(n, dt, drift_rms, params["ft.drift_tau"], drift_draws)
    b, a = _lowpass_design(params, dt)
    lowpass = params.enabled("ft_lowpass")
    if params.enabled("ft_noise"):
        sigma = params["ft.vibration"] * np.array(
            [params["ft.noise_fxy"]] * 2 + [params["ft.noise_fz"]]
            + [params["ft.noise_torque"]] * 3)
        # Spec levels are what the filtered output shows: pre-scale the white noise.
        scale = 1.0 / _noise_gain(b, a) if lowpass else 1.0
        reading += noise_draws * sigma * scale
    if lowpass:
        zi = lfilter_zi(b, a)[:, None] * reading[0][None, :]
        reading, _ = lfilter(b, a, reading, axis=0, zi=zi)
    if params.enabled("ft_quantisation"):
        res = np.array([params["ft.resolution_force"]] * 3 + [params["ft.resolution_torque"]] * 3)
        reading = np.round(reading / res) * res
    return np.asarray(reading, dtype=np.float64)
