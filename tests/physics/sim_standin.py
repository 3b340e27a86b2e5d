"""A tiny stand-in for the contact chain and sensors, used only until the real ones exist.

``install(monkeypatch)`` registers fake ``physics.contact``, ``physics.sensors`` and
``physics.calibration`` modules (linear sponge, Coulomb friction, ideal sensors) and the
``tool.*`` parameters, but only for the pieces the working tree does not provide yet.
"""

from __future__ import annotations

import importlib
import sys
import types
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from physics.interfaces import ContactResult, TipKinematics
from physics.params import ParamSpec, RegimeParams

K_STANDIN = 1000.0  # N/m
TOOL = {"tool.mass": 0.05, "tool.stem_length": 0.15, "tool.com_z": 0.07}


def _contact(kin: TipKinematics, params: RegimeParams, rng: np.random.Generator) -> ContactResult:
    n = kin.t.size
    fn = K_STANDIN * kin.penetration
    v = kin.velocity[:, :2]
    speed = np.linalg.norm(v, axis=1)
    fric = -0.5 * fn[:, None] * v / np.maximum(speed, 1e-3)[:, None]
    force = np.column_stack([fric, fn])
    return ContactResult(force=force, normal=fn, sponge_compression=kin.penetration.copy(),
                         stem_deflection=np.zeros((n, 3)), surface_deflection=np.zeros(n),
                         load_distribution=np.ones(n))


def _static_penetration(force_n: float, tilt: float, params: RegimeParams) -> float:
    return force_n / K_STANDIN


def _lever(kin: TipKinematics, rotation: np.ndarray, params: RegimeParams) -> np.ndarray:
    return rotation[:, :, 2] * params["tool.stem_length"]  # flange → tip, in S


def _true_wrench(kin: TipKinematics, contact: ContactResult, rotation: np.ndarray,
                 params: RegimeParams) -> np.ndarray:
    f = contact.force
    return np.column_stack([f, np.cross(_lever(kin, rotation, params), f)])


def _wrist_ft(*, kin: TipKinematics, contact: ContactResult, rotation: np.ndarray,
              accel: np.ndarray, params: RegimeParams, rng: np.random.Generator) -> np.ndarray:
    w = _true_wrench(kin, contact, rotation, params)
    w[:, 2] -= params["tool.mass"] * 9.81
    rt = rotation.transpose(0, 2, 1)
    out = np.column_stack([np.einsum("nij,nj->ni", rt, w[:, :3]),
                           np.einsum("nij,nj->ni", rt, w[:, 3:])])
    return out + rng.normal(0, 0.05, size=out.shape)


def _fsr(*, t: np.ndarray, contact: ContactResult, params: RegimeParams,
         rng: np.random.Generator) -> np.ndarray:
    return np.round(np.clip(120.0 * contact.normal, 0, 1023))


class _Calibration:
    def __init__(self) -> None:
        self.coeffs = [0.0, 0.0, 0.0, 0.0, 1 / 120.0, 0.0]
        self.rmse_n = 0.0

    def to_newton(self, adc: np.ndarray) -> np.ndarray:
        return np.polyval(self.coeffs, adc)

    def to_dict(self) -> dict[str, Any]:
        return {"coeffs": self.coeffs, "rmse_n": self.rmse_n}


def _missing(name: str, attr: str) -> bool:
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError:
        return True
    return not hasattr(module, attr)


def install(monkeypatch: pytest.MonkeyPatch) -> None:
    """Register the stand-ins for whatever the real simulator lacks."""
    if _missing("physics.contact", "simulate_contact"):
        mod = types.ModuleType("physics.contact")
        mod.simulate_contact = _contact  # type: ignore[attr-defined]
        mod.static_penetration = _static_penetration  # type: ignore[attr-defined]
        monkeypatch.setitem(sys.modules, "physics.contact", mod)
    if _missing("physics.sensors", "wrist_ft"):
        mod = types.ModuleType("physics.sensors")
        mod.true_tip_wrench_at_flange = _true_wrench  # type: ignore[attr-defined]
        mod.wrist_ft = _wrist_ft  # type: ignore[attr-defined]
        mod.fsr_adc = _fsr  # type: ignore[attr-defined]
        monkeypatch.setitem(sys.modules, "physics.sensors", mod)
        import physics
        monkeypatch.setattr(physics, "sensors", mod, raising=False)
    if _missing("physics.calibration", "fit_calibration"):
        mod = types.ModuleType("physics.calibration")
        mod.fit_calibration = lambda params, rng: _Calibration()  # type: ignore[attr-defined]
        monkeypatch.setitem(sys.modules, "physics.calibration", mod)
    import physics.params as params_mod

    real = params_mod.load_regime

    def load_regime(surface: str, tool: str, **kw: Any) -> RegimeParams:
        base = real(surface, tool, **kw)
        extra = {k: ParamSpec(value=v) for k, v in TOOL.items() if k not in base.specs}
        return replace(base, specs={**base.specs, **extra}) if extra else base

    for target in ("physics.params", "physics.simulate", "physics.replay", "physics.report",
                   "physics.benchmark"):
        if target in sys.modules and hasattr(sys.modules[target], "load_regime"):
            monkeypatch.setattr(sys.modules[target], "load_regime", load_regime)
