"""A tiny FiLM head, a stand-in encoder and labelled trials whose right fit is known.

The head is random but small (12 features, d_z = 3), so a fit takes milliseconds. The
encoder is a fixed map that records what it was given: the stream graph sees the padded
batch, the window graph the windows, so tests can check what was encoded and read the
features a fit sees. Labels are generated from a chosen context, so which fit explains
them is known.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from runtime.adapt import CV_TOL, AdaptConfig, FitMode, Support, combine, encode_each, fit_context
from runtime.head_np import F64, FilmHead
from signals import Channel, SignalSchema, Trial

D_H, D_Z, HIDDEN, D_FC = 12, 3, 6, 5
CHANNELS = ("u", "v", "w")
LABEL = "grip"
UNIT = "mN·m"
SCHEMA = SignalSchema(name="bench-rig", channels=tuple(Channel(c, "V", "drive") for c in CHANNELS),
                      label=Channel(LABEL, UNIT), sample_rate_hz=100.0,
                      context_labels=("tool",))
Y_MEAN, Y_STD = 40.0, 8.0
WINDOW = 4
ENCODE_SECONDS = 3.0


def tiny_head(seed: int = 0) -> FilmHead:
    """Return a random FiLM head with γ ≈ 1, a non-zero z₀ and a non-trivial label scale."""
    rng = np.random.default_rng(seed)

    def arr(*shape: int, scale: float = 0.5, centre: float = 0.0) -> F64:
        out = np.asarray(centre + rng.normal(0, scale, shape), dtype=np.float64)
        out.setflags(write=False)
        return out

    return FilmHead(
        gamma_w1=arr(HIDDEN, D_Z), gamma_b1=arr(HIDDEN, scale=0.1, centre=0.2),
        gamma_w2=arr(D_H, HIDDEN, scale=0.3), gamma_b2=arr(D_H, scale=0.05, centre=1.0),
        beta_w1=arr(HIDDEN, D_Z), beta_b1=arr(HIDDEN, scale=0.1, centre=0.2),
        beta_w2=arr(D_H, HIDDEN, scale=0.3), beta_b2=arr(D_H, scale=0.05),
        fc_w=arr(D_FC, D_H), fc_b=arr(D_FC, scale=0.1), ln_g=arr(D_FC, scale=0.1, centre=1.0),
        ln_b=arr(D_FC, scale=0.1, centre=0.3), readout_w=arr(D_FC, scale=0.8),
        readout_b=0.1, ln_eps=1e-5, y_mean=Y_MEAN, y_std=Y_STD, z0=arr(D_Z, scale=0.3))


class Clock:
    """A ``time.perf_counter`` stand-in that only moves when told to."""

    def __init__(self, start: float = 1000.0) -> None:
        self.now = start

    def __call__(self) -> float:
        return self.now


@dataclass
class Spec:
    """The part of an artifact spec the adaptation reads."""

    signals: SignalSchema = SCHEMA
    feature_names: tuple[str, ...] = CHANNELS
    window: int = WINDOW


@dataclass
class FakeRuntime:
    """A stand-in for ``runtime.onnx_runtime.Runtime`` with a fixed, recording encoder.

    Stream features of a sample are ``tanh(x W)``; window features are ``tanh(mean(x) V)``
    over the window (another map, so a test can tell the encodings apart).
    """

    head: FilmHead = field(default_factory=tiny_head)
    spec: Spec = field(default_factory=Spec)
    streamed: list[NDArray[np.float32]] = field(default_factory=list)
    windows: list[NDArray[np.float32]] = field(default_factory=list)
    clock: Clock | None = None  # advanced by ENCODE_SECONDS on every encoder call

    def __post_init__(self) -> None:
        rng = np.random.default_rng(11)
        self.w = rng.normal(0, 0.7, (len(self.spec.feature_names), D_H))
        self.v = rng.normal(0, 0.7, (len(self.spec.feature_names), D_H))

    def stream_of(self, x: NDArray[Any]) -> F64:
        """Return the stream features of raw samples (…, F) as the fit sees them (float64)."""
        return np.tanh(np.asarray(x, np.float32).astype(np.float64) @ self.w).astype(
            np.float32).astype(np.float64)

    def _tick(self) -> None:
        if self.clock is not None:
            self.clock.now += ENCODE_SECONDS

    def encode_stream(self, batch: NDArray[np.float32]) -> tuple[NDArray[np.float32], None]:
        self.streamed.append(batch.copy())
        self._tick()
        return self.stream_of(batch).astype(np.float32), None

    def encode(self, windows: NDArray[np.float32]) -> NDArray[np.float32]:
        self.windows.append(windows.copy())
        self._tick()
        return np.tanh(windows.astype(np.float64).mean(axis=1) @ self.v).astype(np.float32)


def frame(x: NDArray[Any], y: NDArray[Any] | None = None,
          columns: tuple[str, ...] = CHANNELS, label: str = LABEL) -> pd.DataFrame:
    """Return a trial frame of raw inputs (and a label column when y is given)."""
    out = pd.DataFrame(np.asarray(x), columns=list(columns))
    if y is not None:
        out[label] = y
    return out


def labelled_trials(rt: FakeRuntime, k: int, z: F64 | None = None,
                    readout: tuple[F64, float] | None = None, *, n: int = 40,
                    noise: float = 0.5, seed: int = 0) -> list[Trial]:
    """K trials whose label is the head's prediction under (z, readout) plus noise."""
    rng = np.random.default_rng(seed)
    z = rt.head.z0 if z is None else z
    out = []
    for _ in range(k):
        x = rng.normal(0, 1, (n, len(CHANNELS)))
        y = rt.head.predict(rt.stream_of(x), z, readout) + rng.normal(0, noise, n)
        out.append(Trial(frame=frame(x, y), meta={"tool": "a"}))
    return out


