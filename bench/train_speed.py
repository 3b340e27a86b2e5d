"""Training speed of the baseline LSTM: efficient (TBPTT streams) vs naive (per window).

Same run, same data, same machine: trains the efficient formulation to convergence
(early stopping, capped at --minutes-efficient), records when it first came within 5 %
of its final validation RMSE, then trains the naive formulation (every window of T
recomputed from a zero state) for --minutes-naive and reports both, with the ratios.

    nice python bench/train_speed.py --data /work/data/bench [--out results/speed.json]
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict
from pathlib import Path

from rich.console import Console
from rich.table import Table

from training.data import load_splits
from training.trainer import EpochLog, TrainConfig, train


def first_within(history: list[EpochLog], target: float) -> float | None:
    """Return the wall-clock seconds at which val RMSE first was ≤ target."""
    return next((h.seconds for h in history if h.val_rmse_adc <= target), None)


def throughput(history: list[EpochLog]) -> float:
    """Labelled samples back-propagated per second (validation time included)."""
    return sum(h.samples for h in history) / max(history[-1].seconds, 1e-9)


def main() -> None:
    """Run both formulations and print the comparison."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=Path("/work/data/bench"))
    ap.add_argument("--minutes-efficient", type=float, default=8.0)
    ap.add_argument("--minutes-naive", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--T", type=int, default=100)
    ap.add_argument("--out", type=Path, default=None, help="Write the numbers as JSON.")
    args = ap.parse_args()
    console = Console()
    if not (args.data / "manifest.json").exists():
        raise SystemExit(f"no benchmark at {args.data}: `tipforce simulate --out {args.data}`")
    splits = load_splits(args.data)
    runs = {}
    for name, cfg in {
        "efficient": TrainConfig(arch="lstm", seed=args.seed, T=args.T, max_epochs=200,
                                 patience=8, max_minutes=args.minutes_efficient),
        "naive": TrainConfig(arch="lstm", seed=args.seed, T=args.T, max_epochs=10_000,
                             patience=10_000, formulation="naive", windows_per_epoch=10_000,
                             train_stride=1, max_minutes=args.minutes_naive),
    }.items():
        console.print(f"training {name} …")
        res = train(splits, cfg, progress=True)
        runs[name] = {"config": asdict(cfg), "history": [asdict(h) for h in res.history],
                      "best_rmse": min(h.val_rmse_adc for h in res.history),
                      "seconds": res.history[-1].seconds, "throughput": throughput(res.history)}
    eff, nai = runs["efficient"], runs["naive"]
    final = eff["best_rmse"]
    target = 1.05 * final
    hist = {k: [EpochLog(**h) for h in v["history"]] for k, v in runs.items()}
    t_eff, t_nai = first_within(hist["efficient"], target), first_within(hist["naive"], target)
    budget = 60 * args.minutes_naive
    eff_at_budget = min((h.val_rmse_adc for h in hist["efficient"] if h.seconds <= budget),
                        default=math.nan)
    summary = {
        "final_rmse_efficient": final, "target_rmse": target,
        "seconds_to_target_efficient": t_eff, "seconds_to_target_naive": t_nai,
        "meets_5_minute_target": t_eff is not None and t_eff <= 300,
        "best_rmse_naive_in_budget": nai["best_rmse"],
        "best_rmse_efficient_in_same_budget": eff_at_budget,
        "throughput_ratio": eff["throughput"] / nai["throughput"],
    }
    table = Table(title=f"LSTM training, T={args.T}, seed {args.seed} (same run, simulated data)")
    for col in ("formulation", "labelled samples/s", "best val RMSE (ADC)", "time to ≤ 1.05×final",
                "wall (s)"):
        table.add_column(col)
    for name, run in runs.items():
        t = t_eff if name == "efficient" else t_nai
        table.add_row(name, f"{run['throughput']:,.0f}", f"{run['best_rmse']:.2f}",
                      "not reached" if t is None else f"{t:.0f} s", f"{run['seconds']:.0f}")
    console.print(table)
    console.print(f"throughput ratio efficient/naive: {summary['throughput_ratio']:.1f}×; "
                  f"efficient within 5 % of its final RMSE ({final:.2f}) after "
                  f"{'—' if t_eff is None else f'{t_eff:.0f} s'} "
                  f"({'meets' if summary['meets_5_minute_target'] else 'MISSES'} the 5-min "
                  f"target); in the naive run's {args.minutes_naive:g} min the efficient run "
                  f"reached {eff_at_budget:.2f} vs naive {nai['best_rmse']:.2f}.")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"summary": summary, "runs": runs}, indent=1) + "\n")


if __name__ == "__main__":
    main()
