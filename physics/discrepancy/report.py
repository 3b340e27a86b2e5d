"""REPORT.json (schema ``tipforce.diagnosis/1``) and the short human summary."""

from __future__ import annotations

import math
from typing import Any

from physics.discrepancy.diagnose import Diagnosis, Finding

SCHEMA = "tipforce.diagnosis/1"


def _num(x: float, digits: int = 6) -> float:
    if not math.isfinite(x):
        return 0.0
    return float(f"{x:.{digits}g}")


def to_report(d: Diagnosis) -> dict[str, Any]:
    """Return the diagnosis as the REPORT.json document."""
    prob = d.prob
    nominal_params = dict(prob.nominal_parameters)
    for name, value in d.selection.nominal.coef().items():
        nominal_params[name] = value
    return {
        "schema": SCHEMA,
        "nominal": {"kind": prob.nominal_kind,
                    "parameters": {k: _num(v) for k, v in nominal_params.items()}},
        "mismatch": {
            "channels": [{"name": str(c["name"]), "rmse": _num(float(c["rmse"]))}
                         for c in d.channels],
            "segments": [{"file": s.file, "channel": prob.measured, "t_start": _num(s.t_start),
                          "t_end": _num(s.t_end), "phase": s.phase, "share": _num(s.share, 4)}
                         for s in d.segments],
        },
        "missing_physics": [finding_entry(f) for f in d.findings],
        "fit": {"channel": prob.measured, "holdout_rmse_before": _num(d.holdout_before),
                "holdout_rmse_after": _num(d.holdout_after)},
        **({"simulator_patch": d.patch} if d.patch is not None else {}),
        "alternatives": [{k: (_num(v, 4) if isinstance(v, float) else v) for k, v in a.items()}
                         for a in d.alternatives],
        **({"derivatives": d.derivatives} if d.derivatives else {}),
        "scoring": scoring(d),
        **({"model": model_section(d)} if prob.nominal_kind == "lumped" and prob.spec else {}),
    }


def finding_entry(f: Finding) -> dict[str, Any]:
    """Return one named effect as REPORT.json's ``missing_physics`` lists it."""
    return {"effect": f.effect, "model": f.model,
            "parameters": {k: _num(v) for k, v in f.parameters.items()},
            "evidence": f.evidence, "confidence": _num(f.confidence, 3),
            "decided_by": f.decided_by}


def scoring(d: Diagnosis) -> list[dict[str, Any]]:
    """Return, per selection step, both scores of the top candidates and which decided."""
    out = []
    for i, runs in enumerate(d.free_runs):
        gains = d.scores[i] if i < len(d.scores) else {}
        out.append({"equation_error_cv_gain": {k: _num(gains.get(k, 0.0), 4) for k in runs},
                    "free_run_holdout_rmse": {k: _num(v, 6) for k, v in runs.items()},
                    "decided_by": d.decided[i] if i < len(d.decided) else "equation error"})
    return out


def model_section(d: Diagnosis) -> dict[str, Any]:
    """Return what `tipforce diagnose apply` needs to recompute the corrected prediction."""
    prob = d.prob
    work = d.selection.prob or prob
    built: dict[str, object] = {"window": work.window, "windows": list(work.windows)}
    if work.colfilters is not None:
        per_file = work.derivatives.get("per_file", [])
        cut = {str(f["file"]): f.get("cutoff_hz") for f in per_file if isinstance(f, dict)} \
            if isinstance(per_file, list) else {}
        built["cutoffs_hz"] = [cut.get(name) for name in work.files]
    return {
        "nominal": prob.spec, "measured": prob.measured, "motion": prob.motion,
        "built": built, "refit": bool(prob.refit.names),
        "nominal_weights": d.selection.nominal.coef(),
        "steps": [{"effect": f.effect, "recipe": f.recipe, "weights": f.weights}
                  for f in d.findings if f.effect != "none"],
    }


def summary(d: Diagnosis) -> list[str]:
    """Return the human summary as lines of text (rich markup allowed)."""
    prob = d.prob
    lines = [f"[bold]Diagnosis[/bold] of {', '.join(prob.files)} — nominal {prob.nominal_kind}, "
             f"channel {prob.measured}, {prob.n} samples, "
             f"{len(prob.holdout_blocks)} held-out blocks"]
    for i, f in enumerate(d.findings, 1):
        params = ", ".join(f"{k}={v:.4g}" for k, v in list(f.parameters.items())[:6])
        lines.append(f" {i}. [bold]{f.effect}[/bold] (confidence {f.confidence:.2f}) — "
                     f"{f.model}: {params}")
        lines.append(f"    evidence: {f.evidence}")
    if d.segments:
        s = d.segments[0]
        lines.append(f" where: {len(d.segments)} segments hold "
                     f"{100 * sum(x.share for x in d.segments):.0f} % of the residual energy; "
                     f"largest {s.file} {s.t_start:.3g}–{s.t_end:.3g} s, {s.phase} "
                     f"({100 * s.share:.1f} %)")
    for a in d.alternatives:
        lines.append(f" alternative to {a['instead_of']}: [bold]{a['effect']}[/bold] "
                     f"(cuts {100 * float(a['cv_gain']):.0f} % vs "
                     f"{100 * float(a['chosen_cv_gain']):.0f} %) — to tell them apart: "
                     f"{a['experiment']}")
    for i, (runs, how) in enumerate(zip(d.free_runs, d.decided, strict=False), 1):
        if runs:
            text = ", ".join(f"{k} {v:.4g}" for k, v in runs.items())
            lines.append(f" step {i}: decided by {how}; free-run held-out RMSE {text}")
    if d.derivatives:
        dv = d.derivatives
        how = (f"prefilter at {dv.get('cutoff_hz')} Hz ({dv.get('why')})"
               if dv.get("method") == "prefilter" else
               f"Savitzky–Golay, {dv.get('window_samples')} samples")
        lines.append(f" derivatives: {how}")
    ratio = d.holdout_after / d.holdout_before if d.holdout_before else float("nan")
    lines.append(f" held-out RMSE {d.holdout_before:.4g} → {d.holdout_after:.4g} "
                 f"(×{ratio:.2f}); residual lag-1 autocorrelation "
                 f"{d.whiteness_before['acf_lag1']:.3f} → {d.whiteness_after['acf_lag1']:.3f}")
    if d.patch is not None:
        from physics.discrepancy.swab import patch_summary

        lines.append(patch_summary(d.patch))
    return lines
