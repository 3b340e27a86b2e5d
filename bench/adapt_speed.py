"""Adaptation speed: cached-feature L-BFGS (ours) vs the naive Adam loop, same run.

Ours: encode the K support trials once with the ONNX encoder, then fit z with L-BFGS
and the analytic numpy gradient (runtime/adapt/) — no torch. Naive: PyTorch, z as the
only trainable tensor, but every step runs the full forward and backward through the
LSTM over all support trials, with Adam; it stops once its support loss is at least as
low as ours (equal or better RMSE), or at --max-steps.

    python bench/adapt_speed.py                      # synthetic data, a quick pretrain
    python bench/adapt_speed.py --data DIR --checkpoint film.pt --regime composite__standard
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from rich.console import Console
from rich.table import Table

from physics.dataset import Dataset
from runtime.adapt import AdaptConfig, adapt, adapt_context, encode
from runtime.onnx_runtime import Runtime
from training.data import load_splits, prepare
from training.export import export_artifacts
from training.film_train import film_recipe, load_film_checkpoint, pretrain_film


def naive_adapt(model, support, target_mse: float, *, lr: float, max_steps: int):  # type: ignore[no-untyped-def]
    """Adam on z with a full LSTM forward+backward over all support trials every step."""
    n = max(len(t.x) for t in support)
    x = np.zeros((len(support), n, support[0].x.shape[1]), np.float32)
    y = np.full((len(support), n), np.nan, np.float32)
    for i, t in enumerate(support):
        x[i, : len(t.x)], y[i, : len(t.y)] = t.x, t.y
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    mask = torch.isfinite(yt)
    model.freeze_shared()
    z = torch.zeros(model.cfg.d_z, requires_grad=True)
    opt = torch.optim.Adam([z], lr=lr)
    start = time.perf_counter()
    step = 0
    while step < max_steps:
        step += 1
        out, _ = model.forward_seq(xt, None, z)
        loss = ((out[mask] - yt[mask]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        if float(loss.detach()) <= target_mse:
            break
    return z.detach().numpy().astype(np.float64), step, time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, help="benchmark root (default: synthetic)")
    ap.add_argument("--checkpoint", type=Path, help="FiLM checkpoint (film_train format)")
    ap.add_argument("--regime", default="composite__soft")
    ap.add_argument("--k", type=int, default=5)
    ap.add_argument("--lr", type=float, default=0.05)
    ap.add_argument("--max-steps", type=int, default=300)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    tmp = Path(tempfile.mkdtemp(prefix="adapt_speed_"))
    data = args.data
    if data is None:
        from tests.training.film_fixtures import write_synthetic_dataset

        data = write_synthetic_dataset(tmp / "data", n_train=6, n_val=2, n_support=args.k,
                                       n_test=3)
    splits = load_splits(data)
    if args.checkpoint:
        model, _ = load_film_checkpoint(args.checkpoint)
    else:
        model, _ = pretrain_film(splits, film_recipe(
            max_epochs=15, patience=15, stream_batch=2, chunk=120, burn_in=50, lr=5e-3))
    export_artifacts(model, splits.norm, tmp / "art", window=100, feature_names=splits.features)
    rt = Runtime(tmp / "art")
    ds = Dataset(data)
    surface, tool = args.regime.split("__")
    sup_trials = ds.load(ds.select(surface=surface, tool=tool, split="support"))[: args.k]
    test_trials = ds.load(ds.select(surface=surface, tool=tool, split="test"))
    cfg = AdaptConfig(k=len(sup_trials), max_rows=0)  # every labelled sample, like the naive
    adapt(rt, sup_trials, cfg)  # warm the ONNX sessions once, as a server would
    ours = adapt(rt, sup_trials, cfg)
    # What the service runs: the default evenly strided subsample of the support samples.
    ours_default = adapt(rt, sup_trials, AdaptConfig(k=len(sup_trials)))
    # What a job runs since the validation gate: the same encoding once, then K + K
    # leave-one-trial-out fits (z and z+readout) and the final fit.
    gated = adapt_context(rt, sup_trials, mode="auto")
    held = encode(rt, test_trials, cfg)

    def test_rmse(z: np.ndarray) -> float:
        return float(np.sqrt(np.mean((rt.head.predict(held.features, z) - held.y_adc) ** 2)))

    target = (ours.support_rmse / rt.head.y_std) ** 2
    sup_td = prepare(sup_trials, [str(i) for i in range(len(sup_trials))], splits.features,
                     splits.norm)
    z_naive, steps, secs = naive_adapt(model, sup_td, target * 1.0001, lr=args.lr,
                                       max_steps=args.max_steps)
    sup = encode(rt, sup_trials, cfg)
    naive_support = float(np.sqrt(np.mean((sup.y_adc - rt.head.predict(sup.features,
                                                                        z_naive)) ** 2)))
    table = Table(title=f"Adaptation, {len(sup_trials)} support trials of {args.regime} "
                        f"({ours.n_rows} labelled samples), {args.threads} thread(s)")
    for col in ("method", "wall-clock s", "iterations", "support RMSE", "test RMSE",
                "naive time / this"):
        table.add_column(col)
    table.add_row("cached features + L-BFGS (ours, ONNX+numpy)", f"{ours.seconds:.3f}",
                  str(ours.n_iter), f"{ours.support_rmse:.2f}", f"{test_rmse(ours.z):.2f}",
                  f"{secs / ours.seconds:.1f}×")
    table.add_row(f"ours, default {AdaptConfig().max_rows}-row subsample",
                  f"{ours_default.seconds:.3f}", str(ours_default.n_iter),
                  f"{ours_default.support_rmse:.2f}*", f"{test_rmse(ours_default.z):.2f}",
                  f"{secs / ours_default.seconds:.1f}×")
    gated_test = float(np.sqrt(np.mean((rt.head.predict(
        held.features, np.asarray(gated.z), None if gated.readout is None else
        (np.asarray(gated.readout[0]), gated.readout[1])) - held.y_adc) ** 2)))
    table.add_row(f"gated: + leave-one-out CV, z and z+readout ({gated.decision}, "
                  f"{gated.mode})", f"{gated.seconds:.3f}", f"{2 * len(sup_trials) + 1} fits",
                  f"{gated.rmse_after:.2f}*", f"{gated_test:.2f}", f"{secs / gated.seconds:.1f}×")
    table.add_row("naive: full LSTM fwd+bwd + Adam (torch)", f"{secs:.3f}", str(steps),
                  f"{naive_support:.2f}", f"{test_rmse(z_naive):.2f}", "1.0×")
    console = Console(width=150)
    console.print(table)
    console.print("* support RMSE on its own subsample")
    console.print(f"the gate costs {gated.seconds / ours_default.seconds:.1f}× the ungated "
                  f"default adaptation ({gated.seconds:.3f} s vs {ours_default.seconds:.3f} s)")
    reached = naive_support <= ours.support_rmse * 1.001
    console.print(f"encoding {ours.encode_seconds:.3f} s + fit {ours.fit_seconds:.3f} s; "
                    f"naive reached our support RMSE: {reached}"
                    + ("" if reached else f" (stopped at --max-steps {args.max_steps})"))


if __name__ == "__main__":
    main()
