"""`tipforce simulate --report`: is the simulated benchmark a benchmark worth having?

Reads a dataset written by ``tipforce simulate --out DIR`` (or, without one, simulates a
small set on the fly) and writes ``report.md`` plus figures: channel ranges against the
UR5e limits, the contact share of the joint torques, whether history matters (ridge on
the current sample vs ridge over the last 0.5 s), how the regimes differ, the FSR
calibration RMSE, and which parameters are estimates. All data are simulated.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from physics.benchmark import trial_seed
from physics.params import load_regime
from physics.report_figures import loops_figure, metrics_figure, press_loops_figure, wrist_figure
from physics.report_metrics import (
    PressLoop,
    Ranges,
    RegimeMetrics,
    history_rmse,
    press_loop,
    ranges,
    regime_metrics,
)
from physics.trial import BASELINE, SURFACES, TOOLS, Trial, regime_name

log = logging.getLogger(__name__)
PER_REGIME = 8  # trials per regime for the regime metrics (test split, or simulated)


@dataclass
class ReportData:
    """The trials the report is computed on."""

    train: list[Trial]
    val: list[Trial]
    by_regime: dict[str, list[Trial]]
    source: str


def load_data(dataset: Path | None, *, seed: int = 0, small: bool = False) -> ReportData:
    """Read the report's trials from a dataset, or simulate a small set when there is none."""
    if dataset is not None and (dataset / "manifest.json").exists():
        from physics.dataset import Dataset

        ds = Dataset(dataset)
        train = ds.load(ds.select(surface=BASELINE[0], tool=BASELINE[1], split="train"))
        val = ds.load(ds.select(surface=BASELINE[0], tool=BASELINE[1], split="val"))
        by_regime = {regime_name(*BASELINE): val[:PER_REGIME]}
        for s in SURFACES:
            for t in TOOLS:
                if (s, t) != BASELINE:
                    by_regime[regime_name(s, t)] = ds.load(
                        ds.select(surface=s, tool=t, split="test")[:PER_REGIME])
        return ReportData(train, val, by_regime, f"dataset {dataset} ({len(ds.entries)} trials)")
    from physics.simulate import simulate_trial

    n_train, n_val, n_reg = (4, 2, 1) if small else (16, 6, 3)
    sim = [simulate_trial(*BASELINE, seed=trial_seed(seed, *BASELINE, i))
           for i in range(n_train + n_val)]
    by_regime = {regime_name(*BASELINE): sim[n_train:]}
    for s in SURFACES:
        for t in TOOLS:
            if (s, t) != BASELINE:
                by_regime[regime_name(s, t)] = [simulate_trial(s, t, seed=trial_seed(seed, s, t, i))
                                                for i in range(n_reg)]
    return ReportData(sim[:n_train], sim[n_train:], by_regime,
                      f"simulated on the fly: {n_train} train + {n_val} val baseline trials, "
                      f"{n_reg} per shifted regime (seed {seed})")


def contact_share(seed: int, n: int = 3) -> dict[str, float]:
    """Return the contact torque against the gravity torque while sliding (baseline)."""
    from physics.motion import PHASE
    from physics.robot import gravity_torque
    from physics.robot.arm import tool_model
    from physics.simulate import simulate_parts

    ratios, per_newton = [], []
    for i in range(n):
        parts = simulate_parts(*BASELINE, seed=trial_seed(seed, *BASELINE, i))
        sliding = parts.plan.kin.phase == PHASE["sliding"]
        fn = parts.contact.normal[sliding]
        contact = parts.arm.contact[sliding]
        gravity = gravity_torque(parts.arm.joints.q[sliding], tool_model(parts.params))
        ratios.append(np.median(np.abs(contact[:, 1:3]) / np.abs(gravity[:, 1:3]), axis=0))
        per_newton.append(np.median(np.abs(contact[:, 1:4]) / fn[:, None], axis=0))
    r, k = np.mean(ratios, axis=0), np.mean(per_newton, axis=0)
    g = np.median(np.abs(gravity[:, 1:3]), axis=0)
    return {"ratio_shoulder": float(r[0]), "ratio_elbow": float(r[1]),
            "gravity_shoulder": float(g[0]), "gravity_elbow": float(g[1]),
            "five_n_shoulder": 5 * float(k[0]), "five_n_elbow": 5 * float(k[1]),
            "five_n_wrist1": 5 * float(k[2])}


