"""Name the missing physics: greedy group selection on time-blocked held-out errors.

At every step each remaining effect adds its bank to the current model (nominal
parameters refitted alongside) and is scored by the squared error of cross-validation
blocks it was not fitted on. The best one enters only if it beats the current model, and
the plain refit of the nominal parameters (``parameter_error``), by a margin that holds
in most block-bootstrap resamples. Its confidence is the share of resamples in which it
both wins and clears the margin.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from physics.discrepancy.contrast import memory_choice
from physics.discrepancy.effects import EFFECTS, Context, Variant, gated, prepared
from physics.discrepancy.events import moving_share
from physics.discrepancy.fitting import Base, Design, Fit, base_of, fit_augmented, fit_design
from physics.discrepancy.freerun import free_run, ranked_by_both
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64


@dataclass(frozen=True)
class SelectConfig:
    """Thresholds of the selection."""

    min_gain: float = 0.03  # relative cut of cross-validated squared error to count
    min_support: float = 0.9  # share of resamples that must show at least half that cut
    max_effects: int = 3
    n_boot: int = 400
    seed: int = 0


@dataclass
class Step:
    """One accepted effect: its chosen variant, the fit with it, gain and confidence."""

    effect: str
    variant: Variant | None
    fit: Fit
    gain: float
    confidence: float
    runner_up: str = ""
    #: Effects that explain the data within the selection margin of this one: (effect,
    #: cross-validated gain, its fit).
    alternatives: list[tuple[str, float, Fit]] = field(default_factory=list)
    runner_fit: Fit | None = None
    #: What put this effect first: the cross-validated equation error, or the load-event
    #: evidence that overruled it (see ``_memory_choice``).
    decided_by: str = "equation error"
    #: Where the decay starts and whether it follows the load (memory effects only).
    anchor: str = ""
    #: Look-alikes the data cannot separate from this one, listed whatever their score.
    unseparated: list[str] = field(default_factory=list)


@dataclass
class Selection:
    """The result of selection: nominal fit, steps taken and the candidate scores seen."""

    nominal: Fit
    steps: list[Step]
    scores: list[dict[str, float]] = field(default_factory=list)  # per step: effect → gain
    refit: bool = False
    prob: Problem | None = None  # the problem the steps were fitted on (see Problem.alt)
    #: Per step: the held-out RMSE of the top candidates run from the input alone, and
    #: what decided the step (equation error, free run, or the load-event evidence).
    free_runs: list[dict[str, float]] = field(default_factory=list)
    decided: list[str] = field(default_factory=list)

    @property
    def final(self) -> Fit:
        return self.steps[-1].fit if self.steps else self.nominal

    @property
    def chosen(self) -> list[Variant]:
        return [s.variant for s in self.steps if s.variant is not None]


def orientation(prob: Problem) -> float:
    """Return +1 when the measured signal pushes the motion (positive damper/spring/mass)."""
    names = prob.free.names + prob.refit.names
    both = np.column_stack([prob.free.matrix, prob.refit.matrix])
    if both.shape[1] == 0:
        return 1.0
    coef, *_ = np.linalg.lstsq(both, prob.y, rcond=None)
    # The passive term that carries most of the fitted signal sets the sign: a missing
    # effect can flip a minor one (play in a spring's linkage acts as negative friction
    # and pulls a light damper's coefficient below zero).
    size = {t: abs(float(coef[names.index(t)])) * float(np.std(both[:, names.index(t)]))
            for t in ("damper", "spring", "mass") if t in names}
    if not size:
        return 1.0
    lead = max(size, key=lambda t: size[t])
    return 1.0 if coef[names.index(lead)] >= 0 else -1.0


PASSIVE = ("mass", "damper", "spring")
#: The effect that is a refit of the nominal parameters rather than a bank.
REFIT = next(e.name for e in EFFECTS.values() if e.refit)


def _nominal_bounds(prob: Problem, refit: bool, physical: bool) -> tuple[list[F64], list[F64]]:
    """Return bounds of the nominal columns: passive terms keep their physical sign."""
    lb, ub = [], []
    o = prob.orient
    for name in prob.free.names:
        passive = physical and name in PASSIVE
        lb.append(0.0 if passive and o > 0 else -np.inf)
        ub.append(0.0 if passive and o < 0 else np.inf)
    if refit:
        for name in prob.refit.names:
            passive = physical and name in PASSIVE
            value = prob.refit.values[name]
            lb.append(-value if passive and o > 0 else -np.inf)
            ub.append(-value if passive and o < 0 else np.inf)
    return [np.asarray(lb)], [np.asarray(ub)]


def assemble(prob: Problem, chosen: list[Variant], *, refit: bool,
             physical: bool | None = None) -> Design:
    """Build the design of the nominal model plus the chosen effects.

    Passive nominal terms (mass, damper, spring) keep their physical sign, in the plain
    nominal fit too: a negative stiffness is a symptom of a missing term, never an answer.
    """
    blocks = [prob.free.matrix] + ([prob.refit.matrix] if refit else [])
    labels = list(prob.free.names) + ([f"refit:{n}" for n in prob.refit.names] if refit else [])
    lb, ub = _nominal_bounds(prob, refit, True if physical is None else physical)
    for v in chosen:
        blocks.append(v.cols)
        labels += [f"{v.effect}:{n}" for n in v.names]
        lb.append(v.lb)
        ub.append(v.ub)
    A = np.hstack([b.reshape(prob.n, -1) for b in blocks]) if blocks else np.zeros((prob.n, 0))
    offset = prob.base.copy()
    for v in chosen:
        if v.transform is not None:
            fn = v.transform
            # Transforms act along axis 0, so the offset and all columns go through at once.
            both = prob.per_file(fn, np.column_stack([offset, A]))
            offset, A = both[:, 0], both[:, 1:]
    return Design(A=A, target=prob.y - offset, offset=offset, lb=np.concatenate(lb),
                  ub=np.concatenate(ub), labels=labels)


def _boot(cv: dict[str, F64], base: F64, cfg: SelectConfig, rng: np.random.Generator
          ) -> tuple[dict[str, float], dict[str, float]]:
    """Return per candidate: P(wins and clears the margin) and P(cut ≥ half the margin)."""
    names = list(cv)
    m = len(base)
    idx = rng.integers(0, m, size=(cfg.n_boot, m))
    totals = np.stack([cv[n][idx].sum(1) for n in names])  # (C, B)
    base_t = base[idx].sum(1)
    gains = 1.0 - totals / np.maximum(base_t, 1e-300)
    win = np.argmin(totals, axis=0)
    wins = {n: float(np.mean((win == i) & (gains[i] >= cfg.min_gain)))
            for i, n in enumerate(names)}
    support = {n: float(np.mean(gains[i] >= cfg.min_gain / 2)) for i, n in enumerate(names)}
    return wins, support


def _fit_with(prob: Problem, base: Base, chosen: list[Variant], var: Variant,
              refit: bool) -> Fit:
    """Fit the current model plus one variant (column variants reuse the base Grams)."""
    if var.transform is not None or any(v.transform is not None for v in chosen):
        return fit_design(prob, assemble(prob, [*chosen, var], refit=refit))
    labels = [f"{var.effect}:{n}" for n in var.names]
    return fit_augmented(prob, base, var.cols, var.lb, var.ub, labels)


#: Candidates (best equation error first) that are also run from the input alone.
FREE_RUN_TOP = 3
#: Effects that need motion (``Effect.needs_motion``) are offered when at least this share
#: of a lumped record is taken while the motion moves.
MIN_MOVING = 0.05
def select(prob: Problem, cfg: SelectConfig | None = None) -> Selection:
    """Run the greedy held-out selection over the effect banks and parameter refits."""
    cfg = cfg or SelectConfig()
    rng = np.random.default_rng(cfg.seed)
    orient = orientation(prob)
    prob.orient = orient
    nominal = fit_design(prob, assemble(prob, [], refit=False))
    has_refit = bool(prob.refit.names)
    sel = Selection(nominal=nominal, steps=[])
    current = nominal
    refit_on = False
    cache: dict[str, list[Variant]] = {}
    for _ in range(cfg.max_effects):
        ctx = Context(prob=prob, orient=orient, prediction=current.prediction)
        done = {s.effect for s in sel.steps}
        cands: dict[str, tuple[Fit, Variant | None]] = {}
        lag_on_alt = False
        base = base_of(prob, assemble(prob, sel.chosen, refit=has_refit, physical=True))
        still = prob.nominal_kind == "lumped" and moving_share(prob) < MIN_MOVING
        for effect, obj in EFFECTS.items():
            if effect in done or obj.refit or (obj.needs_motion and still) \
                    or not obj.admits(ctx):
                continue
            if effect in cache:
                variants = cache[effect]
            else:
                variants = prepared(gated(obj.bank(ctx), prob), prob)
                if obj.is_static(prob):
                    cache[effect] = variants
            best: tuple[Fit, Variant] | None = None
            for var in variants:
                fit = _fit_with(prob, base, sel.chosen, var, has_refit)
                if not obj.plausible(fit.coef(), ctx):
                    continue
                if best is None or fit.cv_total < best[0].cv_total:
                    best = (fit, var)
            if obj.scored_on_lag_window and prob.alt is not None and not sel.steps:
                alt = prob.alt
                alt.orient = orient
                alt_ctx = Context(prob=alt, orient=orient, prediction=current.prediction)
                # On the other derivative window the bar is that window's own nominal fit:
                # a gain that only comes from the window is not a lag.
                bar = (1.0 - cfg.min_gain) * fit_design(
                    alt, assemble(alt, [], refit=has_refit)).cv_total
                for var in obj.bank(alt_ctx):
                    fit = fit_design(alt, assemble(alt, [var], refit=has_refit))
                    if fit.cv_total > bar:
                        continue
                    if best is None or fit.cv_total < best[0].cv_total:
                        best, lag_on_alt = (fit, var), True
            if best is not None:
                cands[effect] = best
        if has_refit and not refit_on:
            cands[REFIT] = (
                fit_design(prob, assemble(prob, sel.chosen, refit=True)), None)
        if not cands:
            break  # every effect is taken or none applies: nothing is left to score
        base_cv = current.cv
        gains = {k: 1.0 - f.cv_total / max(current.cv_total, 1e-300) for k, (f, _) in cands.items()}
        sel.scores.append(gains)
        order = sorted(cands, key=lambda k: cands[k][0].cv_total)
        top = order[0]
        wins, support = _boot({k: f.cv for k, (f, _) in cands.items()}, base_cv, cfg, rng)
        if top != REFIT and REFIT in cands:
            # A missing term must explain more than refitting the nominal parameters does.
            pe_fit = cands[REFIT][0]
            beyond = 1.0 - cands[top][0].cv_total / max(pe_fit.cv_total, 1e-300)
            if beyond < cfg.min_gain and gains[REFIT] >= cfg.min_gain:
                top = REFIT
        top, decided, anchored, unseparated = memory_choice(prob, current, order, top, gains,
                                                            cfg.min_gain)
        runs = {k: free_run(prob, cands[k][0], sel.chosen, cands[k][1],
                            has_refit or k == REFIT, assemble) for k in order[:FREE_RUN_TOP]}
        if decided == "equation error":
            # Without a prefilter the free run is the held-out equation error on fewer
            # blocks: reported, and may only confirm; with one it is a different score.
            new_top, how = ranked_by_both(gains, runs, top, cfg.min_gain)
            if prob.raw is not None or new_top == top:
                top, decided = new_top, how
        sel.free_runs.append({k: round(v, 6) for k, v in runs.items()})
        sel.decided.append(decided)
        if gains[top] < cfg.min_gain or support[top] < cfg.min_support:
            break
        fit, chosen_var = cands[top]
        if lag_on_alt and EFFECTS[top].scored_on_lag_window and prob.alt is not None:
            prob, cache = prob.alt, {}  # later steps use the derivatives fit for a lag
        runner = next((k for k in order if k != top), "")
        alts = [(k, gains[k], cands[k][0]) for k in order
                if k != top and ((gains[k] >= cfg.min_gain
                                  and abs(gains[top] - gains[k]) < cfg.min_gain)
                                 or k in unseparated)]
        sel.steps.append(Step(effect=top, variant=chosen_var, fit=fit, gain=gains[top],
                              confidence=max(wins[top], 0.05), runner_up=runner,
                              alternatives=alts,
                              runner_fit=cands[runner][0] if runner else None,
                              decided_by=decided, anchor=anchored, unseparated=unseparated))
        if top == REFIT or has_refit:
            refit_on = has_refit
        current = fit
    sel.refit = refit_on
    sel.prob = prob
    return sel
