"""Table IV's gated row: what the service would serve after a validation-gated job.

Table IV's few-shot rows are ungated fits: they show what z (or z + readout) does when it
is always used. The service instead runs ``runtime.adapt.adapt_context`` (mode ``auto``,
leave-one-trial-out on the support trials) and keeps z₀ when the fit does not beat it by
the margin. This row scores that choice on the regime's test trials, so a reader sees
whether the gate catches the fits that hurt.

A finished run can get the row afterwards from its exported artifacts, without
retraining: ``python -m training.tables.table4_gate --data DIR --table DIR [--work DIR]``.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from physics.dataset import Dataset
from physics.trial import BASELINE, Trial, regime_name
from runtime.adapt import AdaptConfig, Support, adapt_context, combine, encode_each
from runtime.onnx_runtime import Runtime

log = logging.getLogger(__name__)


def gated_row(rt: Runtime, support: list[Trial], test_sup: Support, max_rows: int
              ) -> dict[str, Any]:
    """Run the service's gated adaptation on the support trials; score what it serves.

    ``test_sup``: the regime's test trials, encoded once (``combine(encode_each(...))``).
    """
    out = adapt_context(rt, support, mode="auto", cfg=AdaptConfig(max_rows=max_rows))
    head = rt.head
    z0 = head.predict(test_sup.features, head.z0)
    served = (head.predict(test_sup.features, np.asarray(out.z),
                           None if out.readout is None else
                           (np.asarray(out.readout[0]), out.readout[1]))
              if out.accepted else z0)
    rmse = float(np.sqrt(np.mean((test_sup.y_adc - served) ** 2)))
    return {"decision": out.decision, "mode": out.mode, "reason": out.reason,
            "cv": out.validation.as_dict(), "rmse": rmse,
            "zero_shot_rmse": float(np.sqrt(np.mean((test_sup.y_adc - z0) ** 2)))}


def add_gated_rows(data: Path, table: Path, work: list[Path] | None = None) -> dict[str, Any]:
    """Add the gated row to every seed and regime of a finished ``table4.json`` (in place).

    ``work``: the folders holding each seed's ``artifacts_seed{N}`` (a merged run has one
    per part); default ``table/work``.
    """
    doc: dict[str, Any] = json.loads((table / "table4.json").read_text())
    ds = Dataset(data)
    if doc["data_digest"] != ds.digest:
        raise ValueError(f"{table}: made on data {doc['data_digest'][:12]}, {data} is "
                         f"{ds.digest[:12]}")
    base = regime_name(*BASELINE)
    for seed in doc["seeds"]:
        name = f"artifacts_seed{seed['seed']}"
        found = [w / name for w in (work or [table / "work"]) if (w / name).is_dir()]
        if not found:
            raise FileNotFoundError(f"no {name}/ in {', '.join(map(str, work or [table]))}")
        rt = Runtime(found[0])
        rng = np.random.default_rng(int(seed["seed"]))  # the support draw of evaluate_seed
        for regime in [r for r in ds.regimes() if r != base]:
            row = seed["regimes"].get(regime)
            surface, tool = regime.split("__")
            support = ds.load(ds.select(surface=surface, tool=tool, split="support"))
            test = ds.load(ds.select(surface=surface, tool=tool, split="test"))
            if row is None or not support or not test:
                continue
            order = rng.permutation(len(support))
            k, max_rows = int(row["k"]), int(doc["config"]["max_rows"])
            test_sup = combine(encode_each(rt, test, AdaptConfig(k=k, max_rows=max_rows)))
            row["gated"] = gated_row(rt, [support[i] for i in order[:k]], test_sup, max_rows)
            log.info("seed %s %s: %s (%s), %.1f → %.1f ADC", seed["seed"], regime,
                     row["gated"]["decision"], row["gated"]["mode"],
                     row["gated"]["zero_shot_rmse"], row["gated"]["rmse"])
    (table / "table4.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
    return doc


def main(argv: list[str] | None = None) -> None:
    """Add the gated row to a finished Table IV run and rewrite its report."""
    from training.tables.table4_report import write_report

    ap = argparse.ArgumentParser(prog="python -m training.tables.table4_gate",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, required=True, help="the benchmark the table used")
    ap.add_argument("--table", type=Path, required=True, help="folder with table4.json")
    ap.add_argument("--work", type=Path, nargs="+",
                    help="folders with artifacts_seed{N}/ (default TABLE/work)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    doc = add_gated_rows(args.data, args.table, args.work)
    print(write_report(doc, args.table))


if __name__ == "__main__":
    main()
