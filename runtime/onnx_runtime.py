"""Run an exported artifact set with ONNX Runtime and numpy only (no torch).

This is what the adaptation service and the server use: encode windows, predict under a
context (γ/β + readout per row), and stream with the explicit h/c pairing of
``artifacts.json``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnxruntime as ort
from numpy.typing import NDArray

from runtime.artifacts import ArtifactError, ArtifactSet, load_spec
from runtime.head_np import FilmHead

F32 = NDArray[np.float32]


@dataclass(frozen=True)
class ContextParams:
    """A context as the graphs consume it: γ, β (d_h,) and a readout (w (32,), b)."""

    gamma: NDArray[np.float64]
    beta: NDArray[np.float64]
    readout_w: NDArray[np.float64]
    readout_b: float

    def rows(self, n: int) -> dict[str, F32]:
        """Return the context inputs repeated for n rows."""
        return {
            "gamma": np.broadcast_to(self.gamma.astype(np.float32), (n, self.gamma.size)).copy(),
            "beta": np.broadcast_to(self.beta.astype(np.float32), (n, self.beta.size)).copy(),
            "readout_w": np.broadcast_to(self.readout_w.astype(np.float32),
                                         (n, self.readout_w.size)).copy(),
            "readout_b": np.full((n,), self.readout_b, dtype=np.float32),
        }


def context_params(head: FilmHead, z: NDArray[np.float64],
                   readout: tuple[NDArray[np.float64], float] | None = None) -> ContextParams:
    """Precompute a context's graph inputs from z (and its own readout, if any)."""
    g, b = head.gamma_beta(np.asarray(z, dtype=np.float64))
    w, c = readout if readout is not None else (head.readout_w, head.readout_b)
    return ContextParams(gamma=g, beta=b, readout_w=np.asarray(w, dtype=np.float64),
                         readout_b=float(c))


class Runtime:
    """ONNX Runtime sessions over one artifact directory (sessions open lazily)."""

    def __init__(self, root: str | Path, *, threads: int = 1, verify: bool = True) -> None:
        self.root = Path(root)
        self.spec: ArtifactSet = load_spec(self.root, verify=verify)
        self.head = FilmHead.load(self.root / self.spec.head_file)
        self._threads = threads
        self._sessions: dict[str, ort.InferenceSession] = {}

    def session(self, graph: str) -> ort.InferenceSession:
        """Return (opening once) the session of a graph named in the spec."""
        if graph not in self.spec.graphs:
            raise ArtifactError(f"no graph {graph!r}; the artifact set has "
                                f"{', '.join(sorted(self.spec.graphs))}")
        if graph not in self._sessions:
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = self._threads
            opts.inter_op_num_threads = 1
            opts.log_severity_level = 3
            path = self.root / self.spec.graphs[graph].file
            self._sessions[graph] = ort.InferenceSession(
                str(path), sess_options=opts, providers=["CPUExecutionProvider"])
        return self._sessions[graph]

    def baseline(self) -> ContextParams:
        """Return the baseline context (z₀ with the shared readout)."""
        return context_params(self.head, self.head.z0)

    def encode(self, x: F32, *, batch: int = 256) -> F32:
        """Return the features of the last sample of each raw window (B,T,24) → (B,128)."""
        sess = self.session("encoder")
        parts = [sess.run(None, {"x": np.ascontiguousarray(x[i:i + batch], np.float32)})[0]
                 for i in range(0, len(x), batch)]
        return np.concatenate(parts) if parts else np.zeros((0, self.spec.d_h), np.float32)

    def predict(self, x: F32, ctx: ContextParams, *, batch: int = 256) -> F32:
        """Return force (ADC) at the last sample of each raw window under one context."""
        sess = self.session("window")
        out = []
        for i in range(0, len(x), batch):
            xb = np.ascontiguousarray(x[i:i + batch], np.float32)
            out.append(sess.run(None, {"x": xb, **ctx.rows(len(xb))})[0])
        return np.concatenate(out) if out else np.zeros((0,), np.float32)

    def zero_state(self, n: int) -> dict[str, F32]:
        """Return a fresh recurrent state for n streams, keyed by state input name."""
        return {p.input: np.zeros((n, self.spec.hidden), np.float32)
                for p in self.spec.state_pairs}

    def step(self, x: F32, state: dict[str, F32], ctx: ContextParams
             ) -> tuple[F32, dict[str, F32]]:
        """Run T samples of B streams (B,T,24) from state; return force (B,T) and new state."""
        sess = self.session("step")
        feeds = {"x": np.ascontiguousarray(x, np.float32), **state, **ctx.rows(len(x))}
        names = self.spec.graphs["step"].output_names()
        outs = dict(zip(names, sess.run(names, feeds), strict=True))
        return outs["force"], {p.input: outs[p.output] for p in self.spec.state_pairs}

    def encode_stream(self, x: F32, state: dict[str, F32] | None = None
                      ) -> tuple[F32, dict[str, F32]]:
        """Return features at every sample of (B,T,24) carrying state, and the new state."""
        sess = self.session("encoder_step")
        state = state if state is not None else self.zero_state(len(x))
        names = self.spec.graphs["encoder_step"].output_names()
        outs = dict(zip(names, sess.run(names, {"x": np.ascontiguousarray(x, np.float32),
                                                **state}), strict=True))
        return outs["features"], {p.input: outs[p.output] for p in self.spec.state_pairs}
