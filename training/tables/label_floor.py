"""How much of the FSR label no estimator of the tip force can explain (simulated data only).

The simulator writes the true normal tip force (``gt_fn``) and the share of it that reaches
the FSR (``gt_eta``, the load distribution) beside each trial. Fitting the FSR counts as a
memoryless polynomial of them on the training trials and scoring it on the validation
trials says how far the label is from *any* function of the instantaneous tip force: the
rest is sensor dynamics (hysteresis, creep, lag) and how the load spreads over the sponge.
A model of robot states has to infer both from history, or leave them as error.

    python -m training.tables.label_floor --data /work/data/bench
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from physics.dataset import Dataset
from physics.trial import BASELINE

DEGREE = 5


def _pairs(trials: list[Any], signal: Callable[[Any], np.ndarray]
           ) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for t in trials:
        f = t.frame
        m = f["fsr"].notna().to_numpy()
        out.append((signal(f)[m], f["fsr"].to_numpy()[m]))
    return out


def label_floor(root: str | Path) -> dict[str, Any]:
    """Return pooled val RMSE (ADC) and per-trial mean offsets of the memoryless maps."""
    ds = Dataset(root)
    surface, tool = BASELINE
    train = ds.load(ds.select(surface=surface, tool=tool, split="train"))
    val_e = ds.select(surface=surface, tool=tool, split="val")
    val = ds.load(val_e)
    signals: dict[str, Callable[[Any], np.ndarray]] = {
        "tip force": lambda f: f["gt_fn"].to_numpy(),
        "tip force × load share η": lambda f: (f["gt_fn"] * f["gt_eta"]).to_numpy(),
    }
    out: dict[str, Any] = {"trials": [e.file for e in val_e], "maps": {}}
    for name, signal in signals.items():
        x, y = (np.concatenate(v) for v in zip(*_pairs(train, signal), strict=True))
        coeffs = np.polyfit(x, y, DEGREE)
        err = [np.polyval(coeffs, xv) - yv for xv, yv in _pairs(val, signal)]
        pooled = np.concatenate(err)
        out["maps"][name] = {"val_rmse_adc": float(np.sqrt(np.mean(pooled ** 2))),
                             "trial_offsets_adc": [float(e.mean()) for e in err]}
    return out


def main(argv: list[str] | None = None) -> None:
    """Print the floor as a Markdown table."""
    ap = argparse.ArgumentParser(prog="python -m training.tables.label_floor", description=__doc__)
    ap.add_argument("--data", type=Path, required=True)
    doc = label_floor(ap.parse_args(argv).data)
    print("| FSR counts as a 5th-order polynomial of | val RMSE ADC | rms of per-trial "
          "mean offsets ADC |\n|---|---|---|")
    for name, m in doc["maps"].items():
        off = np.asarray(m["trial_offsets_adc"])
        print(f"| {name} | {m['val_rmse_adc']:.1f} | {np.sqrt(np.mean(off ** 2)):.1f} |")


if __name__ == "__main__":
    main()
