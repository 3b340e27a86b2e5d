"""Does the label need memory longer than a window? A model-free probe of a benchmark.

The paper's premise is that the tip force "cannot be inferred from instantaneous
measurements alone", and its Table I rewards the model with the longest memory (the
LSTM) over a 100-sample MLP by 3.3×. Whether a benchmark can show that is a property of
the data, measurable in a minute without training a network: fit the same nonlinear
regressor (gradient-boosted trees, scikit-learn's HistGradientBoostingRegressor, fixed
settings) on three views of each sample of the baseline regime and score it on the
validation trials:

* ``window``: the 24 inputs now and 33, 66 and 99 samples ago, and each input's mean and
  standard deviation over the last 100 samples (what a T = 100 window holds, summarised);
* ``+ history``: the window and causal exponential averages of every input with time
  constants 1, 3 and 10 s, and the time since the trial started (what memory can add);
* ``+ oracle``: the window and the trial's hidden draws (metadata: sponge stiffness,
  relaxation, FSR gain and moisture, latent causes): what a perfect memory could infer.

``window / history`` above 1 says there is information beyond a window; ``history /
oracle`` above 1 says some of the trial's hidden state is still not recoverable from its
history. Simulated data (say so beside every number).

    python bench/memory_probe.py DATA [DATA ...] [--stride 3] [--out report.md]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import lfilter
from sklearn.ensemble import HistGradientBoostingRegressor

from physics.dataset import Dataset
from physics.trial import BASELINE, FEATURES, LABEL, Trial

RATE = 300.0
TAPS = (0, 33, 66, 99)  # a T = 100 window, four taps
TAUS = (1.0, 3.0, 10.0)  # s, the history's exponential averages
START = 100  # samples: every view scores the same samples (the window is full)
HIDDEN = ("sponge.k1", "sponge.relax_slow", "sponge.hysteresis", "sponge.squeeze_dose",
          "fsr.gain", "fsr.moisture", "fsr.creep")


def _ema(x: np.ndarray, tau: float) -> np.ndarray:
    """Causal first-order average of each column (time constant tau, s)."""
    a = math.exp(-1.0 / (tau * RATE))
    y, _ = lfilter([1.0 - a], [1.0, -a], x, axis=0, zi=np.repeat(a * x[:1], 1, axis=0))
    return np.asarray(y)


def _views(trial: Trial) -> dict[str, np.ndarray]:
    x = trial.frame.loc[:, list(FEATURES)].to_numpy(dtype=np.float64)
    n = x.shape[0]
    frame = pd.DataFrame(x).rolling(TAPS[-1] + 1, min_periods=1)  # the T = 100 window
    summary = [frame.mean().to_numpy()[START:], frame.std().fillna(0.0).to_numpy()[START:]]
    window = np.hstack([*(x[START - lag: n - lag] for lag in TAPS), *summary])
    hist = [_ema(x, tau)[START:] for tau in TAUS]
    t = (np.arange(START, n) / RATE)[:, None]
    params = trial.meta.get("params", {})
    latent = trial.meta.get("latent", {})
    hidden = np.array([float(params.get(k, 0.0)) for k in HIDDEN]
                      + [float(v) for _, v in sorted(latent.items())])
    return {"window": window, "history": np.hstack([window, *hist, t]),
            "oracle": np.hstack([window, np.tile(hidden, (n - START, 1))])}


def _design(trials: list[Trial], view: str, stride: int) -> tuple[np.ndarray, np.ndarray]:
    xs = [_views(t)[view][::stride] for t in trials]
    ys = [t.frame[LABEL].to_numpy(dtype=np.float64)[START:][::stride] for t in trials]
    return np.vstack(xs), np.concatenate(ys)


def probe(data: Path, stride: int, seed: int = 0) -> dict[str, float]:
    """Return the validation RMSE (ADC) of each view on the baseline regime of ``data``."""
    ds = Dataset(data)
    train = ds.load(ds.select(surface=BASELINE[0], tool=BASELINE[1], split="train"))
    val = ds.load(ds.select(surface=BASELINE[0], tool=BASELINE[1], split="val"))
    out: dict[str, float] = {}
    y_val = np.concatenate([t.frame[LABEL].to_numpy()[START:] for t in val])
    out["label_std"] = float(y_val.std())
    for view in ("window", "history", "oracle"):
        x, y = _design(train, view, stride)
        model = HistGradientBoostingRegressor(max_iter=400, learning_rate=0.1,
                                              max_leaf_nodes=63, early_stopping=True,
                                              validation_fraction=0.15, random_state=seed)
        model.fit(x, y)
        xv, yv = _design(val, view, 1)
        out[view] = float(np.sqrt(np.mean((model.predict(xv) - yv) ** 2)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("data", nargs="+", type=Path, help="benchmark folders (tipforce simulate)")
    ap.add_argument("--stride", type=int, default=3, help="training samples: every n-th")
    ap.add_argument("--out", type=Path, help="also write the table as Markdown here")
    args = ap.parse_args()
    lines = ["Simulated data: the baseline regime's 56 training and 14 validation trials; "
             "HistGradientBoostingRegressor (400 iterations, 63 leaves, early stopping), "
             "validation RMSE in ADC.", "",
             "| benchmark | protocol | label std | window | + history | + oracle | "
             "window / history | history / oracle | s |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for data in args.data:
        start = time.perf_counter()
        r = probe(data, args.stride)
        import json

        proto = json.loads((data / "manifest.json").read_text()).get("protocol", {})
        lines.append(f"| `{data}` | {proto.get('name', '?')} | {r['label_std']:.1f} | "
                     f"{r['window']:.2f} | {r['history']:.2f} | {r['oracle']:.2f} | "
                     f"{r['window'] / r['history']:.2f} | {r['history'] / r['oracle']:.2f} | "
                     f"{time.perf_counter() - start:.0f} |")
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