def calibration_check(seed: int, by_regime: dict[str, list[Trial]]) -> dict[str, float]:
    """Return the calibration RMSEs and, per regime, calibrated FSR vs true force in trials.

    The texture-analyser calibration is one per FSR part (upright tool, rigid platen);
    ``<regime>`` entries apply it to that regime's trials (contact samples, true force
    within 0-5 N): the regime's shift of the FSR calibration, in N.
    """
    from physics.calibration import fit_calibration

    cal = fit_calibration(load_regime(*BASELINE), np.random.default_rng(seed))
    out = {"rmse_n": float(cal.rmse_n),
           "rmse_cycle_n": float(getattr(cal, "rmse_cycle_n", float("nan")))}
    for name, trials in by_regime.items():
        errs = []
        for trial in trials:
            fn = trial.frame["gt_fn"].to_numpy()
            use = (fn > 0.2) & (fn <= 5.0)
            errs.append(np.asarray(cal.to_newton(trial.frame["fsr"].to_numpy()[use])) - fn[use])
        e = np.concatenate(errs) if errs else np.array([np.nan])
        out[name] = float(np.sqrt(np.mean(e**2)))
        out[name + ":bias"] = float(np.mean(e))
    return out


def _estimates_table() -> list[str]:
    base = load_regime(*BASELINE)
    lines = ["| parameter | value | range | unit | source |", "|---|---|---|---|---|"]
    for key in sorted(base.specs):
        sp = base.specs[key]
        rng = "" if sp.lo is None else f"{sp.lo:g}–{sp.hi:g}"
        per = " (per trial)" if sp.per_trial else ""
        lines.append(f"| `{key}` | {sp.value:g} | {rng}{per} | {sp.unit} | {sp.source} |")
    return lines


def _regime_differences() -> list[str]:
    base = load_regime(*BASELINE)
    lines = ["| regime | parameters that differ from the baseline (value, source) |", "|---|---|"]
    for s in SURFACES:
        for t in TOOLS:
            if (s, t) == BASELINE:
                continue
            reg = load_regime(s, t)
            diff = [f"`{k}` {reg.specs[k].value:g} ({reg.specs[k].source})"
                    for k in sorted(reg.specs)
                    if k not in base.specs or reg.specs[k] != base.specs[k]]
            lines.append(f"| {regime_name(s, t)} | {', '.join(diff) or '—'} |")
    return lines


