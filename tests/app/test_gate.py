"""The validation gate of adaptation (runtime.adapt.adapt_context), on known answers.

The head is the tiny exported backbone's; the encoder is replaced by a fixed random map,
so the labels can be generated from a known context and the right decision is known
whatever the backbone learnt: a fit that explains the regime is accepted, one that does
not beat z₀ or the current revision by the margin is rejected, and ``auto`` takes the
readout only when the readout is what changed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from numpy.typing import NDArray

from physics.trial import FEATURES, Trial
from runtime.adapt import Candidate, adapt_context
from runtime.head_np import FilmHead
from runtime.onnx_runtime import Runtime

N = 400


class FixedEncoder:
    """A stand-in for the ONNX encoder: h = tanh(x W), the same for every context."""

    def __init__(self, rt: Runtime) -> None:
        self.head: FilmHead = rt.head
        self.spec = rt.spec
        self.w = np.random.default_rng(7).normal(0, 0.3, (len(FEATURES), self.head.fc_w.shape[1]))

    def features(self, x: NDArray[Any]) -> NDArray[np.float32]:
        return np.tanh(x.astype(np.float64) @ self.w).astype(np.float32)

    def encode_stream(self, batch: NDArray[np.float32]) -> tuple[NDArray[np.float32], None]:
        return np.stack([self.features(b) for b in batch]), None


@pytest.fixture(scope="module")
def enc(backbone_dir: Path) -> FixedEncoder:
    return FixedEncoder(Runtime(backbone_dir))


def trials(enc: FixedEncoder, k: int, z: NDArray[Any], readout: tuple[NDArray[Any], float]
           | None = None, noise: float = 2.0, seed: int = 0) -> list[Trial]:
    """K trials whose FSR is the head's prediction under (z, readout) plus noise [ADC]."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(k):
        x = rng.normal(0, 1, (N, len(FEATURES)))
        y = enc.head.predict(enc.features(x).astype(np.float64), z, readout)
        frame = pd.DataFrame(x, columns=list(FEATURES))
        frame["fsr"] = y + rng.normal(0, noise, N)
        out.append(Trial(frame=frame, meta={"surface": "steel", "tool": "soft"}))
    return out


def gate(enc: FixedEncoder, ts: list[Trial], **kw: Any) -> Any:
    return adapt_context(enc, ts, encoding="stream", **kw)  # type: ignore[arg-type]


def shifted_z(enc: FixedEncoder) -> NDArray[np.float64]:
    return np.asarray(enc.head.z0) + np.random.default_rng(3).normal(0, 1.5, enc.head.d_z)


def test_a_context_that_explains_the_regime_is_accepted_with_z_only(enc: FixedEncoder) -> None:
    # Sensor noise well above what the readout could still explain: z is enough.
    out = gate(enc, trials(enc, 5, shifted_z(enc), noise=10.0), mode="auto")
    v = out.validation
    assert out.decision == "accepted", out.reason
    assert v.folds == 5
    assert v.current is None
    assert v.z is not None
    assert v.z_readout is not None
    assert v.z < 0.97 * v.z0
    # z alone explains it: the readout does not earn its place, auto keeps z only.
    assert out.mode == "z"
    assert out.readout is None
    assert not v.z_readout <= 0.97 * v.z


def test_a_readout_change_makes_auto_pick_z_plus_readout(enc: FixedEncoder) -> None:
    h = enc.head
    readout = (np.asarray(h.readout_w) * -1.5, float(h.readout_b) + 1.0)
    out = gate(enc, trials(enc, 5, np.asarray(h.z0), readout), mode="auto")
    v = out.validation
    assert out.mode == "z+readout", out.reason
    assert v.z_readout is not None
    assert v.z is not None
    assert v.z_readout <= 0.97 * v.z
    assert out.decision == "accepted"
    assert out.readout is not None
    assert out.readout_dict() is not None
    # Asked for z only, the gate judges z only (and its figure is the same z-only one).
    only_z = gate(enc, trials(enc, 5, np.asarray(h.z0), readout), mode="z")
    assert only_z.mode == "z"
    assert only_z.validation.z == pytest.approx(v.z)


def test_no_gain_over_z0_is_rejected(enc: FixedEncoder) -> None:
    out = gate(enc, trials(enc, 5, np.asarray(enc.head.z0)), mode="auto")
    v = out.validation
    assert out.decision == "rejected"
    assert v.of(out.mode) is not None
    assert v.of(out.mode) > 0.97 * v.z0
    assert "z₀" in out.reason
    assert "needs ≤" in out.reason


def test_the_current_revision_must_be_beaten_too(enc: FixedEncoder) -> None:
    z = shifted_z(enc)
    ts = trials(enc, 5, z, seed=1)
    digests = [f"{i:064x}" for i in range(5)]
    incumbent = Candidate(z=z, support_digests=frozenset({"f" * 64}))
    kept = gate(enc, ts, mode="z", current=incumbent, digests=digests)
    assert kept.decision == "rejected", kept.reason
    assert kept.validation.current is not None
    assert kept.validation.current_trials == 5  # fitted on none of these trials
    assert kept.validation.new_on_current_trials == pytest.approx(kept.validation.z)
    assert "current revision" in kept.reason
    # A poor incumbent (z₀ itself) is beaten.
    poor = Candidate(z=np.asarray(enc.head.z0))
    assert gate(enc, ts, mode="z", current=poor, digests=digests).decision == "accepted"


def test_the_incumbent_is_scored_on_trials_it_was_not_fitted_on(enc: FixedEncoder) -> None:
    ts = trials(enc, 4, shifted_z(enc), seed=2)
    digests = [f"{i:064x}" for i in range(4)]
    incumbent = Candidate(z=np.asarray(enc.head.z0), support_digests=frozenset(digests[:3]))
    out = gate(enc, ts, mode="z", current=incumbent, digests=digests)
    assert out.validation.current_trials == 1


def test_one_trial_cannot_be_validated(enc: FixedEncoder) -> None:
    out = gate(enc, trials(enc, 1, shifted_z(enc)))
    assert out.decision == "rejected"
    assert "at least 2 support trials" in out.reason
    assert out.validation.z is None
    assert out.validation.folds == 1


def test_gate_off_accepts_but_still_measures(enc: FixedEncoder) -> None:
    out = gate(enc, trials(enc, 3, np.asarray(enc.head.z0)), mode="z", gate=False)
    assert out.decision == "accepted"
    assert out.reason.startswith("gate off (would have been rejected)")
    assert out.validation.z is not None


def test_bad_arguments_are_refused(enc: FixedEncoder) -> None:
    ts = trials(enc, 2, shifted_z(enc))
    with pytest.raises(ValueError, match="mode"):
        gate(enc, ts, mode="zz")
    with pytest.raises(ValueError, match="margin"):
        gate(enc, ts, margin=1.5)
    with pytest.raises(ValueError, match="digests"):
        gate(enc, ts, digests=["a" * 64])
