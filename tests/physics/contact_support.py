"""Builders shared by the contact, sensor and calibration tests."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from physics.contact import simulate_contact
from physics.contact.probe import depth_profile
from physics.interfaces import ContactResult, TipKinematics
from physics.params import RegimeParams, load_regime
from physics.trial import SAMPLE_RATE_HZ

#: Effects that add texture or transients on top of the quasi-static chain.
TRANSIENTS = ("surface_texture", "impact_transients")
#: Every history effect of the sponge and stem.
HISTORY = ("sponge_relaxation", "sponge_hysteresis", "sponge_stiffening", "stem_viscoelastic",
           "surface_viscoelastic")


def regime(surface: str = "wood", tool: str = "standard", *, off: Iterable[str] = (),
           **overrides: float) -> RegimeParams:
    """Return undrawn regime parameters with the named effects switched off."""
    sets = {k.replace("__", "."): v for k, v in overrides.items()}
    return load_regime(surface, tool, overrides=sets, effects={name: False for name in off})


def times(seconds: float) -> np.ndarray:
    """Return a 300 Hz time axis of the given length."""
    return np.arange(round(seconds * SAMPLE_RATE_HZ) + 1) / SAMPLE_RATE_HZ


def press(t: np.ndarray, depth: np.ndarray, p: RegimeParams, *, tilt_deg: float = 30.0,
          seed: int = 0) -> tuple[TipKinematics, ContactResult]:
    """Run a stationary press following ``depth`` (m) and return its kinematics and result."""
    kin = depth_profile(t, depth, tilt=float(np.deg2rad(tilt_deg)))
    return kin, simulate_contact(kin, p, np.random.default_rng(seed))


def ramp_hold(t: np.ndarray, depth: float, ramp_s: float) -> np.ndarray:
    """Return a depth profile that ramps to ``depth`` over ``ramp_s`` and holds."""
    return np.asarray(depth * np.clip(t / ramp_s, 0.0, 1.0))


def loop_area(x: np.ndarray, f: np.ndarray) -> float:
    """Return the area enclosed by a force–displacement path (∮ F dx, > 0 for a lossy loop)."""
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(x)))
