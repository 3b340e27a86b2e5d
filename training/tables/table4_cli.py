"""Entry points for Table IV and the artifact export, for `tipforce reproduce --table 4`.

training/cli.py owns the `reproduce` and `export` commands; it calls
``reproduce_table4(...)`` for ``--table 4`` and ``export_film(...)`` for a FiLM checkpoint.
Until then: ``python -m training.tables.table4_cli --data DIR --out DIR [--seeds N] [--quick]``.
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from training.tables.table4 import Table4Config


def table4_config(*, seeds: int = 5, quick: bool = False, k: int = 5, oracle: bool = True,
                  backbone: str | None = None) -> Table4Config:
    """Return the Table IV config; ``quick`` shortens pretraining and the reference rows."""
    cfg = Table4Config(seeds=tuple(range(seeds)), k=k, oracle=oracle, backbone=backbone)
    if quick:
        cfg = replace(cfg, finetune_epochs=5, oracle_minutes=0.5, oracle_epochs=5,
                      k_sweep=(1, 3, 5), pretrain=replace(cfg.pretrain, max_epochs=8,
                                                          max_minutes=2.0))
    return cfg


def reproduce_table4(*, data: Path, out: Path, seeds: int = 5, quick: bool = False, k: int = 5,
                     oracle: bool = True, backbone: str | None = None,
                     command: str = "", work: Path | None = None,
                     refs_seeds: int | None = None, finetune_epochs: int | None = None,
                     oracle_minutes: float | None = None, jobs: int = 1,
                     pretrain_minutes: float | None = None, stage: str | None = None,
                     pretrain_epochs: int | None = None,
                     overrides: dict[str, Any] | None = None) -> Path:
    """Run Table IV and write table4.{json,md,png} into out; return the Markdown path."""
    from training.tables.table4 import run_table4

    cfg = replace(table4_config(seeds=seeds, quick=quick, k=k, oracle=oracle,
                                backbone=backbone), refs_seeds=refs_seeds)
    if finetune_epochs is not None:
        cfg = replace(cfg, finetune_epochs=finetune_epochs)
    if oracle_minutes is not None:
        cfg = replace(cfg, oracle_minutes=oracle_minutes)
    if pretrain_minutes is not None:  # the CPU-time cap of each seed's pretraining
        cfg = replace(cfg, pretrain=replace(cfg.pretrain, max_minutes=pretrain_minutes))
    if pretrain_epochs is not None:  # a budget that does not depend on the machine's speed
        cfg = replace(cfg, pretrain=replace(cfg.pretrain, max_epochs=pretrain_epochs))
    if stage is not None:  # "joint" or "graft" (training/film_train.py STAGE_INIT)
        from training.film_train import STAGE_INIT

        cfg = replace(cfg, pretrain=replace(cfg.pretrain, init_from=STAGE_INIT[stage]))
    cfg = replace(cfg, jobs=jobs, **(overrides or {}))
    notes = ["Reduced run (`--quick`): shorter pretraining, fine-tuning and oracle "
             "training."] if quick else []
    run_table4(data, out, cfg, command=command, notes=notes, work=work)
    return out / "table4.md"


def train_film(*, data: Path, out: Path, seed: int = 0, max_minutes: float | None = None,
               max_epochs: int = 30, backbone: Path | None = None,
               context: dict[str, str] | None = None,
               overrides: dict[str, Any] | None = None) -> Path:
    """Pretrain a FiLM model (backbone + projectors + head + z₀) and save its checkpoint."""
    from training.checkpoint import load_checkpoint
    from training.data import load_splits
    from training.film_train import film_recipe, pretrain_film, save_film_checkpoint

    splits = load_splits(data, regime=context)
    cfg = film_recipe(seed=seed, max_minutes=max_minutes, max_epochs=max_epochs,
                      **(overrides or {}))
    bb = load_checkpoint(backbone).model if backbone else None
    model, hist = pretrain_film(splits, cfg, backbone=bb)  # type: ignore[arg-type]
    return save_film_checkpoint(out, model, splits, cfg, {"history": hist})


def export_film(checkpoint: Path, out: Path, *, window: int = 100) -> Path:
    """Export a FiLM checkpoint (training/film_train.py format) as the ONNX artifact set."""
    from signals.schema import SignalSchema
    from training.data import Normalisation
    from training.export import export_artifacts
    from training.film_train import load_film_checkpoint

    model, doc = load_film_checkpoint(checkpoint)
    schema = SignalSchema.from_dict(doc["signal_schema"]) if "signal_schema" in doc else None
    export_artifacts(model, Normalisation.from_dict(doc["normalisation"]), out, window=window,
                     feature_names=doc["features"], schema=schema,
                     base_context=doc.get("context") or None,
                     source={"checkpoint": str(checkpoint), "data_digest": doc["data_digest"],
                             "code_version": doc.get("code_version", ""),
                             # pretrained in the stream formulation: fit contexts on streams
                             "encoding": "stream"})
    return out / "artifacts.json"


def merge_table4(parts: list[Path], out: Path, *, command: str = "",
                 notes: list[str] | None = None) -> Path:
    """Merge table4.json files of runs over disjoint seeds into one report in out."""
    import json

    from training.tables.table4_report import write_report

    docs = [json.loads((p / "table4.json").read_text()) for p in parts]
    if len({d["data_digest"] for d in docs}) != 1:
        raise ValueError("the runs saw different benchmarks (data digests differ)")
    seeds = sorted((s for d in docs for s in d["seeds"]), key=lambda s: int(s["seed"]))
    if len({s["seed"] for s in seeds}) != len(seeds):
        raise ValueError("the runs share a seed; merge runs over disjoint seeds")
    doc: dict[str, Any] = dict(docs[0]) | {
        "seeds": seeds, "command": command or docs[0].get("command", ""),
        "notes": list(notes or []) + [n for d in docs for n in d["notes"]],
        "merged_from": [str(p) for p in parts]}
    doc["config"] = dict(doc["config"]) | {"seeds": [s["seed"] for s in seeds]}
    out.mkdir(parents=True, exist_ok=True)
    (out / "table4.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
    return write_report(doc, out)


def main(argv: list[str] | None = None) -> None:
    """Parse arguments and run Table IV (stand-in until `tipforce reproduce --table 4`)."""
    ap = argparse.ArgumentParser(prog="python -m training.tables.table4_cli", description=__doc__)
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--k", type=int, default=5)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-oracle", action="store_true")
    ap.add_argument("--backbone", help="FiLM or LSTM checkpoint per seed ({seed} is replaced)")
    ap.add_argument("--pretrain-only", action="store_true",
                    help="only pretrain: write OUT/film_seed{seed}.pt for each seed")
    ap.add_argument("--max-minutes", type=float,
                    help="pretraining wall-clock budget per seed (the shared recipe otherwise)")
    ap.add_argument("--work", type=Path, help="checkpoints/artifacts folder (default OUT/work)")
    ap.add_argument("--refs-seeds", type=int, help="fine-tune/oracle rows for the first N seeds")
    ap.add_argument("--finetune-epochs", type=int, help="epochs of the fine-tuning reference")
    ap.add_argument("--oracle-minutes", type=float, help="training cap of each oracle model")
    ap.add_argument("--oracle-mode", choices=("scratch", "finetune"), default="scratch")
    ap.add_argument("--oracle-epochs", type=int)
    ap.add_argument("--oracle-trials", type=int, help="use at most N oracle trials")
    ap.add_argument("--jobs", type=int, default=1, help="seeds at once (one process each)")
    ap.add_argument("--stage", choices=("joint", "graft"),
                    help="backbone pretraining: joint FiLM training, or Table I's LSTM with "
                    "identity FiLM grafted on (default: graft, film_recipe's)")
    ap.add_argument("--seed-offset", type=int, default=0, help="first seed (seeds N..N+S-1)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    if args.pretrain_only:
        for seed in range(args.seeds):
            bb = Path(args.backbone.format(seed=seed)) if args.backbone else None
            train_film(data=args.data, out=args.out / f"film_seed{seed}.pt", seed=seed,
                       max_minutes=args.max_minutes, backbone=bb)
        return
    command = "python -m training.tables.table4_cli " + shlex.join(argv if argv is not None
                                                             else sys.argv[1:])
    reproduce_table4(data=args.data, out=args.out, seeds=args.seeds, quick=args.quick, k=args.k,
                     oracle=not args.no_oracle, backbone=args.backbone, command=command,
                     work=args.work, refs_seeds=args.refs_seeds,
                     finetune_epochs=args.finetune_epochs, oracle_minutes=args.oracle_minutes,
                     jobs=args.jobs, pretrain_minutes=args.max_minutes, stage=args.stage,
                     overrides={k: v for k, v in (
                         ("oracle_mode", args.oracle_mode), ("oracle_epochs", args.oracle_epochs),
                         ("oracle_trials", args.oracle_trials),
                         ("seeds", tuple(range(args.seed_offset, args.seed_offset + args.seeds))),
                     ) if v is not None})


if __name__ == "__main__":
    main()
