"""The wrist F/T sensor and the true tip wrench at the flange."""

from __future__ import annotations

import numpy as np
import pytest

from physics.contact import simulate_contact, static_penetration
from physics.contact.probe import Probe
from physics.interfaces import ContactResult, TipKinematics
from physics.params import RegimeParams
from physics.sensors import true_tip_wrench_at_flange, wrist_ft
from tests.physics.contact_support import regime

FT_EFFECTS = ("ft_noise", "ft_drift", "ft_lowpass", "ft_quantisation", "tool_gravity_inertia",
              "stem_dynamics")


def _rotation(tilt: float, heading: float, n: int) -> np.ndarray:
    """Flange axes in S for a tool leaning toward heading: z_F = −u (flange → tip)."""
    u = np.array([np.sin(tilt) * np.cos(heading), np.sin(tilt) * np.sin(heading), np.cos(tilt)])
    z = -u
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.broadcast_to(np.column_stack([x, y, z]), (n, 3, 3)).copy()


def _trial(p: RegimeParams, seed: int = 0) -> tuple[TipKinematics, ContactResult, np.ndarray]:
    kin = Probe(depth=static_penetration(3.0, float(np.deg2rad(30.0)), p), slide=3.0,
                heading=0.4).kinematics()
    res = simulate_contact(kin, p, np.random.default_rng(seed))
    return kin, res, _rotation(float(np.deg2rad(30.0)), 0.4, kin.t.size)


def _read(p: RegimeParams, kin: TipKinematics, res: ContactResult, rot: np.ndarray,
          accel: np.ndarray | None = None, seed: int = 0) -> np.ndarray:
    acc = np.zeros((kin.t.size, 3)) if accel is None else accel
    return wrist_ft(kin=kin, contact=res, rotation=rot, accel=acc, params=p,
                    rng=np.random.default_rng(seed))


def test_true_wrench_is_the_tip_force_moved_to_the_flange() -> None:
    p = regime(off=("stem_dynamics",))
    kin, res, rot = _trial(p)
    w = true_tip_wrench_at_flange(kin, res, rot, p)
    assert w.shape == (kin.t.size, 6)
    assert np.array_equal(w[:, :3], res.force)
    lever = rot[:, :, 2] * p["tool.stem_length"] + res.stem_deflection
    assert np.allclose(w[:, 3:], np.cross(lever, res.force))
    # Pressing down at the tip of a tilted tool: the moment is across the lean plane.
    loaded = res.normal > 1.0
    assert np.abs(w[loaded, 3:]).max() > 0.05


def test_ideal_sensor_reads_the_wrench_in_its_own_frame() -> None:
    p = regime(off=FT_EFFECTS)
    kin, res, rot = _trial(p)
    ft = _read(p, kin, res, rot)
    w = true_tip_wrench_at_flange(kin, res, rot, p)
    assert np.allclose(ft[:, :3], np.einsum("nji,nj->ni", rot, w[:, :3]))
    assert np.allclose(ft[:, 3:], np.einsum("nji,nj->ni", rot, w[:, 3:]))
    # The tool axis carries most of a normal press: |fz| ≈ F_N·cos(tilt).
    i = int(np.argmax(res.normal))
    assert ft[i, 2] == pytest.approx(np.dot(rot[i, :, 2], res.force[i]))
    assert abs(ft[i, 2]) > 0.8 * res.normal[i] * np.cos(np.deg2rad(30.0))


def test_tool_weight_and_inertia_show_in_free_air() -> None:
    p = regime(off=[e for e in FT_EFFECTS if e != "tool_gravity_inertia"])
    kin, res, rot = _trial(p)
    free = res.normal == 0.0
    accel = np.zeros((kin.t.size, 3))
    accel[:, 2] = 2.0  # accelerating upward makes the tool feel heavier
    ft = _read(p, kin, res, rot, accel)
    m, g = p["tool.mass"], p["ft.gravity"]
    expected = np.einsum("nji,nj->ni", rot, np.tile([0.0, 0.0, -m * (g + 2.0)],
                                                    (kin.t.size, 1)))
    assert np.allclose(ft[free, :3], expected[free])
    lever = rot[:, :, 2] * p["tool.com_z"]
    moment = np.cross(lever, np.tile([0.0, 0.0, -m * (g + 2.0)], (kin.t.size, 1)))
    assert np.allclose(ft[free, 3:], np.einsum("nji,nj->ni", rot, moment)[free])


