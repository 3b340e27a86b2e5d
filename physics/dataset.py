"""Benchmark dataset layout: ``DIR/<surface>__<tool>/trial_0000.parquet`` + ``DIR/manifest.json``.

The manifest lists every trial with its regime, split and content digest, so a training
run can record exactly which data it saw (``manifest_digest``).

Splits: the baseline regime (wood × standard) has ``train`` and ``val``; every other
regime has ``support`` (few-shot adaptation) and ``test``; ``--oracle N`` adds an
``oracle`` split of N in-domain training trials per shifted regime.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from physics.trial import Trial, read_trial, regime_name

MANIFEST = "manifest.json"
MANIFEST_SCHEMA = "tipforce.dataset/1"
SPLITS = ("train", "val", "support", "test", "oracle")


@dataclass(frozen=True)
class TrialEntry:
    """One trial as listed in the manifest."""

    file: str  # relative to the dataset root, e.g. "wood__standard/trial_0000.parquet"
    surface: str
    tool: str
    split: str
    seed: int
    sha256: str

    @property
    def regime(self) -> str:
        return regime_name(self.surface, self.tool)


def file_digest(path: Path) -> str:
    """Return the sha256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_manifest(root: Path, entries: list[TrialEntry], info: dict[str, Any]) -> Path:
    """Write ``manifest.json`` listing the trials (sorted by file) and run information."""
    doc = {
        "schema": MANIFEST_SCHEMA,
        **info,
        "trials": [e.__dict__ for e in sorted(entries, key=lambda e: e.file)],
    }
    path = root / MANIFEST
    path.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return path


class Dataset:
    """A benchmark directory opened through its manifest."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        path = self.root / MANIFEST
        if not path.exists():
            raise FileNotFoundError(
                f"{path} not found: is {self.root} a dataset made by `tipforce simulate --out`?"
            )
        self.doc: dict[str, Any] = json.loads(path.read_text())
        if self.doc.get("schema") != MANIFEST_SCHEMA:
            raise ValueError(
                f"{path}: schema {self.doc.get('schema')!r}, expected {MANIFEST_SCHEMA!r}"
            )
        self.entries = [TrialEntry(**e) for e in self.doc["trials"]]

    @property
    def digest(self) -> str:
        """sha256 over the manifest's trial list: identifies the data a model saw."""
        blob = json.dumps([e.__dict__ for e in self.entries], sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()

    def regimes(self) -> list[str]:
        """Return the regime names present, sorted."""
        return sorted({e.regime for e in self.entries})

    def select(self, *, surface: str | None = None, tool: str | None = None,
               split: str | None = None) -> list[TrialEntry]:
        """Return the entries matching every given field, in file order."""
        if split is not None and split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
        return [
            e for e in self.entries
            if (surface is None or e.surface == surface)
            and (tool is None or e.tool == tool)
            and (split is None or e.split == split)
        ]

    def load(self, entries: list[TrialEntry]) -> list[Trial]:
        """Read the trial files of the given entries, with their regime's FSR calibration.

        The calibration lives in the manifest (one per regime, fitted before the trials),
        so it is added to each trial's ``meta["calibration"]`` unless the file has one.
        """
        cal: dict[str, Any] = self.doc.get("calibration", {})
        trials = []
        for e in entries:
            trial = read_trial(self.root / e.file)
            if e.regime in cal:
                trial.meta.setdefault("calibration", cal[e.regime])
            trials.append(trial)
        return trials