def _markdown(data: ReportData, rg: Ranges, hist: tuple[float, float], share: dict[str, float],
              metrics: dict[str, RegimeMetrics], loops: dict[str, PressLoop],
              cal: dict[str, float]) -> str:
    joints = " / ".join(f"{v:.2f}" for v in rg.torque_ratio)
    speeds = " / ".join(f"{v:.2f}" for v in rg.speed_ratio)
    lines = [
        "# Simulator report (all data simulated)", "",
        f"Data: {data.source}. Regenerate with `tipforce simulate --report --out DIR`.", "",
        "## Ranges", "",
        f"- FSR on the calibrated range (true force ≤ 5 N): max {rg.fsr_max_calibrated:.0f} ADC "
        f"(target 0–~600); overall min {rg.fsr_min:.0f}, 99.9th percentile {rg.fsr_p999:.0f}.",
        f"- Max |τ| / limit per joint (150/150/150/28/28/28 N·m): {joints}.",
        f"- Max |q̇| / limit per joint (180 °/s): {speeds}.",
        f"- Contact torque while sliding (baseline): median |Jᵀw| / |g(q)| = "
        f"{share['ratio_shoulder']:.1%} on the shoulder, {share['ratio_elbow']:.1%} on the elbow "
        f"(gravity there {share['gravity_shoulder']:.1f} / {share['gravity_elbow']:.1f} N·m); "
        f"a 5 N tip force maps to {share['five_n_shoulder']:.2f} / {share['five_n_elbow']:.2f} / "
        f"{share['five_n_wrist1']:.2f} N·m on shoulder / elbow / wrist 1 "
        f"({share['five_n_shoulder'] / share['gravity_shoulder']:.1%} / "
        f"{share['five_n_elbow'] / share['gravity_elbow']:.1%} of gravity; "
        "physics.md: ~2.3 / ~2.3 / ~0.5 N·m, ~10 %).", "",
        "## History matters", "",
        f"Ridge regression (α = 1 on standardised inputs, fixed in advance) from the 24 inputs "
        f"to the FSR, trained on {len(data.train)} baseline training trials, scored on "
        f"{len(data.val)} validation trials (same samples, t ≥ 0.5 s):", "",
        "| inputs | RMSE [ADC] |", "|---|---|",
        f"| current sample only | {hist[0]:.1f} |",
        f"| last 0.5 s (15 taps, 30 Hz) | {hist[1]:.1f} |", "",
        "## The regimes differ", "",
        "| regime | press loop loss | loop area [mJ] | impact spike [N] | peak dF/dt [N/s] | "
        "R² tip~wrist | slope | m_xy/Fn [N·m/N] | FSR→N − true: RMSE / bias [N] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, m in metrics.items():
        c, bias = cal.get(name, float("nan")), cal.get(name + ":bias", float("nan"))
        loop = loops[name]
        lines.append(
            f"| {name} | {loop.loss:.2f} | {loop.area_mj:.2f} | {m.impact_spike:.2f} | "
            f"{m.impact_rate:.0f} | {m.wrist_r2:.3f} | {m.wrist_slope:.2f} | "
            f"{m.moment_per_newton:.3f} | {c:.2f} / {bias:+.2f} |")
    lines += [
        "", "![press loops](loops.png)", "", "![trial loops](trial_loops.png)", "",
        "![metrics](regimes.png)", "", "![wrist](wrist_vs_tip.png)", "",
        "![example trial](example_trial.png)", "",
        "Press loop: the contact chain alone at the regime's nominal parameters, pressed "
        "straight down (tilt 32°) to the depth planned for 3 N over 2 s and released over "
        "2 s; loss = dissipated fraction of the work put in. The other columns come from "
        "the regime's trials (test split; baseline: validation). "
        "Impact: first 0.25 s of contact; spike = force above its 0.1 s running median. "
        "Wrist: the wrist force rotated into S with the "
        "forward kinematics, tared on free-air samples, fitted linearly to the true tip force "
        "(R², slope); m_xy/Fn: the wrist's in-plane moment per newton of tip force while "
        "sliding. (No wrist-behind-tip delay is reported: under the F/T noise, drift and "
        "0.5 N quantisation it cannot be measured to a few ms from these channels.)", "",
        "## FSR calibration", "",
        "5th-order polynomial ADC→N fitted on simulated texture-analyser presses of the wet "
        f"FSR, 0–5 N: RMSE {cal['rmse_n']:.3f} N on the loading strokes (paper: < 0.08 N), "
        f"{cal['rmse_cycle_n']:.3f} N over whole press cycles (holds and unloading: "
        "hysteresis, creep, lag). It is one calibration per FSR part; the last column of the "
        "regime table applies it to each regime's trials (contact samples, true force 0–5 N): "
        "how far surface and tool shift the calibrated FSR from the true tip force.", "",
        "## Parameters (baseline regime) and which are estimates", "",
        "`source = pub`: published fact (see physics.md); `est`: engineering estimate, "
        "randomised over its range where marked per trial. Chosen from the physics facts, "
        "not tuned to make any model win. The UR5e model itself lives in code "
        "(`physics/robot/ur5e.py`): DH geometry, link masses and centres of mass (pub, UR's "
        "DH page), upper-arm and forearm principal inertias (pub, ROS description; their "
        "axis mapping est), the other links' inertias (est, ≤ 0.007 kg·m²), velocity and "
        "torque limits (pub).", "",
        *_estimates_table(), "",
        "Per regime, the parameters that differ from the baseline:", "",
        *_regime_differences(), "",
    ]
    return "\n".join(lines)


def write_report(*, dataset: Path | None, out_dir: Path, seed: int = 0,
                 small: bool = False) -> Path:
    """Compute the report and write ``report.md`` and its PNGs to out_dir; return the md path."""
    from physics.plot import plot_trial

    out_dir.mkdir(parents=True, exist_ok=True)
    data = load_data(dataset, seed=seed, small=small)
    everything = data.train + [t for ts in data.by_regime.values() for t in ts]
    rg = ranges(everything)
    hist = history_rmse(data.train, data.val)
    log.info("ridge RMSE: current sample %.1f ADC, 0.5 s window %.1f ADC", *hist)
    share = contact_share(seed, n=1 if small else 3)
    metrics = {name: regime_metrics(trials) for name, trials in data.by_regime.items() if trials}
    loops = {regime_name(s, t): press_loop(load_regime(s, t), seed) for s in SURFACES
             for t in TOOLS}
    cal = calibration_check(seed, data.by_regime)
    press_loops_figure(loops, out_dir / "loops.png")
    loops_figure(data.by_regime, out_dir / "trial_loops.png")
    metrics_figure(metrics, out_dir / "regimes.png")
    wrist_figure(data.by_regime, out_dir / "wrist_vs_tip.png")
    plot_trial(data.val[0], out_dir / "example_trial.png")
    path = out_dir / "report.md"
    path.write_text(_markdown(data, rg, hist, share, metrics, loops, cal))
    return path
