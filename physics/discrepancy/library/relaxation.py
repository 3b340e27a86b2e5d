"""Fading memory started by load events: Maxwell (Prony) branches, power law, creep."""

from __future__ import annotations

from functools import partial
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from physics.discrepancy.events import moving, per_file, since_last, starts_loaded
from physics.discrepancy.library.base import (
    Context,
    Effect,
    Form,
    Variant,
    form,
    free_bounds,
    g3,
    signed,
    variant,
)
from physics.discrepancy.problem import Problem
from physics.discrepancy.signals import F64, log_grid, powerlaw_state, relaxation_state

if TYPE_CHECKING:
    from physics.discrepancy.library.base import Diagnosed


def loaded_time(prob: Problem) -> F64:
    """Return the time since the current contact began (0 out of contact), per sample."""
    fn = prob.normal if prob.normal is not None else np.zeros(prob.n)
    touching = fn > 0.05 * (float(np.max(fn)) or 1.0)
    out = np.zeros(prob.n)
    start = 0.0
    new_file = np.r_[True, np.diff(prob.file_id) != 0]
    begins = touching & (new_file | ~np.r_[False, touching[:-1]])
    for i in range(prob.n):
        if begins[i]:
            start = prob.t[i]
        out[i] = prob.t[i] - start if touching[i] else 0.0
    return out


