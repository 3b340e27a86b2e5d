"""LayerNorm or BatchNorm in the FiLM head: which lets z correct a regime's gain better?

Issue #14 item 4. FiLM scales the LSTM state (h̃ = γ(z) ⊙ h + β(z)) *before* the head
Linear → norm → ReLU → Linear. A LayerNorm renormalises every sample across its 32
features, so a uniform gain in γ is divided out again; a BatchNorm uses running
statistics at inference and passes it on. This study pretrains one FiLM backbone per
choice with the shared recipe (same seed, data and budget), fits z alone on each shifted
regime's support trials (head frozen, L-BFGS on cached stream features) and compares the
**support-set** RMSE: the decision uses nothing else. The held-out validation RMSE under
z₀ and the test RMSE of the fitted z are recorded beside it for information only.

    nice python -m training.tables.head_norm_study --data DIR --out docs/results/adaptation \
        [--minutes 6] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from physics.dataset import Dataset
from physics.trial import BASELINE, regime_name
from training.config import TrainConfig
from training.data import Splits, TrialData, load_splits, prepare
from training.film import FiLMModel
from training.film_train import film_recipe, pretrain_film, val_mse

log = logging.getLogger(__name__)
BASE = regime_name(*BASELINE)


@torch.no_grad()
def stream_features(model: FiLMModel, trials: list[TrialData], stride: int
                    ) -> tuple[torch.Tensor, torch.Tensor]:
    """Return the context-free features (N, d_h) and labels (N,) at every stride-th label."""
    feats, ys = [], []
    for tr in trials:
        f, _ = model.features(torch.from_numpy(tr.x).unsqueeze(0))
        t = tr.labelled[::stride]
        feats.append(f[0, t])
        ys.append(torch.from_numpy(tr.y[t]))
    return torch.cat(feats), torch.cat(ys)


def fit_z(model: FiLMModel, feats: torch.Tensor, y: torch.Tensor, *, steps: int = 60
          ) -> torch.Tensor:
    """Fit z alone (everything else frozen) to the support features by L-BFGS from z₀."""
    z = model.z0.detach().clone().requires_grad_(True)
    opt = torch.optim.LBFGS([z], lr=1.0, max_iter=steps, line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        opt.zero_grad()
        loss = ((model.head_with(feats, z) - y) ** 2).mean()
        loss.backward()  # type: ignore[no-untyped-call]
        return loss

    opt.step(closure)  # type: ignore[no-untyped-call]
    return z.detach()


@torch.no_grad()
def rmse_adc(model: FiLMModel, feats: torch.Tensor, y: torch.Tensor, z: torch.Tensor | None,
             y_std: float) -> float:
    """Return the RMSE in ADC of the head under context z on cached features."""
    err = (model.head_with(feats, z) - y).double()
    return float(torch.sqrt((err ** 2).mean())) * y_std


def study_one(splits: Splits, ds: Dataset, cfg: TrainConfig, stride: int
              ) -> dict[str, Any]:
    """Pretrain one backbone and adapt z on every shifted regime; return the numbers."""
    start = time.perf_counter()
    model, history = pretrain_film(splits, cfg)
    for p in model.parameters():
        p.requires_grad_(False)
    y_std = splits.norm.y_std
    out: dict[str, Any] = {
        "head_norm": cfg.model["head_norm"], "train_seconds": time.perf_counter() - start,
        "epochs": len(history), "inner_rmse_adc": min(h["val_rmse_adc"] for h in history),
        "val_rmse_adc_z0": math.sqrt(val_mse(model, splits.val)) * y_std, "regimes": {}}
    for regime in [r for r in ds.regimes() if r != BASE]:
        surface, tool = regime.split("__")
        rows = {}
        for split in ("support", "test"):
            entries = ds.select(surface=surface, tool=tool, split=split)
            trials = prepare(ds.load(entries), [e.file for e in entries], splits.features,
                             splits.norm)
            rows[split] = stream_features(model, trials, stride)
        (fs, ys), (ft, yt) = rows["support"], rows["test"]
        z = fit_z(model, fs, ys)
        out["regimes"][regime] = {
            "support_rmse_z0": rmse_adc(model, fs, ys, None, y_std),
            "support_rmse_z": rmse_adc(model, fs, ys, z, y_std),
            "test_rmse_z0": rmse_adc(model, ft, yt, None, y_std),
            "test_rmse_z": rmse_adc(model, ft, yt, z, y_std)}
        log.info("%s %s: support %.1f → %.1f ADC", cfg.model["head_norm"], regime,
                 out["regimes"][regime]["support_rmse_z0"],
                 out["regimes"][regime]["support_rmse_z"])
    sup = [r["support_rmse_z"] for r in out["regimes"].values()]
    out["mean_support_rmse_z"] = float(np.mean(sup))
    out["mean_support_gain"] = float(np.mean(
        [1 - r["support_rmse_z"] / r["support_rmse_z0"] for r in out["regimes"].values()]))
    return out


def decide(results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Pick the head whose fitted z gives the lower mean support RMSE (support error only)."""
    ln, bn = results["layer"], results["batch"]
    wins = sum(bn["regimes"][r]["support_rmse_z"] < ln["regimes"][r]["support_rmse_z"]
               for r in ln["regimes"])
    choice = "batch" if bn["mean_support_rmse_z"] < ln["mean_support_rmse_z"] else "layer"
    return {"choice": choice, "batch_wins_regimes": int(wins), "n_regimes": len(ln["regimes"]),
            "rule": "lower mean support-set RMSE of the z-only fit over the 8 shifted regimes"}


