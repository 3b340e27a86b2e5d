"""Summary and Markdown of the real-data Table IV (training/tables/real_table4.py)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from training.tables.real_report import HEADER

METHODS = ("zero_shot", "affine", "z", "z+readout", "served")
LABELS = {"zero_shot": "zero-shot (z₀)", "affine": "affine recalibration", "z": "z only",
          "z+readout": "z + readout", "served": "what the gate serves",
          "finetune": "full fine-tune"}


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else float("nan")


def summarise(doc: dict[str, Any]) -> dict[str, Any]:
    """Return per-condition means over seeds × draws, the K curves and the criteria."""
    k = str(doc["config"]["k"])
    seeds = doc["seeds"]
    base = _mean([s["base"]["rmse"] for s in seeds])
    conds = list(seeds[0]["conditions"])
    per: dict[str, dict[str, float]] = {}
    accepted = worse = draws = 0
    for c in conds:
        rows = [s["conditions"][c] for s in seeds if c in s["conditions"]]
        draw = [d for r in rows for d in r["by_k"][k]]
        per[c] = {m: _mean([d[m] for d in draw]) for m in METHODS}
        per[c]["zero_shot"] = _mean([r["zero_shot"] for r in rows])
        ft = [r["finetune"] for r in rows if "finetune" in r]
        if ft:
            per[c]["finetune"] = _mean([f["rmse"] for f in ft])
            per[c]["finetune_base_after"] = _mean([f["base_rmse_after"] for f in ft])
        ceil = [r["ceiling"] for r in rows if "ceiling" in r]
        if ceil:
            per[c]["ceiling"] = _mean([x["rmse"] for x in ceil])
            if all("per_stop_rmse" in x for x in ceil):
                per[c]["ceiling_per_stop"] = _mean([x["per_stop_rmse"] for x in ceil])
        per[c]["accepted"] = sum(d["decision"] == "accepted" for d in draw)
        per[c]["draws"] = len(draw)
        for d in draw:
            draws += 1
            if d["decision"] == "accepted":
                accepted += 1
                worse += d["served"] > d["zero_shot"]
    ks = sorted({int(x) for s in seeds for r in s["conditions"].values() for x in r["by_k"]})
    curves = {LABELS[m]: {kk: _mean([_mean([d[m] for s in seeds for d in
                                            s["conditions"][c]["by_k"][str(kk)]])
                                     for c in conds]) for kk in ks}
              for m in ("affine", "z", "z+readout", "served")}
    curves[LABELS["zero_shot"]] = {kk: _mean([per[c]["zero_shot"] for c in conds]) for kk in ks}
    served_mean = _mean([per[c]["served"] for c in conds])
    return {
        "base": base, "per_condition": per, "curves": curves, "k": int(k),
        "beats_z0": sum(per[c]["served"] < per[c]["zero_shot"] for c in conds),
        "beats_affine": sum(per[c]["served"] < per[c]["affine"] for c in conds),
        "n_conditions": len(conds), "accepted": accepted, "draws": draws,
        "accepted_worse_than_z0": worse, "served_mean": served_mean,
        "served_over_base": served_mean / base if base else float("nan"),
        "bit_identical": all(s["retained"]["bit_identical"] for s in seeds),
    }


def _short(key: str) -> str:
    return key.split("condition=")[-1] if "condition=" in key else key


def write_table4(doc: dict[str, Any], out: Path) -> Path:
    """Write table4.md and its figures; return the Markdown path."""
    from training.tables.real_figures import condition_figure, k_figure

    s = summarise(doc)
    schema = doc["schema"]
    unit = schema["label"]["unit"]
    cfg = doc["config"]
    source = f"schema `{schema['name']}`: {schema.get('description', '')}"
    per = s["per_condition"]
    has_ft = any("finetune" in v for v in per.values())
    cols = [*METHODS, *(["finetune"] if has_ft else [])]
    lines = ["# Table IV on real recordings", "", HEADER.format(source=source), "",
             f"Backbone trained on the base condition only ({len(doc['seeds'])} seeds); each "
             f"shifted condition's trials split once into held-out test trials "
             f"({cfg['test_fraction']:.0%}, stratified over the grid) and a pool; K support "
             f"trials drawn {cfg['draws']} times per seed from the pool. RMSE in {unit} on the "
             f"held-out trials, mean over seeds × draws, K = {s['k']}.", "",
             f"Command: `{doc['command']}`", "",
             "| Condition | " + " | ".join(LABELS[c] for c in cols) + " | gate accepted |",
             "|---|" + "---|" * (len(cols) + 1)]
    for c, v in per.items():
        cells = [f"{v[m]:.2f}" for m in cols]
        lines.append(f"| {_short(c)} | " + " | ".join(cells)
                     + f" | {v['accepted']}/{v['draws']} |")
    lines.append(f"| **mean of {s['n_conditions']}** | "
                 + " | ".join(f"{np.mean([v[m] for v in per.values()]):.2f}" for m in cols)
                 + " | – |")
    lines += ["", f"Base condition, held out (FiLM backbone at z₀, ONNX Runtime): "
              f"{s['base']:.2f} {unit}; after every adaptation its predictions are "
              f"{'bit-identical' if s['bit_identical'] else 'CHANGED'} in every seed.", "",
              "## Against the issue's lines", "",
              f"- what the gate serves beats z₀ in **{s['beats_z0']} of {s['n_conditions']}** "
              "conditions (mean over seeds × draws)",
              f"- … and the affine recalibration in **{s['beats_affine']} of "
              f"{s['n_conditions']}**",
              f"- accepted contexts worse than z₀ on the held-out trials: "
              f"**{s['accepted_worse_than_z0']}** of {s['accepted']} accepted "
              f"({s['draws']} jobs)",
              f"- mean served RMSE over the conditions {s['served_mean']:.2f} {unit} = "
              f"**{s['served_over_base']:.2f} ×** the base condition's held-out RMSE"]
    if all("ceiling" in v for v in per.values()):
        ceil = np.mean([v["ceiling"] for v in per.values()])
        lines += ["", "## What any context of this backbone can reach", "",
                  "z + readout fitted on *all* of a condition's trials and scored on them (in "
                  "sample): no few-shot context can beat it. Where a condition's folder holds "
                  "several jaw stop positions, the same fitted per stop position.", "",
                  "| Condition | all trials | per stop position |", "|---|---|---|"]
        for c, v in per.items():
            stop = f"{v['ceiling_per_stop']:.2f}" if "ceiling_per_stop" in v else "–"
            lines.append(f"| {_short(c)} | {v['ceiling']:.2f} | {stop} |")
        lines.append(f"| **mean** | {ceil:.2f} ({ceil / s['base']:.2f} × base) | – |")
    if has_ft:
        after = np.mean([v["finetune_base_after"] for v in per.values() if "finetune" in v])
        lines.append(f"- full fine-tuning on the same support trials: base condition after it "
                     f"{after:.2f} {unit} (forgetting; the FiLM backbone keeps "
                     f"{s['base']:.2f})")
    lines += ["", "## Against the support size", "",
              "| K | " + " | ".join(s["curves"]) + " |", "|---|" + "---|" * len(s["curves"])]
    for kk in sorted(next(iter(s["curves"].values()))):
        lines.append(f"| {kk} | " + " | ".join(f"{v[kk]:.2f}" for v in s["curves"].values())
                     + " |")
    lines += ["", "![RMSE per condition](conditions.png)", "",
              "![RMSE against K](k_sweep.png)", ""]
    condition_figure({_short(c): {LABELS[m]: v[m] for m in cols} for c, v in per.items()},
                     s["base"], out / "conditions.png", unit=unit)
    k_figure(s["curves"], s["base"], out / "k_sweep.png", unit=unit)
    path = out / "table4.md"
    path.write_text("\n".join(lines) + "\n")
    return path
