"""Plot bench/stream_load.py results: server CPU per sample and p99 against robot count.

    python bench/stream_plot.py docs/results/streaming/workers1.json \
        docs/results/streaming/workers2.json --out docs/results/streaming/scaling.png

With ``--against``, each run (one 300-robot row per file) becomes a point of its ratio to
the engine alone and its p99, for two sets of runs side by side (the issue's target is
the box below 2× and 20 ms, and a point says how many frames were late):

    python bench/stream_plot.py docs/results/streaming/cy_after_*.json \
        --against docs/results/streaming/cy_before_*.json --out ratio_p99.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # after the backend


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", type=Path, nargs="+", help="--json files of stream_load.py")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--against", type=Path, nargs="+", default=None,
                    help="runs to compare with (ratio against p99, one point per run)")
    ap.add_argument("--labels", default="after,before", help="names of runs,against")
    args = ap.parse_args()
    if args.against:
        ratio_p99(args.runs, args.against, args.labels.split(","), args.out)
        return
    fig, (ax_cpu, ax_lat) = plt.subplots(1, 2, figsize=(10, 4))
    engine_drawn = False
    for path in args.runs:
        doc = json.loads(path.read_text())
        by_label: dict[str, list[dict[str, float]]] = {}
        for r in doc["socket"]:
            by_label.setdefault(r["strategy"], []).append(r)
        for label, rows in by_label.items():
            rows.sort(key=lambda r: r["robots"])
            n = [r["robots"] for r in rows]
            cpu = [1e6 * r["steady_cpu_s"] / r["steady_samples"] for r in rows]
            ax_cpu.plot(n, cpu, "o-", label=label)
            ax_lat.plot(n, [r["p99_ms"] for r in rows], "o-", label=label)
            for r in rows:
                if r["late"]:
                    ax_lat.annotate(f"{r['late']:,} late", (r["robots"], r["p99_ms"]),
                                    fontsize=7, xytext=(4, -10), textcoords="offset points")
        eng = sorted((e["robots"], e["cpu_us_per_sample"]) for e in doc["engine"]
                     if e["strategy"] == "batched")
        if not eng:  # --no-engine runs: the engine alone timed around each run instead
            eng = sorted({r["robots"]: sum(r["engine_us"]) / 2 for r in doc["socket"]
                          if r.get("engine_us")}.items())
        if eng and not engine_drawn:
            xs, ys = zip(*eng, strict=True)
            ax_cpu.plot(xs, ys, "k--", label="engine alone")
            ax_cpu.plot(xs, [2 * y for y in ys], "k:", label="2 × engine alone")
            engine_drawn = True
    ax_cpu.set(xlabel="robots (300 Hz, 10 samples a frame)", ylabel="server CPU µs per sample",
               title="CPU per sample (measured window)")
    ax_cpu.set_ylim(bottom=0)
    ax_lat.axhline(20, color="grey", lw=0.8, ls=":")
    ax_lat.set(xlabel="robots", ylabel="p99 latency, ms", title="p99 frame → estimates")
    for ax in (ax_cpu, ax_lat):
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle("Stream load on 2 cores, loopback, synthetic inputs", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print(args.out)


def ratio_p99(runs: list[Path], against: list[Path], labels: list[str], out: Path) -> None:
    """One point per run: server CPU per sample over the engine alone's, and p99."""
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for paths, label, marker in ((runs, labels[0], "o"), (against, labels[1], "s")):
        xs, ys = [], []
        for path in paths:
            for r in json.loads(path.read_text())["socket"]:
                engine = sum(r["engine_us"]) / 2  # timed right before and after the run
                xs.append(1e6 * r["steady_cpu_s"] / r["steady_samples"] / engine)
                ys.append(r["p99_ms"])
                ax.annotate(f"{r['late']:,} late", (xs[-1], ys[-1]), fontsize=7,
                            xytext=(4, 3), textcoords="offset points")
        ax.plot(xs, ys, marker, label=f"{label} ({len(xs)} runs)", alpha=0.8)
    ax.axvline(2, color="grey", lw=0.8, ls=":")
    ax.axhline(20, color="grey", lw=0.8, ls=":")
    ax.set(xlabel="server CPU per sample ÷ engine alone (same core, before/after the run)",
           ylabel="p99 frame → estimates, ms",
           title="300 robots at 300 Hz, one pinned core: target is below 2× and 20 ms")
    ax.title.set_fontsize(9)
    ax.set_xlim(left=1)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    print(out)


if __name__ == "__main__":
    main()
