"""Inference latency of every architecture: single thread, batch 1, eager vs ONNX Runtime.

Same run, same process: each default-size model is timed on one (1, T, 24) window in
PyTorch eager and, after a plain legacy ONNX export (opset 17), in ONNX Runtime; the
LSTM's recurrent step (state carried, one sample) is timed too — that is what the
server runs at 300 Hz.

    nice python bench/latency.py [--T 100] [--reps 500]
"""

from __future__ import annotations

import argparse

import torch
from rich.console import Console
from rich.table import Table

from training.latency import onnx_latency, stream_step_latency, torch_latency
from training.models import TABLE1, build_model, count_parameters
from training.tables.report import PAPER_T1


def main() -> None:
    """Time every architecture and print the table with ratios."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--T", type=int, default=100)
    ap.add_argument("--reps", type=int, default=500)
    args = ap.parse_args()
    torch.manual_seed(0)
    table = Table(title=f"Latency, batch 1, one thread, window T={args.T} (p50 / p90 ms)")
    for col in ("model", "params", "eager", "ONNX Runtime", "eager/ORT", "max |Δ|",
                "paper (i9, eager?)"):
        table.add_column(col)
    for name in TABLE1:
        model = build_model(name, **({"T": args.T} if name in ("mlp", "transformer") else {}))
        model.eval()
        eager = torch_latency(model, args.T, 24, reps=args.reps)
        ort, err = onnx_latency(model, args.T, 24, reps=args.reps)
        table.add_row(name, f"{count_parameters(model):,}",
                      f"{eager.p50_ms:.3f} / {eager.p90_ms:.3f}",
                      f"{ort.p50_ms:.3f} / {ort.p90_ms:.3f}", f"{eager.p50_ms / ort.p50_ms:.1f}×",
                      f"{err:.1e}", f"{PAPER_T1[name][1]}")
    step = stream_step_latency(build_model("lstm"), 24, reps=args.reps)
    table.add_row("lstm step (stream)", "60,545", f"{step.p50_ms:.3f} / {step.p90_ms:.3f}",
                  "see training.export", "", "", "")
    Console().print(table)


if __name__ == "__main__":
    main()
