"""Write the Table IV report: Markdown beside the paper's numbers, and PNG figures."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from physics.trial import regime_name
from training.tables.report import protocol_line

#: Paper Table IV: zero-shot RMSE, few-shot RMSE, R² (few-shot), improvement %.
PAPER: dict[str, tuple[float, float | None, float, float | None]] = {
    "wood__standard": (26.9, None, 0.992, None),
    "wood__hard": (44.1, 29.4, 0.989, 33.3),
    "wood__soft": (39.5, 30.2, 0.988, 23.5),
    "steel__standard": (40.2, 30.5, 0.987, 24.1),
    "steel__hard": (58.9, 33.6, 0.982, 42.9),
    "steel__soft": (35.6, 29.3, 0.989, 17.7),
    "composite__standard": (88.4, 33.8, 0.979, 61.8),
    "composite__hard": (95.7, 36.2, 0.975, 62.2),
    "composite__soft": (65.8, 30.9, 0.984, 53.0),
}
PAPER_RETAINED = (27.1, 1.9, 0.991)
ORDER = [regime_name(s, t) for s in ("wood", "steel", "composite")
         for t in ("standard", "hard", "soft")]


def ms(values: Sequence[float], digits: int = 1) -> str:
    """Format mean ± std (sample std; a single value has none)."""
    v = [x for x in values if x is not None and not math.isnan(x)]
    if not v:
        return "–"
    if len(v) == 1:
        return f"{v[0]:.{digits}f}"
    return f"{np.mean(v):.{digits}f} ± {np.std(v, ddof=1):.{digits}f}"


def vals(seeds: list[dict[str, Any]], *keys: str, scale: float = 1.0) -> list[float]:
    """Collect the number at a key path from every seed (seeds lacking it are skipped)."""
    out = []
    for s in seeds:
        node: Any = s
        try:
            for k in keys:
                node = node[k]
            out.append(float(node) * scale)
        except (KeyError, TypeError):
            continue
    return out


def improvements(seeds: list[dict[str, Any]], name: str, mode: str) -> list[float]:
    """Return the per-seed RMSE reduction (%) of few-shot against zero-shot."""
    zs = vals(seeds, "regimes", name, "zero_shot", "rmse")
    fs = vals(seeds, "regimes", name, "few_shot", mode, "rmse")
    return [100 * (1 - f / z) for z, f in zip(zs, fs, strict=False) if z]


def _main_table(doc: dict[str, Any]) -> list[str]:
    seeds, modes = doc["seeds"], doc["config"]["modes"]
    head = ("| regime | zero-shot RMSE | " + " | ".join(
        f"few-shot RMSE ({m})" for m in modes) + " | R² (few-shot, " + modes[-1] +
        ") | improvement % (" + modes[-1] + ") | paper: zero → few (R², %) |")
    lines = [head, "|" + "---|" * (5 + len(modes))]
    p = PAPER["wood__standard"]
    lines.append(f"| wood × standard (train domain) | {ms(vals(seeds, 'baseline', 'rmse'))} | "
                 + " | ".join("–" for _ in modes)
                 + f" | {ms(vals(seeds, 'baseline', 'r2'), 3)} | – | {p[0]} → – ({p[2]}) |")
    for name in ORDER[1:]:
        if not any(name in s["regimes"] for s in seeds):
            continue
        zs = vals(seeds, "regimes", name, "zero_shot", "rmse")
        few = [ms(vals(seeds, "regimes", name, "few_shot", m, "rmse")) for m in modes]
        last = modes[-1]
        imp = improvements(seeds, name, last)
        r2 = vals(seeds, "regimes", name, "few_shot", last, "r2")
        p = PAPER[name]
        lines.append(f"| {name.replace('__', ' × ')} | {ms(zs)} | " + " | ".join(few)
                     + f" | {ms(r2, 3)} | {ms(imp)} | {p[0]} → {p[1]} ({p[2]}, {p[3]} %) |")
    ret = vals(seeds, "retained", "rmse")
    ident = all(s["retained"]["bit_identical"] for s in seeds)
    lines.append(f"| wood × standard, retained after all adaptations | – | {ms(ret)} "
                 + "| – " * (len(modes) - 1)
                 + f"| {ms(vals(seeds, 'retained', 'r2'), 3)} | "
                 f"{'bit-identical (asserted)' if ident else 'CHANGED'} | "
                 f"{PAPER_RETAINED[0]} ± {PAPER_RETAINED[1]} ({PAPER_RETAINED[2]}) |")
    return lines


def _refs_table(doc: dict[str, Any]) -> list[str]:
    seeds = doc["seeds"]
    lines = ["| regime | few-shot z (ours) | full fine-tune, own regime | full fine-tune, "
             "wood × standard after | oracle (in-domain) |", "|---|---|---|---|---|"]
    for name in ORDER[1:]:
        if not any(name in s["regimes"] for s in seeds):
            continue
        cells = [ms(vals(seeds, "regimes", name, *path)) for path in (
            ("few_shot", "z", "rmse"), ("finetune", "rmse"), ("finetune", "wood_rmse"),
            ("oracle", "rmse"))]
        lines.append(f"| {name.replace('__', ' × ')} | " + " | ".join(cells) + " |")
    lines.append(f"| wood × standard (frozen backbone, retained) | "
                 f"{ms(vals(seeds, 'retained', 'rmse'))} | – | – | – |")
    return lines


def _sweep_table(doc: dict[str, Any]) -> list[str]:
    seeds, ks = doc["seeds"], [str(k) for k in doc["config"]["k_sweep"]]
    lines = ["| regime | mode | " + " | ".join(f"K={k}" for k in ks) + " |",
             "|---|---|" + "---|" * len(ks)]
    for name in ORDER[1:]:
        for m in doc["config"]["modes"]:
            cells = [ms(vals(seeds, "regimes", name, "sweep", m, k)) for k in ks]
            if any(v != "–" for v in cells):
                lines.append(f"| {name.replace('__', ' × ')} | {m} | " + " | ".join(cells) + " |")
    return lines


def _extras(doc: dict[str, Any]) -> list[str]:
    seeds, cfg = doc["seeds"], doc["config"]
    seg = ms(vals(seeds, "selection", "segment_accuracy", scale=100))
    tri = ms(vals(seeds, "selection", "trial_accuracy", scale=100))
    lines = [f"- Label-free context selection from {cfg['selection_seconds']:g} s of robot "
             f"states (contact segments, no FSR): {seg} % of segments and "
             f"{tri} % of trials pick their own regime's context "
             f"(chance {100 / max(len(seeds[0]['selection']['ood_auroc']), 1):.1f} %).",
             "- OOD flag (distance to the nearest bank context), each regime held out of the "
             "bank in turn, AUROC:"]
    names = sorted({n for s in seeds for n in s["selection"]["ood_auroc"]})
    lines += [f"  - {n.replace('__', ' × ')}: "
              f"{ms(vals(seeds, 'selection', 'ood_auroc', n), 2)}"
              for n in names]
    lines.append(f"- Conformal interval at {100 * (1 - cfg['alpha']):.0f} % nominal "
                 "(leave-one-trial-out support residuals; baseline: half the validation "
                 "trials), half-width and coverage on test trials:")
    lines.append(f"  - wood × standard: ±{ms(vals(seeds, 'baseline', 'interval'))} ADC, "
                 f"coverage {ms(vals(seeds, 'baseline', 'coverage', scale=100))} %")
    for name in ORDER[1:]:
        for m in cfg["modes"]:
            w = vals(seeds, "regimes", name, "few_shot", m, "interval")
            if w:
                c = vals(seeds, "regimes", name, "few_shot", m, "coverage", scale=100)
                lines.append(f"  - {name.replace('__', ' × ')} ({m}): ±{ms(w)} ADC, "
                             f"coverage {ms(c)} %")
    secs = [r["few_shot"][m]["seconds"] for s in seeds for r in s["regimes"].values()
            for m in cfg["modes"]]
    if secs:
        lines.append(f"- Adaptation wall-clock (encoding of K={cfg['k']} trials + L-BFGS fit, "
                     f"from the ONNX artifacts): median {np.median(secs):.3f} s, max "
                     f"{max(secs):.3f} s.")
    return lines


def _gated_table(doc: dict[str, Any]) -> list[str]:
    """What a validation-gated job serves (runtime.adapt.adapt_context, mode auto)."""
    seeds = doc["seeds"]
    if not any("gated" in r for s in seeds for r in s["regimes"].values()):
        return ["(not measured in this run: `python -m training.tables.table4_gate` adds it)"]
    lines = ["| regime | zero-shot | served after the gate | accepted (z / z+readout) "
             "| rejected | served worse than zero-shot |", "|---|---|---|---|---|---|"]
    worse_all = total = 0
    for name in [n for n in ORDER if any(n in s["regimes"] for s in seeds)]:
        rows = [s["regimes"][name]["gated"] for s in seeds
                if "gated" in s["regimes"].get(name, {})]
        if not rows:
            continue
        acc = [r for r in rows if r["decision"] == "accepted"]
        worse = sum(r["rmse"] > r["zero_shot_rmse"] for r in rows)
        worse_all, total = worse_all + worse, total + len(rows)
        lines.append(
            f"| {name.replace('__', ' × ')} | {ms([r['zero_shot_rmse'] for r in rows])} | "
            f"{ms([r['rmse'] for r in rows])} | {len(acc)} "
            f"({sum(r['mode'] == 'z' for r in acc)} / {sum(r['mode'] != 'z' for r in acc)}) | "
            f"{len(rows) - len(acc)} | {worse} |")
    return [*lines, "", f"Gated adaptation (leave-one-trial-out on the support trials, mode "
            f"`auto`, the service's default margin): served worse than zero-shot in "
            f"{worse_all} of {total} seed × regime pairs. A rejected job serves z₀."]


def _provenance(doc: dict[str, Any]) -> list[str]:
    """Name the benchmark protocol and the pretraining recipe the table was made with."""
    line = protocol_line(doc)
    pre = doc["config"].get("pretrain", {})
    keys = ("init_from", "stage", "formulation", "head_norm", "model", "T", "labels_per_window",
            "lr", "window_batch", "windows_per_epoch", "max_epochs", "patience",
            "inner_val_fraction", "max_minutes", "budget_clock")
    recipe = ", ".join(f"{k}={pre[k]}" for k in keys if k in pre)
    runs = "; ".join(f"seed {s['seed']}: {s['pretrain'].get('epoch', '?')} epoch(s), "
                     f"{s['pretrain'].get('seconds', float('nan')):.0f} s, inner-split RMSE "
                     f"{s['pretrain'].get('best_val_rmse_adc', float('nan')):.1f}"
                     for s in doc["seeds"] if isinstance(s.get("pretrain"), dict))
    return [line, f"Backbone recipe: `training/film_train.py` `film_recipe()` — "
            f"{recipe or 'not recorded'} (early stopping on an inner split of the training "
            "trials; the validation and test trials are only scored).",
            *([f"Pretraining: {runs}."] if runs else [])]


def write_report(doc: dict[str, Any], out: Path) -> Path:
    """Write table4.md (and PNG figures) from a table4.json document."""
    cfg = doc["config"]
    md = ["# Table IV — context adaptation across nine regimes (SIMULATED data)", "",
          "All numbers below are measured on the **simulated** benchmark "
          f"(`{doc.get('data', '?')}`, manifest digest `{doc['data_digest'][:12]}`), not on "
          "the paper's robot. The paper's numbers are shown beside ours for reference only.",
          "", f"Command: `{doc.get('command', 'run_table4(...)')}`", "",
          f"Seeds: {len(doc['seeds'])} ({', '.join(str(s['seed']) for s in doc['seeds'])}); "
          f"K = {cfg['k']} support trials; modes: {', '.join(cfg['modes'])}; RMSE in ADC "
          "(mean ± std over seeds); predictions streamed through whole trials.", "",
          *_provenance(doc), "",
          "## Table IV", "", *_main_table(doc), "",
          "## What the service would serve: the validation gate", "", *_gated_table(doc), "",
          "## Reference rows (not in the paper)", "", *_refs_table(doc), "",
          "## Support-size sweep (test RMSE, ADC)", "", *_sweep_table(doc), "",
          "## Beyond the paper", "", *_extras(doc), "", *doc.get("notes", []), ""]
    try:
        _figures(doc, out)
        md += ["![Table IV](table4.png)", "", "![K sweep](table4_sweep.png)", ""]
    except ImportError:  # matplotlib is a core dependency; this only guards odd installs
        pass
    path = out / "table4.md"
    path.write_text("\n".join(md))
    return path


def _figures(doc: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seeds, modes = doc["seeds"], doc["config"]["modes"]
    names = [n for n in ORDER[1:] if any(n in s["regimes"] for s in seeds)]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(10, 4))
    series: list[tuple[str, tuple[str, ...]]] = [("zero-shot", ("zero_shot", "rmse"))]
    series += [(f"few-shot {m}", ("few_shot", m, "rmse")) for m in modes]
    width = 0.8 / (len(series) + 1)
    for i, (label, path) in enumerate(series):
        got = [vals(seeds, "regimes", n, *path) for n in names]
        ax.bar(x + i * width, [np.mean(v) for v in got], width,
               yerr=[np.std(v) for v in got], label=label + " (sim)")
    ax.scatter(x + len(series) * width, [PAPER[n][1] or np.nan for n in names], marker="x",
               color="k", label="paper few-shot")
    ax.set_xticks(x + width * len(series) / 2, [n.replace("__", "\n") for n in names])
    ax.set_ylabel("test RMSE (ADC)")
    ax.set_title("Table IV on simulated data: zero-shot vs few-shot")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "table4.png", dpi=120)
    plt.close(fig)
    fig, axes = plt.subplots(1, len(modes), figsize=(5 * len(modes), 4), squeeze=False)
    ks = doc["config"]["k_sweep"]
    for ax, m in zip(axes[0], modes, strict=True):
        for n in names:
            means = [float(np.mean(v)) if (v := vals(seeds, "regimes", n, "sweep", m, str(k)))
                     else np.nan for k in ks]
            ax.plot(ks, means, marker="o", label=n.replace("__", " × "))
        ax.set_xlabel("support trials K")
        ax.set_ylabel("test RMSE (ADC)")
        ax.set_title(f"support-size sweep, mode {m} (sim)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "table4_sweep.png", dpi=120)
    plt.close(fig)
