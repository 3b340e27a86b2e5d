"""Trials → normalised arrays, strict trial-level splits, feature masks and windows.

A *window* is the T samples ending at a labelled sample; windows near a trial's start
are edge-padded (the first sample repeated), so every labelled sample has one and every
formulation is scored on the same samples. Normalisation statistics come from the
training trials only and travel with the model.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from physics.dataset import Dataset, TrialEntry
from physics.trial import BASELINE, Trial
from signals.schema import SignalSchema
from signals.swab import SWAB

log = logging.getLogger(__name__)

#: Input ablations of Table III: name → feature groups removed.
ABLATIONS: dict[str, tuple[str, ...]] = {
    "full": (),
    "no_velocity": ("velocity",),
    "no_torque": ("torque",),
    "no_ft": ("ft",),
}


def select_features(drop: Sequence[str] = (), schema: SignalSchema = SWAB) -> list[str]:
    """Return the schema's inputs left after removing the named channel groups (or channels)."""
    groups = schema.groups()
    names = schema.feature_names
    unknown = [g for g in drop if g not in groups and g not in names]
    if unknown:
        raise ValueError(
            f"unknown feature group(s) {unknown}; expected any of {', '.join(groups)} "
            f"(groups of schema {schema.name!r}) or a channel name"
        )
    removed = {c for g in drop for c in groups.get(g, (g,))}
    left = [c for c in names if c not in removed]
    if not left:
        raise ValueError(f"removing {list(drop)} leaves no input channel")
    return left


@dataclass
class Normalisation:
    """Per-feature input statistics and label statistics, from training trials only."""

    x_mean: np.ndarray  # (F,) float32
    x_std: np.ndarray  # (F,) float32
    y_mean: float
    y_std: float

    @classmethod
    def fit(cls, xs: Sequence[np.ndarray], ys: Sequence[np.ndarray]) -> Normalisation:
        """Compute statistics over the given (N, F) inputs and (N,) labels (NaN ignored)."""
        x = np.concatenate(list(xs)).astype(np.float64)
        y = np.concatenate(list(ys)).astype(np.float64)
        y = y[np.isfinite(y)]
        std = x.std(axis=0)
        # A constant input (e.g. a joint that never moves) must not blow up to inf.
        std[std < 1e-8] = 1.0
        y_std = float(y.std()) if y.size else 1.0
        return cls(x.mean(axis=0).astype(np.float32), std.astype(np.float32),
                   float(y.mean()) if y.size else 0.0, y_std if y_std > 1e-8 else 1.0)

    def x(self, raw: np.ndarray) -> np.ndarray:
        """Map raw inputs (..., F) to normalised float32."""
        out: np.ndarray = ((raw - self.x_mean) / self.x_std).astype(np.float32)
        return out

    def y(self, adc: np.ndarray) -> np.ndarray:
        """Map ADC labels to normalised float32."""
        out: np.ndarray = ((adc - self.y_mean) / self.y_std).astype(np.float32)
        return out

    def adc(self, y_norm: np.ndarray) -> np.ndarray:
        """Map normalised outputs back to ADC counts."""
        out: np.ndarray = np.asarray(y_norm, dtype=np.float64) * self.y_std + self.y_mean
        return out

    def to_dict(self) -> dict[str, Any]:
        """Return plain lists and floats (safe for torch.load(weights_only=True) and JSON)."""
        return {"x_mean": self.x_mean.tolist(), "x_std": self.x_std.tolist(),
                "y_mean": self.y_mean, "y_std": self.y_std}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Normalisation:
        """Rebuild from ``to_dict`` output."""
        return cls(np.asarray(d["x_mean"], np.float32), np.asarray(d["x_std"], np.float32),
                   float(d["y_mean"]), float(d["y_std"]))


@dataclass
class TrialData:
    """One trial ready for a model: normalised inputs and labels, plus raw labels."""

    name: str
    x: np.ndarray  # (N, F) normalised float32
    y: np.ndarray  # (N,) normalised float32, NaN where unlabelled
    y_adc: np.ndarray  # (N,) ADC counts, NaN where unlabelled
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.y)

    @property
    def labelled(self) -> np.ndarray:
        """Indices of the labelled samples."""
        return np.flatnonzero(np.isfinite(self.y))


