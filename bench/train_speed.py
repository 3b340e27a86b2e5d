"""Training speed of the baseline LSTM: the shared window recipe vs the naive window loop.

Same run, same data, same machine. Trains the LSTM with the recipe every architecture
uses (``formulation="windows"``: windows of T + K from random training trials, a loss on
the last K steps) to convergence (early stopping on the inner split of the training
trials, capped at --minutes-efficient), then the naive loop (one window of T recomputed
from a zero state per label) for --minutes-naive, and optionally TBPTT (--tbptt). Every
epoch the held-out validation trials are scored for the record only (that time is not
counted and nothing is decided on it). Reports when each run first came within 5 % of
the recipe's final held-out RMSE, and the same-run throughput ratio.

    nice python bench/train_speed.py --data DIR [--out results/speed.json]
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from training.data import load_splits
from training.trainer import EpochLog, TrainConfig, train


def heldout(h: EpochLog) -> float:
    """Return the epoch's held-out validation RMSE (scored for the record only)."""
    return math.nan if h.heldout_rmse_adc is None else h.heldout_rmse_adc


def first_within(history: list[EpochLog], target: float) -> float | None:
    """Return the training seconds at which the held-out RMSE first was ≤ target."""
    return next((h.seconds for h in history if heldout(h) <= target), None)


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
    ap.add_argument("--tbptt", action="store_true", help="Also train the TBPTT formulation.")
    ap.add_argument("--out", type=Path, default=None, help="Write the numbers as JSON.")
    args = ap.parse_args()
    console = Console()
    if not (args.data / "manifest.json").exists():
        raise SystemExit(f"no benchmark at {args.data}: `tipforce simulate --out {args.data}`")
    splits = load_splits(args.data)
    runs: dict[str, dict[str, Any]] = {}
    configs = {
        "recipe": TrainConfig(arch="lstm", seed=args.seed, T=args.T,
                              max_minutes=args.minutes_efficient, score_heldout=True),
        "naive": TrainConfig(arch="lstm", seed=args.seed, T=args.T, max_epochs=10_000,
                             patience=10_000, formulation="naive", windows_per_epoch=10_000,
                             window_batch=256, train_stride=1, max_minutes=args.minutes_naive,
                             score_heldout=True),
    }
    if args.tbptt:
        configs["tbptt"] = TrainConfig(arch="lstm", seed=args.seed, T=args.T, max_epochs=200,
                                       patience=8, formulation="tbptt",
                                       max_minutes=args.minutes_efficient, score_heldout=True)
    for name, cfg in configs.items():
        console.print(f"training {name} …")
        res = train(splits, cfg, progress=True)
        best = res.history[res.best_epoch - 1]
        runs[name] = {"config": asdict(cfg), "history": [asdict(h) for h in res.history],
                      "final_rmse": heldout(best), "best_epoch": res.best_epoch,
                      "best_rmse": min(heldout(h) for h in res.history),
                      "seconds": res.history[-1].seconds, "throughput": throughput(res.history)}
    eff, nai = runs["recipe"], runs["naive"]
    final = eff["final_rmse"]
    target = 1.05 * final
    hist = {k: [EpochLog(**h) for h in v["history"]] for k, v in runs.items()}
    t_eff, t_nai = first_within(hist["recipe"], target), first_within(hist["naive"], target)
    budget = 60 * args.minutes_naive
    eff_at_budget = min((heldout(h) for h in hist["recipe"] if h.seconds <= budget),
                        default=math.nan)
    summary = {
        "final_rmse_recipe": final, "target_rmse": target,
        "seconds_to_target_recipe": t_eff, "seconds_to_target_naive": t_nai,
        "meets_5_minute_target": t_eff is not None and t_eff <= 300,
        "best_rmse_naive_in_budget": nai["best_rmse"],
        "best_rmse_recipe_in_same_budget": eff_at_budget,
        "throughput_ratio": eff["throughput"] / nai["throughput"],
    }
    table = Table(title=f"LSTM training, T={args.T}, seed {args.seed} (same run, simulated data)")
    for col in ("formulation", "labelled samples/s", "final held-out RMSE (ADC)",
                "time to ≤ 1.05×recipe final", "train s"):
        table.add_column(col)
    for name, run in runs.items():
        t = first_within(hist[name], target)
        table.add_row(name, f"{run['throughput']:,.0f}", f"{run['final_rmse']:.2f}",
                      "not reached" if t is None else f"{t:.0f} s", f"{run['seconds']:.0f}")
    console.print(table)
    console.print(f"throughput ratio recipe/naive: {summary['throughput_ratio']:.1f}×; "
                  f"recipe within 5 % of its final RMSE ({final:.2f}) after "
                  f"{'—' if t_eff is None else f'{t_eff:.0f} s'} "
                  f"({'meets' if summary['meets_5_minute_target'] else 'MISSES'} the 5-min "
                  f"target); in the naive run's {args.minutes_naive:g} min the recipe "
                  f"reached {eff_at_budget:.2f} vs naive {nai['best_rmse']:.2f}.")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"summary": summary, "runs": runs}, indent=1) + "\n")


if __name__ == "__main__":
    main()
