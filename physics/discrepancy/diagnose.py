"""The diagnosis pipeline: locate, name, model and show, for one stacked problem."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from physics.discrepancy.contrast import contrast_sentence, experiment
from physics.discrepancy.effects import EFFECTS, Context, Variant
from physics.discrepancy.evidence import evidence
from physics.discrepancy.fitting import Fit
from physics.discrepancy.locate import Segment, channel_rmse, segments
from physics.discrepancy.problem import Problem
from physics.discrepancy.refine import refine
from physics.discrepancy.select import SelectConfig, Selection, orientation, select
from physics.discrepancy.whiteness import whiteness


@dataclass
class Finding:
    """One named effect with its compact model, parameters, evidence and confidence."""

    effect: str
    model: str
    parameters: dict[str, float]
    evidence: str
    confidence: float
    #: Effects that explain the data within the selection margin of this one, with their
    #: cross-validated gain and the experiment that would tell them apart.
    alternatives: list[dict[str, float | str]] = field(default_factory=list)
    #: How to rebuild the compact model and the weights of the fit it belongs to.
    recipe: dict[str, float | str] = field(default_factory=dict)
    weights: dict[str, float] = field(default_factory=dict)
    #: What put it first: "equation error", "free run" or "load-event evidence".
    decided_by: str = "equation error"


@dataclass
class Diagnosis:
    """Everything the report and the figures need."""

    prob: Problem
    selection: Selection
    findings: list[Finding]
    final: Fit
    segments: list[Segment]
    channels: list[dict[str, float | str]]
    holdout_before: float
    holdout_after: float
    whiteness_before: dict[str, float]
    whiteness_after: dict[str, float]
    scores: list[dict[str, float]] = field(default_factory=list)
    #: Per selection step: free-run held-out RMSE of the top candidates, what decided.
    free_runs: list[dict[str, float]] = field(default_factory=list)
    decided: list[str] = field(default_factory=list)
    #: swab only: the simulator patch (``physics.discrepancy.swab.simulator_patch``).
    patch: dict[str, object] | None = None

    @property
    def alternatives(self) -> list[dict[str, float | str]]:
        """Return every finding's look-alikes, each with the effect it stands beside."""
        return [{"instead_of": f.effect, **a} for f in self.findings for a in f.alternatives]

    @property
    def derivatives(self) -> dict[str, object]:
        """Return how the derivatives were estimated (lumped) and why."""
        return dict(self.prob.derivatives)


def _rmse(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r**2))) if len(r) else float("nan")


def diagnose_problem(prob: Problem, cfg: SelectConfig | None = None,
                     extra_channels: list[dict[str, float | str]] | None = None) -> Diagnosis:
    """Run locate → name → model → show on a prepared problem."""
    cfg = cfg or SelectConfig()
    sel = select(prob, cfg)
    nominal = sel.nominal
    work = sel.prob or prob  # the problem the chosen effects were fitted on
    r0 = prob.y - nominal.prediction
    orient = orientation(prob)
    has_refit = bool(prob.refit.names)
    findings: list[Finding] = []
    prior: list[Variant] = []
    current = nominal
    for step in sel.steps:
        recipe: dict[str, float | str] = {}
        if EFFECTS[step.effect].refit:
            current = step.fit
            coef = step.fit.coef()
            params: dict[str, float] = {}
            for name in prob.refit.names:
                params[name] = prob.refit.values[name] + coef[f"refit:{name}"]
                params[f"{name}_nominal"] = prob.refit.values[name]
            model = "refit of " + ", ".join(prob.refit.names)
        else:
            ctx = Context(prob=work, orient=orient, prediction=current.prediction)
            gate = step.variant.gate if step.variant is not None else ""
            compact = refine(work, step.effect, ctx, prior, refit=has_refit, gate=gate)
            if compact is None:
                continue
            prior.append(compact.variant)
            current = compact.fit
            params, model = compact.parameters, compact.model
            recipe = dict(compact.variant.recipe)
        text = evidence(step.effect, prob, r0, nominal.prediction, params, step.gain,
                        step.runner_up)
        fact = contrast_sentence(work, step.effect, step.runner_up, step.fit, step.runner_fit)
        if fact and fact.split(" is ", 1)[0] not in text:
            text = f"{text}; {fact}"  # unless the effect's own evidence said the same
        if step.anchor:
            text = f"{text}; load events: {step.anchor}"
        alts: list[dict[str, float | str]] = [
            {"effect": name, "cv_gain": round(g, 4), "chosen_cv_gain": round(step.gain, 4),
             "experiment": experiment(step.effect, name),
             **({"separated_by": s} if (s := contrast_sentence(work, step.effect, name,
                                                               step.fit, f)) else {}),
             **({"not_separated": step.anchor} if name in step.unseparated and step.anchor
                else {})}
            for name, g, f in step.alternatives]
        findings.append(Finding(
            effect=step.effect, model=model,
            parameters={k: float(f"{v:.6g}") for k, v in params.items()},
            evidence=text, confidence=round(step.confidence, 3), alternatives=alts,
            recipe=recipe, weights=current.coef(), decided_by=step.decided_by))
    if not findings:
        scores = sel.scores[0] if sel.scores else {}
        best = max(scores, key=lambda k: scores[k]) if scores else ""
        txt = (f"no candidate cuts the cross-validated squared error by {100 * cfg.min_gain:.0f} %"
               f" or more (best: {best}, {100 * scores.get(best, 0.0):.1f} %)")
        findings.append(Finding(effect="none", model="nominal", parameters={}, evidence=txt,
                                confidence=round(1.0 - max(0.0, scores.get(best, 0.0)), 3)))
    h = prob.holdout_mask
    r1 = prob.y - current.prediction
    load = nominal.prediction
    channels: list[dict[str, float | str]] = [{"name": prob.measured,
                                               "rmse": round(channel_rmse(prob, r0), 6)}]
    channels += extra_channels or []
    return Diagnosis(
        prob=prob, selection=sel, findings=findings, final=current,
        segments=segments(prob, r0, load), channels=channels,
        holdout_before=_rmse(r0[h]), holdout_after=_rmse(r1[h]),
        whiteness_before=whiteness(r0[h]).to_dict(), whiteness_after=whiteness(r1[h]).to_dict(),
        scores=sel.scores, free_runs=sel.free_runs, decided=sel.decided)
