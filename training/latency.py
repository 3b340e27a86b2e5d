"""Single-thread, batch-1 inference latency: PyTorch eager and ONNX Runtime, same run.

The ONNX graph here is a plain ``torch.onnx.export(dynamo=False, opset_version=17)`` of
the window model (the product's export graphs live in ``training.export``).
"""

from __future__ import annotations

import io
import statistics
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn


@dataclass
class Latency:
    """Median and 90th-percentile latency of one call, in milliseconds."""

    p50_ms: float
    p90_ms: float


def _time(fn: Any, reps: int, warmup: int) -> Latency:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    times.sort()
    return Latency(statistics.median(times), times[int(0.9 * (len(times) - 1))])


def torch_latency(model: nn.Module, T: int, n_features: int, *, reps: int = 200,
                  warmup: int = 20) -> Latency:
    """Time ``model`` on one (1, T, F) window in eager PyTorch with one thread."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    model.eval()
    x = torch.randn(1, T, n_features)
    try:
        with torch.inference_mode():
            return _time(lambda: model(x), reps, warmup)
    finally:
        torch.set_num_threads(threads)


def onnx_bytes(model: nn.Module, T: int, n_features: int) -> bytes:
    """Export ``model`` (window → force) to ONNX with the legacy exporter, opset 17."""
    buf = io.BytesIO()
    model.eval()
    with warnings.catch_warnings():
        # The legacy exporter is deprecated but is the one that keeps dims dynamic
        # (docs/serving.md); tracing warnings about Python-side shape checks are expected.
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", torch.jit.TracerWarning)  # type: ignore[attr-defined]
        warnings.simplefilter("ignore", UserWarning)  # B = 1 fixed here on purpose
        torch.onnx.export(model, (torch.randn(1, T, n_features),), buf,  # type: ignore[arg-type]
                          dynamo=False,
                          opset_version=17, input_names=["x"], output_names=["y"])
    return buf.getvalue()


def onnx_latency(model: nn.Module, T: int, n_features: int, *, reps: int = 200,
                 warmup: int = 20) -> tuple[Latency, float]:
    """Time the exported graph in ONNX Runtime (one thread); return it and max |Δ| vs torch."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(onnx_bytes(model, T, n_features), opts,
                                providers=["CPUExecutionProvider"])
    x = np.random.default_rng(0).normal(size=(1, T, n_features)).astype(np.float32)
    with torch.inference_mode():
        ref = model(torch.from_numpy(x)).numpy()
    got = sess.run(None, {"x": x})[0]
    return _time(lambda: sess.run(None, {"x": x}), reps, warmup), float(np.abs(got - ref).max())


def stream_step_latency(model: Any, n_features: int, *, reps: int = 500) -> Latency:
    """Time one recurrent step (B = 1, state carried) in eager PyTorch with one thread."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    x = torch.randn(1, 1, n_features)
    state: list[Any] = [None]

    def step() -> None:
        _, state[0] = model.forward_seq(x, state[0])

    try:
        with torch.inference_mode():
            return _time(step, reps, 50)
    finally:
        torch.set_num_threads(threads)
