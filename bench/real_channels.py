"""Which instrument channels transfer: absolute angles against encoder rates (real recordings).

Imports the shared da Vinci recordings twice (``--channels default``: encoder rates, input
torque, current, command; ``--channels all``: also the absolute angles), trains the FiLM
backbone on the base condition with one seed each, and prints a table: the base
condition's held-out RMSE under z₀, and the mean over the shifted conditions of z₀, of the
affine recalibration and of what the gate serves after K support trials — the real Table
IV's measurements (training/tables/real_table4.py), one seed, a few draws.

    python bench/real_channels.py --shared ../shared/data/real/mis-tool --work runs/channels
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
from pathlib import Path
from typing import Any

import numpy as np

from robotio.mistool_import import import_mis_tool
from training.tables.real_table4 import RealTable4Config, evaluate_seed


def run(shared: Path, work: Path, *, seed: int, k: int, draws: int, epochs: int) -> None:
    """Import, train and adapt for both channel sets; print one row each."""
    cfg = RealTable4Config(seeds=(seed,), ks=(k,), k=k, draws=draws, finetune_epochs=0)
    cfg = dataclasses.replace(cfg, pretrain=dataclasses.replace(cfg.pretrain,
                                                                max_epochs=epochs))
    rows = []
    for channels in ("default", "all"):
        data = work / f"data-{channels}"
        if not (data / "manifest.json").exists():
            import_mis_tool(shared, data, base="4", channels=channels)  # type: ignore[arg-type]
        doc = evaluate_seed(str(data), seed, cfg, work / f"model-{channels}")
        conds = list(doc["conditions"].values())

        def mean(key: str, conds: list[dict[str, Any]] = conds) -> float:
            return float(np.mean([np.mean([d[key] for d in c["by_k"][str(k)]]) for c in conds]))

        rows.append((channels, doc["base"]["rmse"], mean("zero_shot"), mean("affine"),
                     mean("served"), float(np.mean([c["ceiling"]["rmse"] for c in conds]))))
    print(f"\nReal recordings (mis-tool), seed {seed}, K = {k}, {draws} draws; RMSE in mN·m")
    print("| channels | base (z₀) | shifted: z₀ | affine | served | context ceiling |")
    print("|---|---|---|---|---|---|")
    for name, base, z0, aff, served, ceil in rows:
        print(f"| {name} | {base:.2f} | {z0:.2f} | {aff:.2f} | {served:.2f} | {ceil:.2f} |")


def main() -> None:
    """Parse arguments and run the comparison."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shared", type=Path, default=Path("../shared/data/real/mis-tool"))
    ap.add_argument("--work", type=Path, default=Path("runs/channels"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--k", type=int, default=5)
    ap.add_argument("--draws", type=int, default=3)
    ap.add_argument("--epochs", type=int, default=30)
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    run(args.shared, args.work, seed=args.seed, k=args.k, draws=args.draws, epochs=args.epochs)


if __name__ == "__main__":
    main()
