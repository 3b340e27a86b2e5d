"""`tipforce diagnose` writes REPORT.json in the fixed schema, figures, and clear errors."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from app.cli import app, build
from physics.discrepancy.effects import VOCABULARY
from physics.discrepancy.synthetic import Case, simulate


def _csv(tmp_path: Path) -> Path:
    sim = simulate(Case("drift", (("sensor_drift", "linear"),), seed=3), duration=20.0)
    path = tmp_path / "rec.csv"
    sim.frame.drop(columns=["t"]).to_csv(path, index=False)  # no time column: use --rate
    return path


def test_report_schema_and_figures(tmp_path: Path) -> None:
    build()
    out, figs = tmp_path / "r" / "REPORT.json", tmp_path / "figs"
    res = CliRunner().invoke(app, [
        "diagnose", str(_csv(tmp_path)), "--nominal", "lumped:mass,damper,spring,offset",
        "--motion", "x", "--measured", "force", "--rate", "500", "--holdout", "0.3",
        "--out", str(out), "--figures", str(figs)])
    assert res.exit_code == 0, res.output
    rep = json.loads(out.read_text())
    assert list(rep) == ["schema", "nominal", "mismatch", "missing_physics", "fit",
                         "alternatives", "derivatives", "scoring", "model"]
    for step in rep["scoring"]:
        assert step["decided_by"] in ("equation error", "equation error and free run",
                                      "free run", "load-event evidence")
        assert set(step["free_run_holdout_rmse"]) <= set(VOCABULARY)
    assert rep["model"]["nominal"] == "lumped:mass,damper,spring,offset"
    assert [s["effect"] for s in rep["model"]["steps"]] == [
        f["effect"] for f in rep["missing_physics"]]
    assert rep["derivatives"]["method"] in ("savgol", "prefilter")
    for alt in rep["alternatives"]:
        assert {"instead_of", "effect", "cv_gain", "chosen_cv_gain", "experiment"} <= set(alt)
        assert alt["effect"] in VOCABULARY
        assert alt["experiment"]
    assert rep["schema"] == "tipforce.diagnosis/1"
    assert set(rep["nominal"]) == {"kind", "parameters"}
    assert set(rep["mismatch"]) == {"channels", "segments"}
    assert set(rep["mismatch"]["channels"][0]) == {"name", "rmse"}
    seg = rep["mismatch"]["segments"][0]
    assert set(seg) == {"file", "channel", "t_start", "t_end", "phase", "share"}
    for item in rep["missing_physics"]:
        assert set(item) == {"effect", "model", "parameters", "evidence", "confidence",
                             "decided_by"}
        assert item["effect"] in VOCABULARY
        assert 0.0 <= item["confidence"] <= 1.0
    assert rep["missing_physics"][0]["effect"] == "sensor_drift"
    assert set(rep["fit"]) == {"channel", "holdout_rmse_before", "holdout_rmse_after"}
    assert sorted(p.name for p in figs.iterdir()) == [
        "evidence.png", "fit.png", "residual.png", "whiteness.png"]


def test_errors_name_the_problem(tmp_path: Path) -> None:
    build()
    path = _csv(tmp_path)
    runner = CliRunner()
    res = runner.invoke(app, ["diagnose", str(path), "--nominal", "lumped", "--motion", "pos",
                              "--measured", "force", "--rate", "500", "--out",
                              str(tmp_path / "r.json")])
    assert res.exit_code == 2
    assert "'pos' not found" in res.output
    res = runner.invoke(app, ["diagnose", str(path), "--nominal", "lumped:inertia",
                              "--motion", "x", "--measured", "force", "--rate", "500",
                              "--out", str(tmp_path / "r.json")])
    assert res.exit_code == 2
    assert "inertia" in res.output
