"""Each contact effect does what it says, and switched off reduces to the simpler physics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from physics.contact import simulate_contact, static_penetration
from physics.contact.probe import Probe
from physics.params import RegimeParams
from tests.physics.contact_support import (
    HISTORY,
    TRANSIENTS,
    loop_area,
    press,
    ramp_hold,
    regime,
    times,
)

TILT = float(np.deg2rad(30.0))


def _hold_ratio(p: RegimeParams, hold_s: float = 20.0) -> float:
    t = times(hold_s)
    _, res = press(t, ramp_hold(t, 0.003, 0.1), p)
    return float(res.normal[-1] / res.normal.max())


def test_sponge_relaxation_decays_under_a_hold_and_off_is_elastic() -> None:
    quiet = (*TRANSIENTS, "sponge_stiffening", "sponge_hysteresis", "stem_bending")
    relaxed = _hold_ratio(regime(off=quiet))
    p = regime(off=quiet)
    expected = 1.0 - p["sponge.relax_fast"] - p["sponge.relax_slow"]
    # 20 s = 5 τ_slow: nearly all of the relaxing fraction is gone.
    assert relaxed == pytest.approx(expected, abs=0.03)
    assert _hold_ratio(regime(off=(*quiet, "sponge_relaxation"))) == pytest.approx(1.0, abs=1e-9)
    # In series with the bending stem the force relaxes less: the stem gives back length.
    chain = _hold_ratio(regime(off=quiet[:-1]))
    assert relaxed < chain < 0.95


def _cycle(p: RegimeParams, period: float, cycles: int = 3) -> tuple[np.ndarray, np.ndarray]:
    t = times(period * cycles)
    depth = 0.002 + 0.0015 * np.sin(2 * np.pi * t / period - np.pi / 2)
    _, res = press(t, depth, p)
    last = t >= period * (cycles - 1)
    return depth[last], res.normal[last]


def test_sponge_hysteresis_loop_is_rate_independent() -> None:
    quiet = (*TRANSIENTS, *[h for h in HISTORY if h != "sponge_hysteresis"])
    p = regime(off=quiet)
    slow = loop_area(*_cycle(p, 10.0))
    fast = loop_area(*_cycle(p, 1.0))
    assert slow > 0.0
    assert fast == pytest.approx(slow, rel=0.01)
    assert abs(loop_area(*_cycle(regime(off=(*quiet, "sponge_hysteresis")), 1.0))) < 1e-9


def test_relaxation_adds_a_rate_dependent_loss() -> None:
    quiet = (*TRANSIENTS, "sponge_stiffening", "sponge_hysteresis")
    p = regime(off=quiet)
    slow, fast = loop_area(*_cycle(p, 10.0)), loop_area(*_cycle(p, 0.5))
    assert slow > 0.0
    assert fast > 0.0
    assert fast != pytest.approx(slow, rel=0.05)


def test_sponge_loop_energy_loss_is_in_the_published_band() -> None:
    p = regime(off=(*TRANSIENTS, "sponge_stiffening", "stem_bending"))
    x, f = _cycle(p, 2.0)
    loading = np.diff(x) > 0
    work_in = float(np.sum((0.5 * (f[1:] + f[:-1]) * np.diff(x))[loading]))
    loss = loop_area(x, f) / work_in
    assert 0.12 <= loss <= 0.40  # physics.md: 15-35 %


def test_sponge_stiffens_as_the_buffer_is_squeezed_out() -> None:
    quiet = (*TRANSIENTS, "sponge_relaxation", "sponge_hysteresis", "stem_bending")
    t = times(30.0)
    depth = 0.003 * (np.sin(2 * np.pi * t / 3.0 - np.pi / 2) + 1.0) / 2.0
    _, on = press(t, depth, regime(off=quiet))
    _, off = press(t, depth, regime(off=(*quiet, "sponge_stiffening")))
    first, last = t < 3.0, t > 27.0
    gain = on.normal[last].max() / on.normal[first].max()
    assert 1.04 < gain < 1.2
    assert off.normal[last].max() == pytest.approx(off.normal[first].max(), rel=1e-6)
    assert on.extras["sponge_buffer"][-1] > 0.5


@pytest.mark.parametrize("depth", [0.004, 0.008])
def test_softer_stem_gives_lower_force_for_the_same_penetration(depth: float) -> None:
    t = times(2.0)
    peaks = []
    for tool in ("hard", "standard", "soft"):
        _, res = press(t, ramp_hold(t, depth, 1.0), regime(tool=tool, off=TRANSIENTS))
        peaks.append(res.normal.max())
    assert peaks[0] > peaks[1] > peaks[2]


def test_softer_stem_lags_more_in_plane_and_tpu_creeps() -> None:
    lags = {}
    for tool in ("hard", "standard", "soft"):
        p = regime(tool=tool, off=TRANSIENTS)
        kin = Probe(depth=static_penetration(3.0, TILT, p), slide=4.0).kinematics()
        res = simulate_contact(kin, p, np.random.default_rng(0))
        sliding = kin.phase == 4
        lags[tool] = float(np.abs(res.stem_deflection[sliding, 1]).mean())
    assert lags["hard"] < lags["standard"] < lags["soft"]
    quiet = (*TRANSIENTS, "sponge_relaxation", "sponge_stiffening", "sponge_hysteresis")
    assert _hold_ratio(regime(tool="soft", off=quiet), 6.0) < 0.99
    assert _hold_ratio(regime(tool="soft", off=(*quiet, "stem_viscoelastic")),
                       6.0) == pytest.approx(1.0, abs=1e-9)


def _drops(surface: str, *, off: tuple[str, ...] = ()) -> int:
    p = regime(surface, off=(*TRANSIENTS, *off))
    kin = Probe(depth=static_penetration(3.0, TILT, p), slide=8.0, speed=0.03).kinematics()
    res = simulate_contact(kin, p, np.random.default_rng(0))
    ft = np.hypot(res.force[:, 0], res.force[:, 1])
    limit = p["friction.mu"] * res.normal
    # A slip: while sliding under load, friction falls by > 5 % of μ·F_N in one sample.
    steady = (np.abs(np.diff(res.normal)) < 0.01) & (kin.phase[1:] == 4) & (res.normal[1:] > 1)
    return int(np.sum((np.diff(ft) < -0.05 * limit[1:]) & steady))


def test_stick_slip_appears_on_steel_only() -> None:
    assert _drops("steel") > 0
    assert _drops("wood") == 0
    assert _drops("composite") == 0
    assert _drops("steel", off=("stick_slip",)) == 0


def test_friction_falls_with_load_only_when_load_dependent() -> None:
    def mu_eff(force: float, off: tuple[str, ...]) -> float:
        p = regime(off=(*TRANSIENTS, *off))
        kin = Probe(depth=static_penetration(force, TILT, p), slide=3.0).kinematics()
        res = simulate_contact(kin, p, np.random.default_rng(0))
        # Steady sliding only: reversals take longer to build friction under more load.
        s = (kin.phase == 4) & (np.abs(kin.velocity[:, 1]) > 0.8 * kin.velocity[:, 1].max())
        return float(np.mean(np.abs(res.force[s, 1]) / res.normal[s]))

    assert mu_eff(1.0, ()) > 1.05 * mu_eff(4.5, ())
    assert mu_eff(1.0, ("load_dependent_friction",)) == pytest.approx(
        mu_eff(4.5, ("load_dependent_friction",)), rel=0.03)


def _texture_rms(surface: str, *, off: tuple[str, ...] = ()) -> float:
    p = regime(surface, off=("impact_transients", *off))
    kin = Probe(depth=static_penetration(3.0, TILT, p), slide=6.0, speed=0.09).kinematics()
    res = simulate_contact(kin, p, np.random.default_rng(1))
    sos = butter(4, [5.0, 30.0], btype="bandpass", fs=300.0, output="sos")
    band = sosfiltfilt(sos, res.normal)
    s = (kin.phase == 4) & (kin.t > kin.t[kin.phase == 4][0] + 0.5)
    return float(np.sqrt(np.mean(band[s] ** 2)))


def test_wood_grain_texture_is_in_the_published_band() -> None:
    wood = _texture_rms("wood")
    assert 0.04 <= wood <= 0.25  # physics.md: 0.05-0.2 N rms, 5-30 Hz
    assert _texture_rms("steel") < 0.3 * wood
    assert _texture_rms("wood", off=("surface_texture",)) < 0.2 * wood


def _impact_peak(surface: str, *, off: tuple[str, ...] = ()) -> float:
    p = regime(surface, off=("surface_texture", *off))
    kin = Probe(depth=static_penetration(3.0, TILT, p), slide=0.5).kinematics()
    res = simulate_contact(kin, p, np.random.default_rng(0))
    return float(res.extras["impact_force"].max())


def test_impact_transients_are_sharpest_on_steel() -> None:
    steel, wood, composite = (_impact_peak(s) for s in ("steel", "wood", "composite"))
    assert steel > 2.0 * wood > 0.0
    assert wood > composite > 0.0
    assert _impact_peak("steel", off=("impact_transients",)) == 0.0


def test_composite_adds_compliance_and_its_own_loss() -> None:
    t = times(2.0)
    _, comp = press(t, ramp_hold(t, 0.006, 1.0), regime("composite", off=TRANSIENTS))
    _, wood = press(t, ramp_hold(t, 0.006, 1.0), regime("wood", off=TRANSIENTS))
    assert comp.surface_deflection.max() > 0.0
    assert np.all(wood.surface_deflection == 0.0)
    assert comp.normal.max() < wood.normal.max()
    quiet = (*TRANSIENTS, "sponge_relaxation", "sponge_hysteresis", "sponge_stiffening",
             "stem_bending")
    loss_on = loop_area(*_cycle(regime("composite", off=quiet), 2.0))
    loss_off = loop_area(*_cycle(regime("composite", off=(*quiet, "surface_viscoelastic")), 2.0))
    assert loss_on > 0.0
    assert abs(loss_off) < 1e-9
    rigid = regime("composite", off=(*quiet, "surface_compliance"))
    _, res = press(t, ramp_hold(t, 0.006, 1.0), rigid)
    assert np.all(res.surface_deflection == 0.0)


def _loss(x: np.ndarray, f: np.ndarray) -> float:
    """Return the loop's energy loss as a fraction of the loading work."""
    loading = np.diff(x) > 0
    work_in = float(np.sum((0.5 * (f[1:] + f[:-1]) * np.diff(x))[loading]))
    return loop_area(x, f) / work_in


def _element_loop(surface: str, tool: str, period: float, scale: float,
                  off: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = times(3 * period)
    depth = scale * (0.004 + 0.003 * np.sin(2 * np.pi * t / period - np.pi / 2))
    _, res = press(t, depth, regime(surface, tool, off=(*TRANSIENTS, *off)))
    last = t >= 2 * period
    return res.surface_deflection[last], res.stem_deflection[last, 2], res.normal[last]


def test_composite_and_tpu_loop_losses_are_in_the_published_bands() -> None:
    x_surface, _, f = _element_loop("composite", "standard", 2.0, 1.0, ("sponge_stiffening",))
    assert 0.30 <= _loss(x_surface, f) <= 0.60  # physics.md: 30-60 % hysteresis
    sponge_quiet = ("sponge_stiffening", "sponge_relaxation", "sponge_hysteresis")
    _, x_stem, f = _element_loop("wood", "soft", 6.0, 4.0, sponge_quiet)
    assert 0.10 <= _loss(x_stem, f) <= 0.25  # physics.md: TPU 10-20 % loss
    _, x_stem, f = _element_loop("wood", "hard", 6.0, 1.0, sponge_quiet)
    assert abs(_loss(x_stem, f)) < 1e-6  # PP: elastic
