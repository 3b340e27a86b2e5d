"""Swab suite (simulated): no false alarm on null cases, a concealed effect named and patched.

The recordings are trials ``tipforce simulate`` wrote (short ones here, to keep CI fast);
bench/diagnose_suite.py --swab-only runs every case at full length into
docs/results/discrepancy.md.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from physics.discrepancy.swab_suite import SWAB_CASES, SwabCase, run_swab_case

SHORT_S = 6.0  # motion.duration of the test trials (the suite's are 10–20 s)
NULLS = [c for c in SWAB_CASES if c.null]


@pytest.mark.parametrize("case", NULLS, ids=[c.name for c in NULLS])
def test_null_cases_never_false_alarm(case: SwabCase) -> None:
    o = run_swab_case(case, duration=SHORT_S)
    assert o.outcome.ranked == ["none"], f"{case.name}: ranked {o.outcome.ranked}"
    assert not o.patch["effects"], o.patch
    assert not o.patch["set"], o.patch
    # Nothing concealed: what is left is the sensor noise (FSR 0.3–1.5 ADC rms + the ADC
    # step; F/T 0.5 N steps).
    assert o.outcome.before < (2.0 if case.measured == "fsr" else 1.0)


def test_concealed_lag_is_named_and_the_patch_puts_it_back() -> None:
    case = next(c for c in SWAB_CASES if c.conceal == "-fsr_lag")
    o = run_swab_case(case, duration=SHORT_S)
    assert o.outcome.ranked[0] == "sensor_lag", o.outcome.ranked
    assert o.outcome.after < 0.8 * o.outcome.before
    assert o.patch["effects"] == {"fsr_lag": True}
    assert o.patch_after < 0.5 * o.patch_before


def _app() -> typer.Typer:
    from physics.cli import register
    from physics.discrepancy.cli import register as register_diagnose

    app = typer.Typer()
    register(app)
    register_diagnose(app)
    return app


def _fsr_rmse(a: Path, b: Path) -> float:
    from physics.trial import read_trial

    x, y = read_trial(a).frame["fsr"].to_numpy(), read_trial(b).frame["fsr"].to_numpy()
    return float(np.sqrt(np.mean((x - y) ** 2)))


def test_patch_round_trip_through_the_command_line(tmp_path: Path) -> None:
    """simulate → diagnose --nominal swab (relaxation concealed) → simulate --replay --patch."""
    app, run = _app(), CliRunner()
    data = tmp_path / "data"
    res = run.invoke(app, ["simulate", "--out", str(data), "--surface", "wood", "--tool",
                           "standard", "--trials", "2", "--set", f"motion.duration={SHORT_S}",
                           "--workers", "1"])
    assert res.exit_code == 0, res.output
    files = sorted((data / "wood__standard").glob("trial_*.parquet"))
    report = tmp_path / "REPORT.json"
    res = run.invoke(app, ["diagnose", *map(str, files), "--nominal", "swab", "--effects",
                           "-sponge_relaxation", "--out", str(report)])
    assert res.exit_code == 0, res.output
    assert "simulator patch" in res.output
    patch = json.loads(report.read_text())["simulator_patch"]
    assert patch["effects"] == {"sponge_relaxation": True}
    assert patch["nominal"]["effects"] == {"sponge_relaxation": False}
    assert patch["holdout_rmse_after"] < 0.5 * patch["holdout_rmse_before"]

    plain, patched = tmp_path / "plain.parquet", tmp_path / "patched.parquet"
    res = run.invoke(app, ["simulate", "--replay", str(files[0]), "--effects",
                           "-sponge_relaxation", "--out", str(plain)])
    assert res.exit_code == 0, res.output
    res = run.invoke(app, ["simulate", "--replay", str(files[0]), "--patch", str(report),
                           "--out", str(patched)])
    assert res.exit_code == 0, res.output
    assert "+sponge_relaxation" in res.output
    before, after = _fsr_rmse(files[0], plain), _fsr_rmse(files[0], patched)
    assert after < 0.2 * before, (before, after)


def test_patch_errors_name_the_problem(tmp_path: Path) -> None:
    from physics.replay import PatchError, parse_patch, read_patch

    bad = tmp_path / "lumped.json"
    bad.write_text(json.dumps({"schema": "tipforce.diagnosis/1", "fit": {}}))
    with pytest.raises(PatchError, match="no simulator patch"):
        read_patch(bad)
    with pytest.raises(PatchError, match=r"effects\.fsr_lag must be true or false"):
        parse_patch({"schema": "tipforce.simulator_patch/1", "effects": {"fsr_lag": "yes"}})
    res = CliRunner().invoke(_app(), ["simulate", "--patch", str(bad), "--out", "x.parquet"])
    assert res.exit_code == 2
    assert "only goes with --replay" in res.output