def write_report(doc: dict[str, Any], out: Path) -> Path:
    """Write head_norm.json and head_norm.md."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "head_norm.json").write_text(json.dumps(doc, indent=1) + "\n")
    ln, bn, d = doc["results"]["layer"], doc["results"]["batch"], doc["decision"]
    lines = [
        "# FiLM head: LayerNorm or BatchNorm (issue #14, item 4)", "",
        "> **Simulated data** (tipforce simulator, `paper` protocol). One seed, one "
        "backbone per choice: a small study, not a table.", "",
        f"Command: `{doc['command']}`", "",
        f"Data: `{doc['data']}` (manifest digest `{doc['data_digest'][:12]}`). Both "
        f"backbones: `film_recipe()` {doc['recipe']} (the shared window recipe), seed "
        f"{doc['seed']}. z alone fitted by L-BFGS on every {doc['stride']}th labelled sample "
        "of the 5 support trials (stream features), everything else frozen.", "",
        f"**Decision (support-set error only): `{d['choice']}`** — rule: {d['rule']}; "
        f"BatchNorm lower in {d['batch_wins_regimes']} of {d['n_regimes']} regimes.", "",
        "| regime | LN support z₀ → z | BN support z₀ → z | LN test z₀ → z | BN test z₀ → z |",
        "|---|---|---|---|---|"]
    for r in ln["regimes"]:
        a, b = ln["regimes"][r], bn["regimes"][r]
        lines.append(f"| {r} | {a['support_rmse_z0']:.1f} → {a['support_rmse_z']:.1f} | "
                     f"{b['support_rmse_z0']:.1f} → {b['support_rmse_z']:.1f} | "
                     f"{a['test_rmse_z0']:.1f} → {a['test_rmse_z']:.1f} | "
                     f"{b['test_rmse_z0']:.1f} → {b['test_rmse_z']:.1f} |")
    lines += [
        f"| **mean support after z** | **{ln['mean_support_rmse_z']:.1f}** | "
        f"**{bn['mean_support_rmse_z']:.1f}** | | |", "",
        "RMSE in ADC. The test columns (14 test trials per regime) are shown for "
        "information and were not used for the decision.", "",
        "| backbone | epochs | train s | inner-split RMSE | validation RMSE under z₀ |",
        "|---|---|---|---|---|",
        *[f"| {k} | {v['epochs']} | {v['train_seconds']:.0f} | {v['inner_rmse_adc']:.1f} | "
          f"{v['val_rmse_adc_z0']:.1f} |" for k, v in doc["results"].items()], "",
        "Timings on the shared 2-core machine under load from other work."]
    md = out / "head_norm.md"
    md.write_text("\n".join(lines) + "\n")
    return md


def main(argv: list[str] | None = None) -> None:
    """Run both backbones and write the report."""
    import shlex
    import sys

    ap = argparse.ArgumentParser(prog="python -m training.tables.head_norm_study")
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--minutes", type=float, default=6.0, help="pretraining budget per head")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stride", type=int, default=4)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    splits, ds = load_splits(args.data), Dataset(args.data)
    base = film_recipe(seed=args.seed, max_minutes=args.minutes)
    results = {norm: study_one(splits, ds, replace(base, model={"head_norm": norm}), args.stride)
               for norm in ("layer", "batch")}
    doc = {"command": "python -m training.tables.head_norm_study " + shlex.join(
        argv if argv is not None else sys.argv[1:]), "data": str(args.data),
        "data_digest": ds.digest, "seed": args.seed, "stride": args.stride,
        "recipe": {k: v for k, v in asdict(base).items() if k not in ("seed", "model")},
        "results": results, "decision": decide(results)}
    print(write_report(doc, args.out))


if __name__ == "__main__":
    main()
