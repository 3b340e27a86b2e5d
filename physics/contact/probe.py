"""Synthetic tip kinematics for tests, benches and the calibration: press, hold, slide, lift.

Not the motion planner (``physics.motion``): a simple, fully controlled path that exercises
the chain — a descent from ``hover`` to ``depth``, a hold, back-and-forth strokes along y
at ``speed``, and a lift — at a fixed tilt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physics.interfaces import PHASES, TipKinematics
from physics.trial import SAMPLE_RATE_HZ


@dataclass(frozen=True)
class Probe:
    """A press-hold-slide-lift path; times in s, lengths in m, angles in rad."""

    depth: float = 0.004
    tilt: float = np.deg2rad(30.0)
    heading: float = 0.0
    hover: float = 0.01
    approach: float = 1.0
    hold: float = 1.0
    slide: float = 10.0
    speed: float = 0.09
    stroke: float = 0.15
    lift: float = 1.0
    rate: float = SAMPLE_RATE_HZ

    def kinematics(self) -> TipKinematics:
        """Return the path as TipKinematics in the surface frame S."""
        total = self.approach + self.hold + self.slide + self.lift
        n = round(total * self.rate) + 1
        t = np.arange(n) / self.rate
        blend = _smooth(t / self.approach)
        z = self.hover - (self.hover + self.depth) * blend
        up = _smooth((t - (total - self.lift)) / self.lift)
        z = np.where(t > total - self.lift, -self.depth + (self.hover + self.depth) * up, z)
        ts = np.clip(t - self.approach - self.hold, 0.0, self.slide)
        # Triangle-wave strokes along y with smoothed reversals.
        period = 2.0 * self.stroke / self.speed
        phase = (ts / period) % 1.0
        tri = np.where(phase < 0.5, 4.0 * phase - 1.0, 3.0 - 4.0 * phase)
        y = 0.5 * self.stroke * np.sin(0.5 * np.pi * tri)
        y = np.where(ts > 0, y + 0.5 * self.stroke, 0.0)
        pos = np.column_stack([np.zeros(n), y, z])
        vel = np.gradient(pos, t, axis=0)
        phase_code = np.full(n, PHASES.index("sliding"), dtype=np.int8)
        phase_code[t < self.approach] = PHASES.index("approach")
        phase_code[(t >= self.approach) & (t < self.approach + self.hold)] = PHASES.index(
            "loading")
        phase_code[t > total - self.lift] = PHASES.index("lift_off")
        return TipKinematics(t=t, position=pos, velocity=vel, tilt=np.full(n, self.tilt),
                             tilt_axis_angle=np.full(n, self.heading), phase=phase_code)


def _smooth(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return np.asarray(s * s * s * (10.0 + s * (-15.0 + 6.0 * s)))


def depth_profile(t: np.ndarray, depth: np.ndarray, *, tilt: float = 0.0,
                  heading: float = 0.0) -> TipKinematics:
    """Return a stationary press following the depth profile (m, > 0 below the surface)."""
    n = t.shape[0]
    pos = np.column_stack([np.zeros(n), np.zeros(n), -np.asarray(depth, dtype=np.float64)])
    vel = np.gradient(pos, t, axis=0)
    return TipKinematics(t=t, position=pos, velocity=vel, tilt=np.full(n, tilt),
                         tilt_axis_angle=np.full(n, heading),
                         phase=np.full(n, PHASES.index("loading"), dtype=np.int8))
