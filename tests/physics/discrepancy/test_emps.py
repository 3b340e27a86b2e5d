"""Real recordings: the EMPS drive's missing Coulomb friction is named, fitted and removes error."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from app.cli import app, build

# The shared data lives beside the repository (…/main/../shared), in CI as on a workstation.
EMPS = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real" / "emps"
FC, FV = 20.39, 203.5

pytestmark = pytest.mark.skipif(
    not (EMPS / "estimation.csv").exists(),
    reason=f"EMPS recordings not found at {EMPS} (the shared data folder beside the repo)")


def _check(report: dict[str, object]) -> None:
    found = report["missing_physics"]
    assert isinstance(found, list)
    top = found[0]
    assert top["effect"] == "coulomb_friction", found
    params = top["parameters"]
    assert abs(params["Fc"] - FC) <= 0.15 * FC, params
    assert abs(params["Fv"] - FV) <= 0.15 * FV, params
    fit = report["fit"]
    assert isinstance(fit, dict)
    assert fit["holdout_rmse_after"] <= 0.5 * fit["holdout_rmse_before"], fit


@pytest.mark.parametrize("files", [("estimation.csv",), ("estimation.csv", "validation.csv")])
def test_emps_names_coulomb_friction_with_published_values(tmp_path: Path,
                                                           files: tuple[str, ...]) -> None:
    build()
    out = tmp_path / "REPORT.json"
    args = ["diagnose", *(str(EMPS / f) for f in files), "--nominal",
            "lumped:mass,damper,offset", "--motion", "qm_m", "--measured", "force_N",
            "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    report = json.loads(out.read_text())
    assert report["schema"] == "tipforce.diagnosis/1"
    _check(report)