def raw_arrays(trial: Trial, features: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Return raw inputs (N, F) for ``features`` and the label (N,), NaN if unlabelled."""
    x = trial.frame.loc[:, list(features)].to_numpy(dtype=np.float32)
    y = (trial.label() if trial.has_label
         else np.full(len(trial.frame), np.nan, np.float32))
    return x, y


def prepare(trials: Sequence[Trial], names: Sequence[str], features: Sequence[str],
            norm: Normalisation) -> list[TrialData]:
    """Normalise trials with ``norm`` (statistics fitted elsewhere)."""
    out = []
    for trial, name in zip(trials, names, strict=True):
        x, y = raw_arrays(trial, features)
        out.append(TrialData(name, norm.x(x), norm.y(y), y.astype(np.float64), trial.meta))
    return out


@dataclass
class Splits:
    """Training and validation trials of one regime, ready for a model."""

    train: list[TrialData]
    val: list[TrialData]
    norm: Normalisation
    features: list[str]
    digest: str  # manifest digest + the exact training files: identifies what was seen
    schema: SignalSchema = SWAB
    context: dict[str, str] = field(default_factory=dict)  # the regime trained on


def check_disjoint(*groups: Sequence[TrialEntry]) -> None:
    """Raise ValueError if any trial file or content digest appears in two splits."""
    seen: dict[str, int] = {}
    for i, group in enumerate(groups):
        for e in group:
            for key in (e.file, e.sha256):
                if seen.get(key, i) != i:
                    raise ValueError(
                        f"trial {e.file} appears in two splits; regenerate the dataset "
                        "(`tipforce simulate --out DIR`) so every trial is in one split"
                    )
                seen[key] = i


def subset_entries(entries: Sequence[TrialEntry], fraction: float, seed: int
                   ) -> list[TrialEntry]:
    """Return ⌊fraction·n⌋ (≥ 1) entries drawn without replacement, in file order."""
    if not 0 < fraction <= 1:
        raise ValueError(f"train fraction must be in (0, 1], got {fraction}")
    n = max(1, int(fraction * len(entries) + 1e-9))
    if n >= len(entries):
        return list(entries)
    pick = np.random.default_rng(seed).choice(len(entries), size=n, replace=False)
    return [entries[i] for i in sorted(pick)]


def base_context(ds: Dataset, regime: tuple[str, str] | Mapping[str, str] | None = None
                 ) -> dict[str, str]:
    """Return the regime to train on: given, else the swab baseline, else the only one with
    ``train`` trials."""
    if isinstance(regime, Mapping):
        return ds.schema.context(regime, what="--context")
    if regime is not None:
        return {"surface": regime[0], "tool": regime[1]}
    if ds.schema == SWAB:
        return {"surface": BASELINE[0], "tool": BASELINE[1]}
    found = {e.regime: e.labels for e in ds.entries if e.split == "train"}
    if len(found) != 1:
        raise ValueError(
            f"{ds.root}: {len(found)} regimes have train trials ({', '.join(sorted(found))}); "
            "name the one to train on (--context LABEL=VALUE)")
    return ds.schema.context(next(iter(found.values())))


def load_splits(root: str | Path, *, drop: Sequence[str] = (), train_fraction: float = 1.0,
                subset_seed: int = 0,
                regime: tuple[str, str] | Mapping[str, str] | None = None) -> Splits:
    """Load a regime's train/val trials, fit normalisation on train, return both splits.

    ``regime``: (surface, tool) of a swab benchmark, or the context labels of any dataset;
    by default the swab baseline, or the one regime of a dataset that has train trials.
    """
    import hashlib

    ds = Dataset(root)
    context = base_context(ds, regime)
    name = " × ".join(context.values())
    train_e = ds.select(context=context, split="train")
    val_e = ds.select(context=context, split="val")
    if not train_e or not val_e:
        raise ValueError(
            f"{root}: no train/val trials for {name}; found splits "
            f"{sorted({e.split for e in ds.select(context=context)})}"
        )
    check_disjoint(train_e, val_e)
    train_e = subset_entries(train_e, train_fraction, subset_seed)
    features = select_features(drop, ds.schema)
    train_raw, val_raw = ds.load(train_e), ds.load(val_e)
    arrays = [raw_arrays(t, features) for t in train_raw]
    norm = Normalisation.fit([a[0] for a in arrays], [a[1] for a in arrays])
    blob = "|".join([ds.digest, *(e.sha256 for e in train_e)]).encode()
    log.info("loaded %d train / %d val trials (%s, %d features)",
             len(train_e), len(val_e), name, len(features))
    return Splits(
        train=prepare(train_raw, [e.file for e in train_e], features, norm),
        val=prepare(val_raw, [e.file for e in val_e], features, norm),
        norm=norm, features=features, digest=hashlib.sha256(blob).hexdigest(),
        schema=ds.schema, context=context,
    )


class Windows:
    """Windows of length W ending at chosen samples of several trials, gathered fast.

    All trials are edge-padded by W−1 samples and concatenated once; ``unfold`` then
    gives every window as a view, so a batch is one gather instead of a Python loop.
    Labels are NaN on the padding, so losses there are masked.
    """

    def __init__(self, trials: Sequence[TrialData], W: int) -> None:
        self.W = W
        xs, ys, self.offsets = [], [], []
        pos = 0
        for tr in trials:
            pad_x = np.repeat(tr.x[:1], W - 1, axis=0)
            xs += [pad_x, tr.x]
            ys += [np.full(W - 1, np.nan, np.float32), tr.y]
            self.offsets.append(pos)
            pos += len(tr) + W - 1
        self.x = torch.from_numpy(np.concatenate(xs))  # (M, F)
        self.y = torch.from_numpy(np.concatenate(ys))  # (M,)
        self.x_win = self.x.unfold(0, W, 1)  # (M-W+1, F, W) view
        self.y_win = self.y.unfold(0, W, 1)  # (M-W+1, W) view
        self.trials = list(trials)

    def index(self, trial: int, t: np.ndarray) -> np.ndarray:
        """Return row indices of the windows ending at samples ``t`` of trial ``trial``."""
        rows: np.ndarray = self.offsets[trial] + np.asarray(t)
        return rows

    def ends(self, stride: int = 1, labelled_only: bool = True) -> np.ndarray:
        """Return row indices of windows ending at every ``stride``-th (labelled) sample."""
        rows = []
        for i, tr in enumerate(self.trials):
            t = tr.labelled if labelled_only else np.arange(len(tr))
            rows.append(self.index(i, t[::stride]))
        return np.concatenate(rows) if rows else np.zeros(0, np.int64)

    def batch(self, rows: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """Gather windows: inputs (B, W, F) and labels (B, W)."""
        idx = torch.as_tensor(rows, dtype=torch.long)
        return self.x_win[idx].transpose(1, 2).contiguous(), self.y_win[idx].contiguous()
