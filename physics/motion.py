"""Motion planning of one swabbing trial: approach, press, overlapping S-strokes, lift-off.

The plan is made in the surface frame S (origin on the surface plane, z up) at 300 Hz:
the undeformed tool-tip path (``TipKinematics``) and the flange poses that carry it.
Per-trial variation (force, speed, tilt, stroke count and length, start point, timing)
comes from the ``motion.*`` parameters drawn per trial (``RegimeParams.draw``).

Conventions: the tool axis u (from the tip to the flange) leans by ``tilt`` from the
surface normal toward the in-plane heading ``tilt_axis_angle`` (0 = +x of S, toward the
robot base); the flange z axis is -u. Strokes run along y of S and step along x at every
reversal, so consecutive strokes overlap (spacing below the sponge width).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from physics.interfaces import PHASES, TipKinematics
from physics.params import RegimeParams
from physics.robot.ur5e import F64
from physics.trial import SAMPLE_RATE_HZ

PHASE = {name: np.int8(i) for i, name in enumerate(PHASES)}
FORCE_GRID = 7  # static_penetration evaluations to map the force profile to depth
TEMPLATE_MAX = 0.25  # m: templates run from ~10 × 10 to 25 × 25 cm (physics.md)
MIN_STROKE = 0.08  # m: shortest stroke once the sliding time is shared out


@dataclass
class MotionPlan:
    """A planned trial: tip kinematics plus the flange poses and accelerations in S."""

    kin: TipKinematics
    flange_position: F64  # (N, 3) m, in S
    rotation: F64  # (N, 3, 3) flange axes expressed in S (columns)
    accel: F64  # (N, 3) flange linear acceleration in S, m/s²
    target_force: F64  # (N,) the force the press depth is planned for, N (0 off contact)
    info: dict[str, Any] = field(default_factory=dict)


def smoothstep(s: F64) -> F64:
    """Return the quintic minimum-jerk blend 10s³ - 15s⁴ + 6s⁵ of s clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return np.asarray(s * s * s * (10.0 + s * (-15.0 + 6.0 * s)))


def tool_rotation(tilt: float, heading: float) -> F64:
    """Return the flange axes in S for a tool leaning by ``tilt`` toward ``heading`` (rad)."""
    c, s = np.cos(heading), np.sin(heading)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    ct, st = np.cos(tilt), np.sin(tilt)
    ry = np.array([[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]])
    # Tool straight down, flange x along +y of S: the UR5e's natural wiping wrist pose.
    down = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    return np.asarray(rz @ ry @ down)


#: Distance covered in half a reversal, in units of speed × reversal time: ∫₀^½ (1 − 2 s(τ)) dτ.
HALF_TURN = 0.34375


def _stroke_velocity(t: F64, n_strokes: int, t_const: float, t_rev: float, speed: float,
                     spacing: float, side: float) -> tuple[F64, F64, NDArray[np.bool_]]:
    """Return (vx, vy, reversal mask) of n S-strokes starting at t = 0.

    The along-stroke velocity ramps up from rest in t_rev / 2, cruises for t_const, turns
    around in t_rev (v → −v, minimum-jerk), ... and ramps down to rest in t_rev / 2. The
    step to the next stroke (a smooth bump of vx) happens inside each turn.
    """
    half = 0.5 * t_rev
    sigma = smoothstep(t / half)
    vx = np.zeros_like(t)
    rev = np.zeros(t.shape, dtype=bool)
    end = half + t_const  # start of the first turn
    for k in range(n_strokes - 1):
        tau = (t - end) / t_rev
        sign = 1.0 if k % 2 == 0 else -1.0
        inside = (tau >= 0.0) & (tau < 1.0)
        # From +sign to -sign over the turn; afterwards the cruise at -sign continues.
        sigma = np.where(tau >= 0.0, sign * (1.0 - 2.0 * smoothstep(tau)), sigma)
        bump = np.clip(tau, 0.0, 1.0)
        vx += side * spacing / t_rev * 30.0 * bump**2 * (1.0 - bump) ** 2
        rev |= inside
        end += t_rev + t_const
    last = 1.0 if (n_strokes - 1) % 2 == 0 else -1.0
    sigma = np.where(t >= end, last * (1.0 - smoothstep((t - end) / half)), sigma)
    return vx, speed * sigma, rev


