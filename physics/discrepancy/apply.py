"""`tipforce diagnose apply`: the corrected prediction of a lumped REPORT.json on a recording.

The report's ``model`` section names the nominal, how the derivatives were built, every
accepted effect's compact form (form, tuned parameter, gate) and the weights of the fit
it entered with. The forms are rebuilt on the recording and the stored weights applied:
no refit happens. Data-derived constants inside a form (the cubic's centre and scale, the
smoothing of sign(v)) are re-derived from the recording, so the numbers are those of the
report on the recording it was made from, and an approximation on another one.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from physics.discrepancy.effects import EFFECTS, Context, Variant
from physics.discrepancy.nominal import lumped_problem, parse_nominal
from physics.discrepancy.problem import DiagnosisError
from physics.discrepancy.recordings import load_lumped
from physics.discrepancy.refine import rebuild
from physics.discrepancy.select import assemble, orientation
from physics.discrepancy.signals import F64


def _predict(design_labels: list[str], A: F64, offset: F64, weights: dict[str, float],
             what: str) -> F64:
    missing = [lab for lab in design_labels if lab not in weights]
    if missing:
        raise DiagnosisError(f"REPORT.json {what}: no weight for columns {missing[:5]}; the "
                             f"report does not match this recording's model")
    w = np.array([weights[lab] for lab in design_labels])
    return np.asarray(offset + A @ w, dtype=np.float64)


def apply_report(report: dict[str, Any], recording: Path,
                 time_col: str | None = None, rate: float | None = None) -> pd.DataFrame:
    """Return t, measured, nominal and corrected prediction of a report on a recording."""
    model = report.get("model")
    if not isinstance(model, dict):
        raise DiagnosisError("REPORT.json has no 'model' section: only lumped reports written "
                             "by this version can be applied")
    kind, spec = parse_nominal(str(model["nominal"]))
    if kind != "lumped" or spec is None:
        raise DiagnosisError(f"REPORT.json nominal {model['nominal']!r}: apply takes lumped")
    rec = load_lumped(recording, measured=str(model["measured"]), motion=str(model["motion"]),
                      time_col=time_col, rate=rate)
    prob = lumped_problem([rec], spec, holdout=0.25, measured=str(model["measured"]),
                          motion=str(model["motion"]), force=dict(model["built"]))
    prob.orient = orientation(prob)
    refit = bool(model.get("refit", False))
    nominal_design = assemble(prob, [], refit=False)
    nominal = _predict(nominal_design.labels, nominal_design.A, nominal_design.offset,
                       dict(model["nominal_weights"]), "nominal")
    current: F64 = nominal
    prior: list[Variant] = []
    for step in model["steps"]:
        effect = str(step["effect"])
        weights = dict(step["weights"])
        if EFFECTS[effect].refit:
            design = assemble(prob, prior, refit=True)
        else:
            ctx = Context(prob=prob, orient=prob.orient, prediction=current)
            try:
                var: Variant = rebuild(prob, ctx, effect, dict(step["recipe"]))
            except KeyError as exc:
                raise DiagnosisError(str(exc)) from None
            prior = [*prior, var]
            design = assemble(prob, prior, refit=refit)
        current = _predict(design.labels, design.A, design.offset, weights, effect)
    return pd.DataFrame({"t": prob.t, str(model["measured"]): prob.y,
                         "nominal": nominal, "corrected": current})


def apply_file(report_path: Path, recording: Path, out: Path) -> pd.DataFrame:
    """Read REPORT.json, apply it to a recording and write PRED.csv."""
    if not report_path.exists():
        raise DiagnosisError(f"{report_path}: no such REPORT.json")
    try:
        report = json.loads(report_path.read_text())
    except json.JSONDecodeError as exc:
        raise DiagnosisError(f"{report_path}: not JSON ({exc})") from None
    frame = apply_report(report, recording)
    out.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(out, index=False)
    return frame