def shifted_z(rt: FakeRuntime, scale: float = 1.5, seed: int = 3) -> F64:
    """Return a context well away from z₀ (a regime z₀ does not explain)."""
    return np.asarray(rt.head.z0) + np.random.default_rng(seed).normal(0, scale, rt.head.d_z)


def changed_readout(rt: FakeRuntime) -> tuple[F64, float]:
    """Return a readout unlike the shared one (a regime only a readout copy explains)."""
    return np.asarray(rt.head.readout_w) * -1.5, float(rt.head.readout_b) + 1.0


def support(rt: FakeRuntime, n: int = 30, seed: int = 0, z: F64 | None = None,
            readout: tuple[F64, float] | None = None, noise: float = 0.5,
            encode_seconds: float = 0.0) -> Support:
    """Return cached support features labelled under (z, readout), as ``encode`` gives."""
    rng = np.random.default_rng(seed)
    h = rt.stream_of(rng.normal(0, 1, (n, len(CHANNELS))))
    y = rt.head.predict(h, rt.head.z0 if z is None else z, readout) + rng.normal(0, noise, n)
    return Support(features=h, y_norm=(y - Y_MEAN) / Y_STD, y_adc=y,
                   encode_seconds=encode_seconds)


def held_out(rt: FakeRuntime, trials: list[Trial], mode: FitMode,
             cfg: AdaptConfig | None = None) -> tuple[list[Support], list[F64]]:
    """Return each trial's support and its residuals under a fit on all the other trials.

    The reference leave-one-trial-out: folds stop at ``max(cfg.tol, CV_TOL)``.
    """
    cfg = replace(cfg or AdaptConfig(), k=len(trials))
    parts = encode_each(rt, trials, cfg)
    fold = replace(cfg, mode=mode, tol=max(cfg.tol, CV_TOL))
    out = []
    for i, held in enumerate(parts):
        fit = fit_context(rt.head, combine(parts[:i] + parts[i + 1:]), fold)
        out.append(held.y_adc - rt.head.predict(held.features, fit.z, fit.readout))
    return parts, out


def pooled(residuals: list[F64]) -> float:
    """Return the RMSE of residuals pooled over trials."""
    return float(np.sqrt(np.mean(np.concatenate(residuals) ** 2)))
