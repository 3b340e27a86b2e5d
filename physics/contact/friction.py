"""Friction of the wet sponge on the surface: load-dependent μ, Stribeck curve, stick-slip.

μ(F_N, v) = μ_k · (F_N / F_ref)^(−β) · [1 + (r_s − 1)·exp(−(v / v_s)²)] + c_v·v

* (F_N / F_ref)^(−β): a soft, wet contact's real area grows sub-linearly with load, so μ
  falls slowly with load (β ≈ 0.05–0.15) (``load_dependent_friction``; off: β = 0);
* the Stribeck term: the static/breakaway excess r_s = μ_s/μ_k decays over v_s, and a
  weak viscous term c_v·v from the water film.

The contact point c is tied to the commanded tip b by the in-plane stiffness k_t (stem
bending in series with sponge shear); friction on the tool is k_t·(c − b), capped by μ·F_N.
On surfaces without stick-slip (or with ``stick_slip`` off) the cap uses the commanded
speed, so friction changes smoothly. With stick-slip (stainless steel) the contact sticks
until k_t·|c − b| exceeds μ_s·F_N, then slips at μ(v_slip) — a sudden drop — and sticks
again when the slip speed falls below ``stick_velocity``: a sawtooth at slow speeds and at
stroke reversals, steady sliding at speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from physics.contact._jit import njit
from physics.params import RegimeParams

# fp: parameter vector layout
MU, RATIO, VS, VISC, BETA, FREF, FFLOOR, STICKSLIP, VSTICK, VCAP = range(10)
FP_SIZE = 10
# The water-film term sees the commanded sliding speed (the massless contact point's
# one-sample snap at breakaway is no sliding speed), capped at the task's range.
VISCOUS_SPEED_CAP = 0.2  # m/s
# fs: state vector layout (contact point, stuck flag, slip speed)
CX, CY, STUCK, VSLIP = range(4)
FS_SIZE = 4


@dataclass(frozen=True)
class FrictionParams:
    """Friction parameters of one surface for one trial, with the effect switches applied."""

    mu: float  # kinetic μ at the reference load
    static_ratio: float  # μ_s / μ_k
    stribeck_v: float  # m/s
    viscous: float  # s/m
    load_exponent: float
    load_ref: float  # N
    load_floor: float  # N, below it μ stops growing
    stick_slip: bool
    stick_velocity: float  # m/s

    @classmethod
    def from_params(cls, p: RegimeParams) -> FrictionParams:
        """Read the ``friction.*`` parameters and apply the friction effect switches."""
        return cls(
            mu=p["friction.mu"],
            static_ratio=p["friction.static_ratio"],
            stribeck_v=p["friction.stribeck_v"],
            viscous=p["friction.viscous"],
            load_exponent=(p["friction.load_exponent"]
                           if p.enabled("load_dependent_friction") else 0.0),
            load_ref=p["friction.load_ref"],
            load_floor=p["friction.load_floor"],
            stick_slip=p.enabled("stick_slip") and p["friction.stick_slip"] > 0.5,
            stick_velocity=p["friction.stick_velocity"],
        )

    def vector(self) -> np.ndarray:
        """Pack the parameters for the compiled chain."""
        fp = np.zeros(FP_SIZE)
        fp[MU], fp[RATIO], fp[VS], fp[VISC] = (self.mu, self.static_ratio, self.stribeck_v,
                                               self.viscous)
        fp[BETA], fp[FREF], fp[FFLOOR] = self.load_exponent, self.load_ref, self.load_floor
        fp[STICKSLIP], fp[VSTICK] = float(self.stick_slip), self.stick_velocity
        fp[VCAP] = VISCOUS_SPEED_CAP
        return fp

    def coefficient(self, normal: float, speed: float) -> float:
        """Return μ at this normal load (N) and sliding speed (m/s)."""
        return float(coefficient(self.vector(), normal, speed, speed))


@njit
def coefficient(fp: np.ndarray, fn: float, v: float, v_film: float) -> float:
    """Return μ(F_N, v): Stribeck term at the slip speed v, water film at the sliding speed."""
    load = (max(fn, fp[FFLOOR]) / fp[FREF]) ** (-fp[BETA])
    q = v / fp[VS]
    return float(fp[MU] * load * (1.0 + (fp[RATIO] - 1.0) * math.exp(-q * q))
                 + fp[VISC] * min(v_film, fp[VCAP]))


@njit
def step(fp: np.ndarray, fs: np.ndarray, bx: float, by: float, fn: float, kt: float,
         speed: float, dt: float) -> tuple[float, float]:
    """Advance the contact point one sample; return the friction force (fx, fy) on the tool."""
    if fn <= 0.0:
        fs[CX], fs[CY], fs[STUCK], fs[VSLIP] = bx, by, 1.0, 0.0
        return 0.0, 0.0
    dx = fs[CX] - bx
    dy = fs[CY] - by
    stretch = math.sqrt(dx * dx + dy * dy)
    if fp[STICKSLIP] > 0.5:
        if fs[STUCK] > 0.5 and kt * stretch <= coefficient(fp, fn, 0.0, speed) * fn:
            return kt * dx, kt * dy
        # Slipping: the contact point sits where the spring carries μ(v_slip)·F_N.
        v = max(fs[VSLIP], speed)
        cx, cy = fs[CX], fs[CY]
        for _ in range(4):
            reach = coefficient(fp, fn, v, speed) * fn / kt
            if stretch <= reach:  # the spring no longer holds it past the limit: sticks
                fs[STUCK], fs[VSLIP] = 1.0, 0.0
                return kt * dx, kt * dy
            nx = bx + dx / stretch * reach
            ny = by + dy / stretch * reach
            v = math.sqrt((nx - fs[CX]) ** 2 + (ny - fs[CY]) ** 2) / dt
            cx, cy = nx, ny
        fs[CX], fs[CY], fs[VSLIP] = cx, cy, v
        fs[STUCK] = 1.0 if v < fp[VSTICK] else 0.0
        return kt * (cx - bx), kt * (cy - by)
    reach = coefficient(fp, fn, speed, speed) * fn / kt
    fs[STUCK] = 1.0
    if stretch > reach:
        fs[CX] = bx + dx / stretch * reach
        fs[CY] = by + dy / stretch * reach
        fs[STUCK] = 0.0
    return kt * (fs[CX] - bx), kt * (fs[CY] - by)