def plan_trial(p: RegimeParams, rng: np.random.Generator) -> MotionPlan:
    """Plan one trial from drawn parameters (``p.draw(rng)`` already applied)."""
    from physics.contact import static_penetration  # the contact chain plans the press

    dt = 1.0 / SAMPLE_RATE_HZ
    tilt = np.deg2rad(p["motion.tilt"])
    heading = p["motion.tilt_heading"]
    speed = p["motion.speed"]
    t_rev = p["motion.reversal_time"]
    idle, t_app, t_dwell = p["motion.idle_time"], p["motion.approach_time"], p["motion.dwell_time"]
    t_lift, hover = p["motion.lift_time"], p["motion.hover_height"]
    t_slide = max(p["motion.duration"] - 2 * idle - t_app - t_dwell - t_lift, 2 * t_rev + 1.0)
    # A stroke (turn point to turn point) of length L takes L/v + (1 - 2·HALF_TURN)·t_rev.
    per_stroke = p["motion.stroke_length"] / speed + (1.0 - 2 * HALF_TURN) * t_rev
    n_strokes = max(2, round(t_slide / per_stroke))
    # Fill the sliding time exactly: adjust the stroke length, keep it in a sane band.
    length = float(np.clip(speed * (t_slide / n_strokes - (1.0 - 2 * HALF_TURN) * t_rev),
                           MIN_STROKE, TEMPLATE_MAX))
    t_const = max(length / speed - 2 * HALF_TURN * t_rev, 0.0)
    t_slide = n_strokes * (t_const + t_rev)
    total = 2 * idle + t_app + t_dwell + t_slide + t_lift
    n = round(total * SAMPLE_RATE_HZ) + 1
    t: F64 = np.asarray(np.arange(n) * dt, dtype=np.float64)

    # Force target and its depth: a slow drift during the strokes, as a hand varies.
    force = p["motion.target_force"]
    t_s0 = idle + t_app + t_dwell
    t_s1 = t_s0 + t_slide
    in_slide = smoothstep((t - t_s0) / t_rev) * (1.0 - smoothstep((t - t_s1 + t_rev) / t_rev))
    amp = p["motion.depth_modulation"] if p.enabled("depth_modulation") else 0.0
    phase0 = rng.uniform(0.0, 2.0 * np.pi)
    wave = np.sin(2.0 * np.pi * p["motion.depth_modulation_hz"] * (t - t_s0) + phase0)
    force_t = force * (1.0 + amp * in_slide * wave)
    grid = np.linspace(force * (1.0 - amp) * 0.999, force * (1.0 + amp) * 1.001, FORCE_GRID)
    depths = np.array([static_penetration(float(f), float(tilt), p) for f in grid])
    depth_t = np.interp(force_t, grid, depths)

    # Vertical profile: min-jerk descent from hover to the press depth, hold, lift.
    z = np.full(n, hover)
    a0, a1 = idle, idle + t_app
    z = np.where(t >= a0, hover - (hover + depth_t) * smoothstep((t - a0) / t_app), z)
    l0 = t_s1
    lift = smoothstep((t - l0) / t_lift)
    z = np.where(t >= l0, -depth_t * (1.0 - lift) + hover * lift, z)

    # Many short strokes step less, so the swept area stays within the template.
    spacing = min(p["motion.stroke_spacing"], TEMPLATE_MAX / (n_strokes - 1))
    side = float(rng.choice([-1, 1]))
    vx, vy, rev = _stroke_velocity(t - t_s0, n_strokes, t_const, t_rev, speed, spacing, side)
    # The swept area is centred on the template (plus the start offset), whichever way the
    # strokes step, so the arm never folds in toward its base.
    x0 = p["robot.template_x"] + p["motion.start_x"] - 0.5 * side * spacing * (n_strokes - 1)
    y0 = p["robot.template_y"] + p["motion.start_y"] - 0.5 * length
    # Plain summation of the smooth velocity keeps velocity and position consistent.
    x = x0 + np.cumsum(vx) * dt
    y = y0 + np.cumsum(vy) * dt
    position = np.column_stack([x, y, z])
    velocity = np.gradient(position, dt, axis=0)
    accel = np.gradient(velocity, dt, axis=0)

    touching = np.asarray(z < 0.0, dtype=bool)
    phase = np.full(n, PHASE["free_air"])
    phase[(t >= a0) & (t < a1)] = PHASE["approach"]
    first = int(np.argmax(touching)) if touching.any() else n
    phase[(t >= t[min(first, n - 1)]) & (t < a1 + t_dwell) & touching] = PHASE["loading"]
    phase[(t >= t[min(first, n - 1)]) & (t < t[min(first, n - 1)] + p["motion.impact_time"])
          & touching] = PHASE["impact"]
    sliding = (t >= t_s0) & (t < t_s1)
    phase[sliding] = PHASE["sliding"]
    phase[sliding & rev] = PHASE["reversal"]
    up = t >= l0
    phase[up & touching] = PHASE["unloading"]
    lifting = np.asarray(t < l0 + t_lift, dtype=bool) & up
    phase[lifting & ~touching] = PHASE["lift_off"]

    u = np.array([np.sin(tilt) * np.cos(heading), np.sin(tilt) * np.sin(heading), np.cos(tilt)])
    rotation = np.broadcast_to(tool_rotation(float(tilt), float(heading)), (n, 3, 3)).copy()
    flange = position + p["tool.stem_length"] * u
    kin = TipKinematics(t=t, position=position, velocity=velocity, tilt=np.full(n, tilt),
                        tilt_axis_angle=np.full(n, heading), phase=phase)
    info = {"n_strokes": n_strokes, "stroke_length": length, "stroke_spacing": spacing,
            "duration": float(t[-1]),
            "press_depth": float(np.interp(force, grid, depths)), "contact_start": float(
                t[min(first, n - 1)])}
    return MotionPlan(kin=kin, flange_position=flange, rotation=rotation, accel=accel,
                      target_force=np.where(touching, force_t, 0.0), info=info)


def with_plan_motion(p: RegimeParams, base: RegimeParams) -> RegimeParams:
    """Return drawn parameters ``p`` with every ``motion.*`` parameter back at ``base``'s value.

    Under the ``paper`` protocol the trial's materials and sensors vary, the plan does not.
    """
    from dataclasses import replace

    specs = dict(p.specs)
    for key, spec in base.specs.items():
        if key.startswith("motion."):
            specs[key] = spec
    return replace(p, specs=specs)


def shared_plan(base: RegimeParams, plan_seed: int) -> MotionPlan:
    """Return the one plan every trial of a regime repeats under the ``paper`` protocol.

    ``base`` holds the regime's nominal (undrawn) parameters: the motion at its nominal
    values, the press depth planned on nominal materials, the plan's random choices from
    ``plan_seed``, so the flange path is identical in every trial with that seed.
    """
    return plan_trial(base, np.random.default_rng(plan_seed))
