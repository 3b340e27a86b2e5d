"""A calibration's ``report.json`` and ``report.md`` (with a plot of one held-out trial)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from physics.trial import Trial

if TYPE_CHECKING:
    from training.calibrate.config import Calibration

SCHEMA = "tipforce.calibration/1"
#: The five rows issue #30 names, in the order the table shows them.
REQUIRED = ("nominal_z0", "nominal_adapted", "calibrated_z0", "calibrated_adapted", "real_only")


def to_json(cal: Calibration) -> dict[str, Any]:
    """Return the report.json document."""
    sim = cal.simulator
    order = {n: i for i, n in enumerate(REQUIRED)}
    rows = sorted(cal.rows, key=lambda r: order.get(r.name, len(order)))
    return {
        "schema": SCHEMA,
        "data": "real recordings (as given); every other figure is on the calibrated "
                "simulator's trials",
        "regime": {"surface": sim.surface, "tool": sim.tool},
        "k_support": len(cal.support),
        "support": cal.support,
        "test": cal.test,
        "effects": sim.effects,
        "uncertain_effects": sim.uncertain,
        "twin_effects": sim.twin_effects,
        "parameters": sim.parameter_rows(),
        "simulator": {"set": sim.overrides, "effects": sim.switches, "dropped": sim.dropped,
                      "replay_holdout_rmse": sim.replay_rmse},
        "rows": [r.as_row() for r in rows],
        "training": cal.training,
        "seconds": {k: round(v, 1) for k, v in cal.seconds.items()},
        "config": cal.config.record(),
    }


def _md_table(rows: list[dict[str, Any]]) -> list[str]:
    base = next((r["test_rmse"] for r in rows if r["name"] == "nominal_adapted"), None)
    out = ["| row | held-out RMSE [ADC] | vs nominal_adapted | how |", "|---|---:|---:|---|"]
    for r in rows:
        ratio = f"{r['test_rmse'] / base:.2f}×" if base else "–"
        out.append(f"| `{r['name']}` | {r['test_rmse']:.2f} | {ratio} | {r['how']} |")
    return out


def to_markdown(doc: dict[str, Any], plot: str | None) -> str:
    """Return report.md from the report.json document."""
    reg = doc["regime"]
    lines = [f"# Calibration: {reg['surface']} × {reg['tool']}", "",
             f"Scored on {len(doc['test'])} held-out **real** recordings; K = "
             f"{doc['k_support']} support recordings calibrated the simulator and adapted the "
             "contexts. Training and re-adaptation used the calibrated simulator's trials.",
             "", *_md_table(doc["rows"]), ""]
    eff = doc["effects"]
    lines += ["## Missing effects", "",
              ("none beyond what the nominal simulator's own trials show" if not eff else
               ", ".join(f"`{e['effect']}` ({e['model']}, confidence {e['confidence']})"
                         for e in eff)), ""]
    lines += ["## Parameters", "", "| parameter | nominal | calibrated | kept | from |",
              "|---|---:|---:|---|---|"]
    for p in doc["parameters"]:
        nominal = "–" if p["nominal"] is None else f"{p['nominal']:.4g}"
        flag = " (outside the literature range)" if p.get("outside_range") else ""
        lines.append(f"| `{p['name']}` | {nominal} | {p['calibrated']:.4g}{flag} | "
                     f"{'yes' if p['kept'] else 'no'} | {p['source']} |")
    if doc["simulator"]["dropped"]:
        lines += ["", "Patch steps dropped (the nominal twin needs them too): " + ", ".join(
            f"`{d['name']}`" for d in doc["simulator"]["dropped"])]
    lines += ["", "## Time", "", ", ".join(f"{k} {v:.0f} s" for k, v in doc["seconds"].items())]
    if plot:
        lines += ["", f"![a held-out trial under each row]({plot})"]
    return "\n".join(lines) + "\n"


def plot_trial(path: Any, trial: Trial, rows: Sequence[Any], index: int = 0) -> None:
    """Plot one held-out trial's FSR reading against each row's estimate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = trial.frame["t"].to_numpy(np.float64)
    fig, ax = plt.subplots(figsize=(10, 4.8))
    ax.plot(t, trial.frame["fsr"].to_numpy(np.float64), color="black", lw=1.6,
            label="recorded FSR")
    for r in rows:
        if r.name in REQUIRED:  # the other rows are in the table; five lines stay readable
            ax.plot(t, r.predictions[index], lw=0.9, alpha=0.85,
                    label=f"{r.name} ({r.per_trial[index]:.1f} ADC)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("FSR [ADC]")
    ax.set_title(f"held-out real trial {trial.meta.get('trial_id', index)}")
    ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(cal: Calibration, test: Sequence[Trial]) -> dict[str, Any]:
    """Write report.json, report.md and the plot under the calibration's folder."""
    out = cal.config.out
    doc = to_json(cal)
    (out / "report.json").write_text(json.dumps(doc, indent=2, default=float) + "\n")
    plot = "heldout_trial.png"
    plot_trial(out / plot, test[0], [r for r in cal.rows])
    (out / "report.md").write_text(to_markdown(doc, plot))
    return doc