def test_quantisation_steps_are_half_a_newton_and_25_mNm() -> None:
    p = regime()
    kin, res, rot = _trial(p)
    ft = _read(p, kin, res, rot)
    assert np.allclose(ft[:, :3] / 0.5, np.round(ft[:, :3] / 0.5), atol=1e-9)
    assert np.allclose(ft[:, 3:] / 0.025, np.round(ft[:, 3:] / 0.025), atol=1e-9)
    steps = np.unique(np.round(np.abs(np.diff(ft[:, 2])), 9))
    assert steps[steps > 0].min() == pytest.approx(0.5)


def test_noise_level_after_the_low_pass_matches_the_spec() -> None:
    p = regime(off=("ft_drift", "ft_quantisation", "tool_gravity_inertia"), ft__vibration=1.0)
    kin, res, rot = _trial(p)
    clean = _read(regime(off=[e for e in FT_EFFECTS if e != "ft_lowpass"]), kin, res, rot)
    filtered = (_read(p, kin, res, rot) - clean)[300:]
    assert filtered[:, 2].std() == pytest.approx(0.15, rel=0.2)
    assert filtered[:, 0].std() == pytest.approx(0.035, rel=0.2)
    # The 15 Hz low-pass leaves little power above 50 Hz.
    spec = np.abs(np.fft.rfft(filtered[:, 2])) ** 2
    freq = np.fft.rfftfreq(filtered.shape[0], 1 / 300.0)
    assert spec[freq > 50].sum() < 0.05 * spec.sum()


def test_drift_is_a_slow_offset_within_its_range() -> None:
    p = regime(off=("ft_noise", "ft_quantisation", "tool_gravity_inertia", "ft_lowpass"))
    kin, res, rot = _trial(p)
    ideal = _read(regime(off=FT_EFFECTS), kin, res, rot)
    offsets = []
    for seed in range(8):
        d = _read(p, kin, res, rot, seed=seed) - ideal
        offsets.append(d[0, :3])
        # Over a ~7 s trial a minutes-long drift moves less than its rms.
        assert np.abs(d[-1, :3] - d[0, :3]).max() < p["ft.drift"]
    rms = float(np.sqrt(np.mean(np.square(offsets))))
    assert 0.4 * p["ft.drift"] < rms < 2.0 * p["ft.drift"]


def test_wrist_ft_is_deterministic_and_checks_shapes() -> None:
    p = regime()
    kin, res, rot = _trial(p)
    assert np.array_equal(_read(p, kin, res, rot, seed=3), _read(p, kin, res, rot, seed=3))
    with pytest.raises(ValueError, match="rotation"):
        _read(p, kin, res, rot[:-1])


def _friction_gain(tool: str, hz: float, off: tuple[str, ...] = ()) -> float:
    """Return the amplitude ratio flange / tip of an in-plane friction tone."""
    p = regime(tool=tool, off=off)
    t = np.arange(3000) / 300.0
    n = t.size
    fx = 0.2 * np.sin(2 * np.pi * hz * t)
    res = ContactResult(force=np.column_stack([fx, np.zeros(n), np.full(n, 3.0)]),
                        normal=np.full(n, 3.0), sponge_compression=np.zeros(n),
                        stem_deflection=np.zeros((n, 3)), surface_deflection=np.zeros(n),
                        load_distribution=np.ones(n))
    kin = TipKinematics(t=t, position=np.zeros((n, 3)), velocity=np.zeros((n, 3)),
                        tilt=np.full(n, 0.5), tilt_axis_angle=np.zeros(n),
                        phase=np.zeros(n, dtype=np.int8))
    w = true_tip_wrench_at_flange(kin, res, _rotation(0.5, 0.0, n), p)
    return float(np.std(w[1000:, 0]) / np.std(fx[1000:]))


def test_softer_stems_low_pass_the_in_plane_force() -> None:
    soft, standard, hard = (_friction_gain(tool, 25.0) for tool in ("soft", "standard", "hard"))
    assert soft < 0.8
    assert soft < standard
    assert soft < hard
    assert _friction_gain("hard", 2.0) == pytest.approx(1.0, abs=0.05)
    assert _friction_gain("soft", 25.0, off=("stem_dynamics",)) == pytest.approx(1.0)
