"""The series chain: static inverse, contact loss, reductions, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from physics.contact import simulate_contact, static_penetration
from physics.contact.probe import Probe
from physics.params import ParameterError
from tests.physics.contact_support import (
    HISTORY,
    TRANSIENTS,
    press,
    ramp_hold,
    regime,
    times,
)

ALL_CONTACT = (*HISTORY, *TRANSIENTS, "sponge_nonlinear", "stem_bending", "surface_compliance",
               "stick_slip", "load_dependent_friction", "load_distribution")


@pytest.mark.parametrize(("surface", "tool"), [("wood", "standard"), ("steel", "hard"),
                                               ("composite", "soft")])
@pytest.mark.parametrize("tilt_deg", [20.0, 45.0])
def test_static_penetration_inverts_the_quasi_static_chain(surface: str, tool: str,
                                                           tilt_deg: float) -> None:
    p = regime(surface, tool, off=(*TRANSIENTS, "sponge_relaxation", "sponge_stiffening",
                                   "stem_viscoelastic", "surface_viscoelastic"))
    t = times(3.0)
    for target in (2.0, 4.5):
        depth = static_penetration(target, float(np.deg2rad(tilt_deg)), p)
        _, res = press(t, ramp_hold(t, depth, 2.0), p, tilt_deg=tilt_deg)
        assert res.normal[-1] == pytest.approx(target, rel=2e-3)


def test_relaxed_static_penetration_matches_a_long_hold() -> None:
    p = regime(off=(*TRANSIENTS, "sponge_stiffening"), sponge__tau_slow=0.5,
               sponge__tau_fast=0.05)
    depth = static_penetration(3.0, float(np.deg2rad(30.0)), p, relaxed=True)
    t = times(8.0)
    _, res = press(t, ramp_hold(t, depth, 0.5), p)
    assert res.normal[-1] == pytest.approx(3.0, rel=0.01)
    assert depth > static_penetration(3.0, float(np.deg2rad(30.0)), p)


def test_static_penetration_rejects_degrees_and_negative_forces() -> None:
    p = regime()
    with pytest.raises(ValueError, match="radians"):
        static_penetration(3.0, 30.0, p)
    with pytest.raises(ValueError, match="force_n"):
        static_penetration(-1.0, 0.5, p)
    assert static_penetration(0.0, 0.5, p) == 0.0


def test_everything_off_is_a_linear_spring_chain() -> None:
    p = regime(off=ALL_CONTACT)
    t = times(2.0)
    depth = ramp_hold(t, 0.004, 1.0)
    _, res = press(t, depth, p, tilt_deg=30.0)
    # Rigid stem, linear sponge, rigid surface: F = k1·p.
    assert np.allclose(res.normal, p["sponge.k1"] * depth, rtol=1e-7, atol=1e-9)
    assert np.allclose(res.load_distribution, 1.0)


def test_linear_stem_adds_sin2_compliance_in_series() -> None:
    p = regime(off=tuple(e for e in ALL_CONTACT if e != "stem_bending"))
    t = times(2.0)
    depth = ramp_hold(t, 0.004, 1.0)
    tilt = np.deg2rad(35.0)
    _, res = press(t, depth, p, tilt_deg=35.0)
    compliance = 1.0 / p["sponge.k1"] + np.sin(tilt) ** 2 / p["tool.k_lat"]
    assert np.allclose(res.normal, depth / compliance, rtol=1e-7, atol=1e-9)
    assert np.allclose(res.stem_deflection[:, 2], np.sin(tilt) ** 2 / p["tool.k_lat"]
                       * res.normal, rtol=1e-7, atol=1e-12)


def test_no_force_out_of_contact_and_lift_off_releases() -> None:
    p = regime()
    kin = Probe(depth=0.004, slide=2.0).kinematics()
    res = simulate_contact(kin, p, np.random.default_rng(0))
    above = kin.position[:, 2] > 0.002
    assert np.all(res.normal[above] == 0.0)
    assert np.all(res.force[above] == 0.0)
    assert res.normal.max() > 1.0
    assert np.all(res.normal >= 0.0)
    assert res.normal[-1] == 0.0


def test_same_seed_same_result_and_texture_depends_on_seed() -> None:
    p = regime()
    kin = Probe(depth=0.004, slide=3.0).kinematics()
    a = simulate_contact(kin, p, np.random.default_rng(5))
    b = simulate_contact(kin, p, np.random.default_rng(5))
    c = simulate_contact(kin, p, np.random.default_rng(6))
    for name in ("force", "normal", "sponge_compression", "stem_deflection",
                 "surface_deflection", "load_distribution"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert not np.array_equal(a.normal, c.normal)


def test_load_distribution_falls_with_tilt_and_stays_in_range() -> None:
    p = regime(off=TRANSIENTS)
    t = times(2.0)
    etas = []
    for tilt in (20.0, 30.0, 45.0):
        depth = static_penetration(3.0, float(np.deg2rad(tilt)), p)
        _, res = press(t, ramp_hold(t, depth, 1.0), p, tilt_deg=tilt)
        etas.append(res.load_distribution[-1])
    assert etas[0] > etas[1] > etas[2]
    assert min(etas) >= 0.6
    assert max(etas) <= 1.1


def test_unknown_effect_is_reported() -> None:
    with pytest.raises(ParameterError, match="unknown effect"):
        regime(off=("sponge_relaxaton",))


def test_friction_moves_the_load_with_the_stroke_direction() -> None:
    def eta_by_direction(shear: float) -> tuple[float, float]:
        p = regime(off=TRANSIENTS, contact__eta_shear=shear)
        kin = Probe(depth=static_penetration(3.0, 0.5, p), slide=6.0, tilt=0.5,
                    heading=np.pi / 2).kinematics()  # leaning toward +y, strokes along y
        res = simulate_contact(kin, p, np.random.default_rng(0))
        fast = (kin.phase == 4) & (np.abs(kin.velocity[:, 1]) > 0.05)
        toward = fast & (kin.velocity[:, 1] > 0)
        against = fast & (kin.velocity[:, 1] < 0)
        return (float(res.load_distribution[toward].mean()),
                float(res.load_distribution[against].mean()))

    toward, against = eta_by_direction(0.5)
    assert toward < against - 0.05  # dragging toward the lean adds to the tilt's shift
    toward0, against0 = eta_by_direction(0.0)
    assert toward0 == pytest.approx(against0, abs=0.01)