def _hold_changes(prob: Problem, r0: F64, still: np.ndarray) -> F64:
    """Return the change of the residual across every hold of at least 0.2 s."""
    out = []
    min_len = max(int(0.2 / prob.dt), 3)
    edges = np.flatnonzero(np.diff(still.astype(np.int8))) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [len(still)]])
    for a, b in zip(starts, stops, strict=True):
        if still[a] and b - a >= min_len:
            k = max((b - a) // 10, 1)
            out.append(float(np.mean(r0[b - k:b]) - np.mean(r0[a:a + k])))
    return np.asarray(out)


def tau_range(ctx: Context) -> tuple[float, float]:
    """Return the time constants a memory may have: above the derivative filter, to the record.

    Branches faster than the derivative filter are a damper in disguise; a kernel started
    by a load change is told from a drift by when it starts, not by τ, so τ reaches the
    record length (relaxation tests hold for tens of minutes) but never beyond it.
    """
    dt = ctx.prob.dt
    lo = max(5 * dt, 0.5 * ctx.prob.window * dt)
    # With many load changes (strokes back and forth), a branch slower than a tenth of the
    # record no longer decays between them: it drifts with the running mean of the motion
    # and soaks up sensor drift, so there the grid stops at T/10. Relaxation tests (a few
    # steps and long holds) get the whole record.
    span = min(ctx.durations)
    if per_file(ctx.prob) > MANY_EVENTS:
        span = span / 10
    return lo, max(span, 8 * lo)


#: More load changes than this per file make a record "busy" (see tau_range).
MANY_EVENTS = 12


class Relaxation(Effect):
    """Viscoelastic relaxation and creep: decays that start at every change of load."""

    name = "viscoelastic_relaxation"
    order = 2
    memory = "event"
    rate = "dependent"
    signature = "a step and a long hold (the force decays after each step)"
    tells_apart: ClassVar[dict[str, str]] = {
        "sensor_drift": "hold the displacement after a second load step (or unload): "
                        "relaxation restarts at each step and decays, drift does not care "
                        "when the load changed and does not stop",
        "sensor_lag": "step the load and hold it: a lag settles within its τ and leaves no "
                      "decay during the hold, relaxation keeps decaying; a second sensor in "
                      "parallel shows no lag",
    }

    def is_static(self, prob: Problem) -> bool:
        return prob.normal is None  # the creep columns are built on the prediction

    def _branches(self, ctx: Context, taus: F64) -> list[F64]:
        # Each branch less its viscous limit τ·ẋ (when the nominal has a damper): what is
        # left is the memory itself, so a fast branch cannot stand in for the damper.
        prob, dt = ctx.prob, ctx.prob.dt
        visc = 1.0 if ctx.has_damper else 0.0
        return [prob.per_file(partial(relaxation_state, tau=float(tau), dt=dt), prob.x)
                - visc * float(tau) * prob.v for tau in taus]

    def _earlier(self, ctx: Context, taus: F64) -> list[F64]:
        """Return decays of a load applied before the record, for files that start under it.

        A specimen logged from the hold on (the ramp before the logger started) still
        relaxes: each branch's state decays from where the earlier load left it, ∝ the
        strain the file starts at. Nothing here for files that start at rest or moving.
        """
        prob = ctx.prob
        cols = []
        for sl in prob.file_slices():
            if not starts_loaded(prob, sl):
                continue
            for tau in taus:
                col = np.zeros(prob.n)
                col[sl] = float(prob.x[sl.start]) * np.exp(-prob.t[sl] / float(tau))
                cols.append(col)
        return cols

    def _taus(self, ctx: Context, lo: int = 6) -> F64:
        t_lo, t_hi = tau_range(ctx)
        return log_grid(t_lo, t_hi, int(np.clip(round(3 * np.log10(t_hi / t_lo)) + 1, lo, 12)))

    def bank(self, ctx: Context) -> list[Variant]:
        dt = ctx.prob.dt
        taus = self._taus(ctx)
        cols = self._branches(ctx, taus)
        names = [f"maxwell(tau={tau:.3g})" for tau in taus]
        for alpha in (0.3, 0.6):
            cols.append(ctx.prob.per_file(partial(powerlaw_state, alpha=alpha, t0=5 * dt,
                                                  dt=dt), ctx.prob.x))
            names.append(f"powerlaw(alpha={alpha})")
        earlier = self._earlier(ctx, taus)
        cols += earlier
        names += [f"earlier load({i})" for i in range(len(earlier))]
        out = [variant(self.name, "Prony + power-law bank", cols, names,
                       signed(len(cols), ctx.orient))]
        if ctx.prob.normal is not None:
            out.append(self._creep(ctx))
        if ctx.prob.nominal_kind == "swab":
            out.append(self._on_prediction(ctx, taus))
        return out

    def _on_prediction(self, ctx: Context, taus: F64) -> Variant:
        """Maxwell branches driven by the predicted signal: the load itself relaxes.

        The replay's penetration is nearly constant through a stroke while the force the
        FSR carries changes; a relaxation of that force overshoots each change of the
        prediction and decays, whatever the deformation did.
        """
        dt = ctx.prob.dt
        cols = [ctx.prob.per_file(partial(relaxation_state, tau=float(tau), dt=dt),
                                  ctx.prediction) for tau in taus]
        return variant(self.name, "Maxwell branches on the predicted signal", cols,
                       [f"maxwellF(tau={tau:.3g})" for tau in taus], signed(len(cols), 1.0))

    def _creep(self, ctx: Context) -> Variant:
        """Creep and relaxation under a held load: the prediction × a function of load time."""
        tl = loaded_time(ctx.prob)
        dt = ctx.prob.dt
        cols, names = [], []
        for t0 in log_grid(10 * dt, max(min(ctx.durations) / 4, 20 * dt), 4):
            cols.append(ctx.prediction * np.log10(1.0 + tl / t0))
            names.append(f"creep(log, t0={t0:.3g})")
            cols.append(ctx.prediction * (1.0 - np.exp(-tl / t0)))
            names.append(f"creep(exp, tau={t0:.3g})")
        # Either sign: a sensor creeps up, a sponge under a held press relaxes down.
        return variant(self.name, "creep under load", cols, names, free_bounds(len(cols)))

    def forms(self, ctx: Context) -> list[Form]:
        prob, o, effect = ctx.prob, ctx.orient, self.name
        pos, neg = (0.0, np.inf) if o >= 0 else (-np.inf, 0.0)
        dt, x = prob.dt, prob.x
        t_lo, t_hi = tau_range(ctx)
        forms: list[Form] = [
            ("Zener (standard linear solid)", lambda tau: form(
                effect, "zener", self._branches(ctx, np.array([tau])), ["k1"], [pos], [neg],
                tau_s=tau), t_lo, t_hi),
            ("power-law kernel", lambda al: form(
                effect, "powerlaw", [prob.per_file(lambda s: powerlaw_state(s, al, 5 * dt, dt),
                                                   x)], ["k_pl"], [pos], [neg], alpha=al,
                t0_s=5 * dt), 0.05, 1.5)]
        # Prony series (generalised Maxwell model): three branches per decade from the
        # derivative filter to the record length, positive moduli.
        taus = self._taus(ctx, lo=3)
        # The decays of a load applied before the record (files that start under it) join
        # the Prony series with the same time constants.
        earlier = self._earlier(ctx, taus)
        q = len(taus) + len(earlier)
        forms.append(("Prony series (log-spaced tau)", Variant(
            effect=effect, label="prony",
            cols=np.column_stack([*self._branches(ctx, taus), *earlier]),
            lb=np.full(q, pos), ub=np.full(q, neg),
            names=[f"k(tau={tau:.3g})" for tau in taus]
            + [f"earlier load({i})" for i in range(len(earlier))],
            params={f"tau{i}_s": float(tau) for i, tau in enumerate(taus)}), 0, 0))
        if prob.nominal_kind == "swab":
            yp = ctx.prediction
            forms.append(("Zener on the predicted signal", lambda tau: form(
                effect, "zenerF", [prob.per_file(lambda s: relaxation_state(s, tau, dt), yp)],
                ["k_load"], [0.0], [np.inf], tau_s=tau), t_lo, t_hi))
        if prob.normal is not None:
            tl, yh = loaded_time(prob), ctx.prediction
            dur = min(ctx.durations)
            forms += [
                ("creep under load, log law", lambda t0: form(
                    effect, "creep_log", [yh * np.log10(1 + tl / t0)], ["c_log"], [-np.inf],
                    [np.inf], t0_s=t0), 5 * dt, dur),
                ("relaxation under load, exponential", lambda tau: form(
                    effect, "creep_exp", [yh * (1 - np.exp(-tl / tau))], ["c_exp"], [-np.inf],
                    [np.inf], tau_s=tau), 5 * dt, dur)]
        return forms

    def evidence(self, prob: Problem, r0: F64, yhat0: F64, params: dict[str, float]) -> str:
        changes = _hold_changes(prob, r0, ~moving(prob))
        txt = ""
        if changes.size:
            txt = (f"over {changes.size} hold{'s' if changes.size != 1 else ''} the residual "
                   f"changes by a median "
                   f"{g3(float(np.median(np.abs(changes))))} {prob.measured} while the motion "
                   f"is still; ")
        taus = [v for k, v in params.items() if k.startswith("tau") and k.endswith("_s")]
        if "alpha" in params:
            what = f"alpha={g3(params['alpha'])}"
        elif len(taus) > 1:
            what = f"tau from {g3(min(taus))} to {g3(max(taus))} s"
        else:
            what = f"tau={g3(taus[0] if taus else params.get('t0_s', 0.0))} s"
        return (txt + f"a fading-memory term of {prob.motion} started by its changes ({what}) "
                f"explains it, with positive modulus")

    def figure(self, d: Diagnosed) -> tuple[str, F64, str, bool]:
        """Residual against the time since the motion last moved: a decay after each event."""
        prob = d.prob
        since = since_last(prob)
        since[~np.isfinite(since)] = 0.0
        return ("time since the motion last moved, s", since,
                "residual against time since the last load change: a decay after each", False)


EFFECT = Relaxation()
