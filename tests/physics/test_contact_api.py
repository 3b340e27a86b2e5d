"""The contracted API of the contact chain, sensors and calibration, and its robustness."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from physics import calibration, contact, sensors
from physics.contact import simulate_contact, static_penetration
from physics.contact.probe import depth_profile
from physics.interfaces import ContactResult
from tests.physics.contact_support import regime, times


def _params(fn: object) -> list[tuple[str, str]]:
    sig = inspect.signature(fn)  # type: ignore[arg-type]
    return [(name, p.kind.name) for name, p in sig.parameters.items()
            if p.default is inspect.Parameter.empty]


def test_signatures_match_the_contract() -> None:
    pos = "POSITIONAL_OR_KEYWORD"
    kw = "KEYWORD_ONLY"
    assert _params(contact.simulate_contact) == [("kin", pos), ("params", pos), ("rng", pos)]
    assert _params(contact.static_penetration) == [("force_n", pos), ("tilt", pos),
                                                   ("params", pos)]
    assert _params(sensors.wrist_ft) == [("kin", kw), ("contact", kw), ("rotation", kw),
                                         ("accel", kw), ("params", kw), ("rng", kw)]
    assert _params(sensors.true_tip_wrench_at_flange) == [
        ("kin", pos), ("contact", pos), ("rotation", pos), ("params", pos)]
    assert _params(sensors.fsr_adc) == [("t", kw), ("contact", kw), ("params", kw), ("rng", kw)]
    assert _params(calibration.fit_calibration) == [("params", pos), ("rng", pos)]


@pytest.mark.parametrize("tool", ["standard", "hard", "soft"])
def test_tool_parameters_are_named_as_contracted(tool: str) -> None:
    p = regime(tool=tool)
    assert 0.03 < p["tool.mass"] < 0.3
    assert 0.05 < p["tool.stem_length"] < 0.3
    assert 0.0 < p["tool.com_z"] < p["tool.stem_length"]


def test_static_penetration_grows_with_force_and_tilt() -> None:
    p = regime()
    forces = np.linspace(0.5, 5.0, 10)
    depths = [static_penetration(float(f), 0.5, p) for f in forces]
    assert np.all(np.diff(depths) > 0)
    assert static_penetration(3.0, 0.7, p) > static_penetration(3.0, 0.35, p)
    assert static_penetration(3.0, 0.5, regime("composite")) > static_penetration(3.0, 0.5, p)


@settings(max_examples=15, deadline=None)
@given(knots=st.lists(st.floats(-0.004, 0.012), min_size=3, max_size=8),
       surface=st.sampled_from(["wood", "steel", "composite"]),
       tool=st.sampled_from(["standard", "hard", "soft"]),
       tilt=st.floats(0.0, 50.0))
def test_any_depth_history_gives_finite_non_negative_forces(knots: list[float], surface: str,
                                                            tool: str, tilt: float) -> None:
    t = times(3.0)
    depth = np.interp(t, np.linspace(0.0, 3.0, len(knots)), knots)
    kin = depth_profile(t, depth, tilt=float(np.deg2rad(tilt)))
    res = simulate_contact(kin, regime(surface, tool), np.random.default_rng(0))
    assert isinstance(res, ContactResult)
    for name in ("force", "normal", "sponge_compression", "stem_deflection",
                 "surface_deflection", "load_distribution"):
        assert np.all(np.isfinite(getattr(res, name))), name
    assert np.all(res.normal >= 0.0)
    assert np.all(res.sponge_compression >= 0.0)
    assert np.all(res.normal[depth < -0.001] == 0.0)  # above the texture: no contact
    adc = sensors.fsr_adc(t=t, contact=res, params=regime(surface, tool),
                          rng=np.random.default_rng(0))
    assert np.all((adc >= 0) & (adc <= 1023))
