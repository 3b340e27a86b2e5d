"""`tipforce diagnose apply` recomputes a lumped report's corrected prediction (simulated)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from app.cli import app, build
from physics.discrepancy.api import diagnose_files
from physics.discrepancy.apply import apply_report
from physics.discrepancy.report import to_report
from physics.discrepancy.suite2 import Case2, simulate2
from physics.discrepancy.synthetic import Case, simulate


def _write(frame: pd.DataFrame, path: Path) -> Path:
    frame.to_csv(path, index=False)
    return path


@pytest.mark.parametrize("which", ["friction", "relaxation"])
def test_apply_reproduces_the_fitted_prediction(tmp_path: Path, which: str) -> None:
    if which == "friction":
        frame = simulate(Case("f", (("coulomb_friction", "coulomb"),), seed=4),
                         duration=20.0).frame
        measured, motion, nominal = "force", "x", "lumped:mass,damper,spring,offset"
    else:
        rec = simulate2(Case2("r", "step_train", "motion", "viscoelastic_relaxation", 20.0,
                              300.0, 0.003, "lumped:spring,offset", 2))
        frame, measured, motion, nominal = rec.frame, rec.measured, rec.motion, rec.case.nominal
    path = _write(frame, tmp_path / "rec.csv")
    d = diagnose_files([path], nominal, measured=measured, motion=motion)
    assert d.findings[0].effect != "none"
    report = json.loads(json.dumps(to_report(d)))  # exactly what REPORT.json holds
    pred = apply_report(report, path)
    np.testing.assert_allclose(pred["corrected"], d.final.prediction, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(pred["nominal"], d.selection.nominal.prediction, rtol=1e-6,
                               atol=1e-6)


def test_cli_apply_writes_pred_csv_and_rejects_bad_input(tmp_path: Path) -> None:
    build()
    frame = simulate(Case("d", (("sensor_drift", "linear"),), seed=3), duration=20.0).frame
    path = _write(frame, tmp_path / "rec.csv")
    report, pred = tmp_path / "REPORT.json", tmp_path / "PRED.csv"
    runner = CliRunner()
    res = runner.invoke(app, ["diagnose", str(path), "--nominal", "lumped", "--motion", "x",
                              "--measured", "force", "--out", str(report)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["diagnose", "apply", str(report), str(path), "--out", str(pred)])
    assert res.exit_code == 0, res.output
    out = pd.read_csv(pred)
    assert list(out.columns) == ["t", "force", "nominal", "corrected"]
    err = {c: float(np.sqrt(np.mean((out["force"] - out[c]) ** 2))) for c in ("nominal",
                                                                                "corrected")}
    assert err["corrected"] < 0.8 * err["nominal"], err
    res = runner.invoke(app, ["diagnose", "apply", str(report), "--out", str(pred)])
    assert res.exit_code == 2
    assert "REPORT.json RECORDING" in res.output
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"schema": "tipforce.diagnosis/1"}))
    res = runner.invoke(app, ["diagnose", "apply", str(bad), str(path), "--out", str(pred)])
    assert res.exit_code == 2
    assert "'model'" in res.output
