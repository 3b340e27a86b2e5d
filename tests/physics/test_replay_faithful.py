"""A replay of a trial the simulator wrote gives the trial back, in all nine regimes.

The swab diagnosis compares a recording with ``tipforce simulate --replay``; if the replay
could not reproduce the simulator's own trials, every recording would inherit the replay
error as a spurious "effect" (issue #13: 23 ADC on a wood × standard null trial). Per
regime a short trial goes through the trial file format (Parquet; CSV for one regime),
then is replayed from its metadata alone (surface, tool, parameters, switches, seed):

* faithful replay (the recorded seed, noise on): RMS ≤ 5 % of the sensor noise level;
* nominal replay as ``--nominal swab`` runs it (sensor noise switched off): RMS ≤ 1.5 ×
  the noise level with both signals quantised, i.e. what is left is the sensor noise;
* another noise seed brings texture, drift and noise back in: far above the noise level
  (the comparison is sensitive).

The noise level of a channel is √(σ² + q²/12): the rms readout noise σ (F/T: HEX-E level ×
the trial's vibration factor; FSR: ``fsr.noise``) with the quantisation step q.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from physics.trial import LABEL, SURFACES, TOOLS, WRENCH, Trial, read_trial, write_trial

SHORT = {"motion.duration": 5.0}  # ~7 s with approach and lift-off
CHANNELS = (*WRENCH, LABEL)
REGIMES = [(s, t) for s in SURFACES for t in TOOLS]


def noise_level(trial: Trial, roundings: int = 1) -> dict[str, float]:
    """Return the sensor noise level per channel of a simulated trial, from its parameters.

    ``roundings`` = 2 for a noise-free replay against the recording: both are quantised.
    """
    p = trial.meta["params"]
    vib = p["ft.vibration"]
    sigma = {"fx": p["ft.noise_fxy"] * vib, "fy": p["ft.noise_fxy"] * vib,
             "fz": p["ft.noise_fz"] * vib, "mx": p["ft.noise_torque"] * vib,
             "my": p["ft.noise_torque"] * vib, "mz": p["ft.noise_torque"] * vib,
             LABEL: p["fsr.noise"]}
    step = {**dict.fromkeys(("fx", "fy", "fz"), p["ft.resolution_force"]),
            **dict.fromkeys(("mx", "my", "mz"), p["ft.resolution_torque"]), LABEL: 1.0}
    return {c: float(np.hypot(sigma[c], step[c] * np.sqrt(roundings / 12.0)))
            for c in CHANNELS}


def channel_rms(a: Trial, b: Trial) -> dict[str, float]:
    """Return the RMS difference of every compared channel."""
    return {c: float(np.sqrt(np.mean((a.frame[c].to_numpy() - b.frame[c].to_numpy()) ** 2)))
            for c in CHANNELS}


def _table(rms: dict[str, float], level: dict[str, float]) -> str:
    return ", ".join(f"{c} {rms[c]:.3g} vs {level[c]:.3g}" for c in CHANNELS)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Trial]:
    from physics.simulate import simulate_trial

    out = tmp_path_factory.mktemp("trials")
    trials = {}
    for i, (surface, tool) in enumerate(REGIMES):
        fmt = "csv" if (surface, tool) == ("composite", "hard") else "parquet"
        trial = simulate_trial(surface, tool, seed=40 + i, overrides=SHORT)
        trials[surface, tool] = read_trial(write_trial(trial, out / f"{surface}__{tool}.{fmt}"))
    return trials


@pytest.mark.parametrize(("surface", "tool"), REGIMES)
def test_replay_gives_the_written_trial_back(written: dict[tuple[str, str], Trial],
                                             surface: str, tool: str) -> None:
    from physics.params import parse_effects
    from physics.replay import replay_trial

    trial = written[surface, tool]
    level = noise_level(trial)
    faithful = channel_rms(trial, replay_trial(trial))
    assert all(faithful[c] <= 0.05 * level[c] for c in CHANNELS), \
        f"{surface}×{tool} faithful replay RMS vs noise level: {_table(faithful, level)}"
    quiet = replay_trial(trial, effects=parse_effects("-fsr_noise,-ft_noise"))
    nominal, level2 = channel_rms(trial, quiet), noise_level(trial, roundings=2)
    assert all(nominal[c] <= 1.5 * level2[c] for c in CHANNELS), \
        f"{surface}×{tool} noise-free replay RMS vs noise level: {_table(nominal, level2)}"


def test_another_seed_is_far_from_the_trial(written: dict[tuple[str, str], Trial]) -> None:
    from physics.replay import replay_trial

    trial = written["wood", "standard"]
    level = noise_level(trial)
    other = channel_rms(trial, replay_trial(trial, seed=12345))
    # Wood grain and the F/T zero drift are drawn from the seed: they come back wrong.
    assert other[LABEL] > 3.0 * level[LABEL], _table(other, level)
    assert other["fz"] > 1.5 * level["fz"], _table(other, level)


def test_cli_replay_of_a_written_trial(tmp_path: Path) -> None:
    from physics.cli import register

    app = typer.Typer()
    register(app)
    data = tmp_path / "data"
    result = CliRunner().invoke(app, ["simulate", "--out", str(data), "--surface", "wood",
                                      "--tool", "standard", "--trials", "1", "--set",
                                      "motion.duration=5", "--workers", "1"])
    assert result.exit_code == 0, result.output
    src = next((data / "wood__standard").glob("trial_*.parquet"))
    dst = tmp_path / "replayed.parquet"
    result = CliRunner().invoke(app, ["simulate", "--replay", str(src), "--out", str(dst)])
    assert result.exit_code == 0, result.output
    trial, again = read_trial(src), read_trial(dst)
    level = noise_level(trial)
    rms = channel_rms(trial, again)
    assert all(rms[c] <= 0.05 * level[c] for c in CHANNELS), _table(rms, level)
    assert again.meta["replay_seed"] == trial.meta["seed"]


def test_replay_takes_the_recorded_switches_and_values() -> None:
    from physics.replay import replay_trial
    from physics.simulate import simulate_trial

    trial = simulate_trial("steel", "soft", seed=7, overrides={**SHORT, "fsr.lag": 0.05},
                           effects={"fsr_hysteresis": False, "tracking_error": False})
    again = replay_trial(trial)
    assert again.meta["effects"]["fsr_hysteresis"] is False
    assert again.meta["params"]["fsr.lag"] == 0.05
    level = noise_level(trial)
    rms = channel_rms(trial, again)
    assert all(rms[c] <= 0.05 * level[c] for c in CHANNELS), _table(rms, level)
    # Switching the recorded effect back on is what a patch does: the trial moves away.
    on = channel_rms(trial, replay_trial(trial, effects={"fsr_hysteresis": True}))
    assert on[LABEL] > 3.0 * level[LABEL], _table(on, level)
