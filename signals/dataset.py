"""Dataset layout: ``DIR/<regime>/trial_0000.parquet`` + ``DIR/manifest.json``.

The manifest lists every trial with its context, split and content digest, so a training
run can record exactly which data it saw (``manifest_digest``). A dataset of another
schema than the swab's names it in the manifest (``signal_schema``); its trials carry
their context labels in ``context``. A swab manifest (no ``signal_schema``) lists
``surface`` and ``tool`` per trial, as it always has.

Splits: the baseline regime has ``train`` and ``val``; every other regime has
``support`` (few-shot adaptation) and ``test``; ``oracle`` holds in-domain training
trials of shifted regimes.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from signals.schema import SchemaError, SignalSchema
from signals.swab import SWAB
from signals.trial import SCHEMA_META, Trial, read_trial

MANIFEST = "manifest.json"
MANIFEST_SCHEMA = "tipforce.dataset/1"
SPLITS = ("train", "val", "support", "test", "oracle")


@dataclass(frozen=True)
class TrialEntry:
    """One trial as listed in the manifest (``context``: its labels, for non-swab data)."""

    file: str  # relative to the dataset root, e.g. "wood__standard/trial_0000.parquet"
    surface: str
    tool: str
    split: str
    seed: int
    sha256: str
    context: dict[str, str] = field(default_factory=dict)

    @property
    def labels(self) -> dict[str, str]:
        """Return the context labels of the trial's regime."""
        return dict(self.context) if self.context else {"surface": self.surface,
                                                         "tool": self.tool}

    @property
    def regime(self) -> str:
        """Return the regime's folder name, e.g. ``wood__standard``."""
        return "__".join(self.labels.values())

    def matches(self, context: Mapping[str, str]) -> bool:
        """Return whether every given label has the given value."""
        labels = self.labels
        return all(labels.get(k) == str(v) for k, v in context.items())

    def to_dict(self) -> dict[str, Any]:
        """Return the manifest entry (``context`` only where the trial has one)."""
        doc: dict[str, Any] = {"file": self.file, "surface": self.surface, "tool": self.tool,
                               "split": self.split, "seed": self.seed, "sha256": self.sha256}
        if self.context:
            doc["context"] = dict(self.context)
        return doc

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> TrialEntry:
        """Read a manifest entry (older swab manifests have no ``context``)."""
        return cls(file=str(doc["file"]), surface=str(doc.get("surface", "")),
                   tool=str(doc.get("tool", "")), split=str(doc["split"]),
                   seed=int(doc.get("seed", 0)), sha256=str(doc["sha256"]),
                   context={str(k): str(v) for k, v in (doc.get("context") or {}).items()})


def _in_order(entry: TrialEntry, order: tuple[str, ...]) -> TrialEntry:
    """Return the entry with its context labels in the schema's order (JSON sorts them)."""
    if not entry.context:
        return entry
    ctx = {k: entry.context[k] for k in order if k in entry.context}
    ctx.update({k: v for k, v in entry.context.items() if k not in ctx})
    return replace(entry, context=ctx)


def entry_for(*, file: str, context: Mapping[str, str], split: str, seed: int, sha256: str,
              schema: SignalSchema = SWAB) -> TrialEntry:
    """Return the manifest entry of a trial of ``schema`` in regime ``context``."""
    ctx = schema.context(context)
    if schema == SWAB:
        return TrialEntry(file, ctx["surface"], ctx["tool"], split, seed, sha256)
    return TrialEntry(file, "", "", split, seed, sha256, ctx)


def file_digest(path: Path) -> str:
    """Return the sha256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_manifest(root: Path, entries: list[TrialEntry], info: dict[str, Any],
                   *, schema: SignalSchema | None = None) -> Path:
    """Write ``manifest.json`` listing the trials (sorted by file) and run information."""
    doc = {
        "schema": MANIFEST_SCHEMA,
        **info,
        "trials": [e.to_dict() for e in sorted(entries, key=lambda e: e.file)],
    }
    if schema is not None and schema != SWAB:
        doc[SCHEMA_META] = schema.to_dict()
    path = root / MANIFEST
    path.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return path


def read_manifest(root: Path) -> tuple[list[TrialEntry], dict[str, Any]]:
    """Return an existing manifest's entries and its other fields (nothing if absent)."""
    path = root / MANIFEST
    if not path.exists():
        return [], {}
    doc = json.loads(path.read_text())
    if doc.get("schema") != MANIFEST_SCHEMA:
        raise ValueError(f"{path}: schema {doc.get('schema')!r}, expected {MANIFEST_SCHEMA!r}")
    info = {k: v for k, v in doc.items() if k not in ("schema", "trials")}
    declared = info.get(SCHEMA_META)
    order = (SignalSchema.from_dict(declared) if declared else SWAB).context_labels
    return [_in_order(TrialEntry.from_dict(e), order) for e in doc["trials"]], info


class Dataset:
    """A dataset directory opened through its manifest."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        path = self.root / MANIFEST
        if not path.exists():
            raise FileNotFoundError(
                f"{path} not found: is {self.root} a dataset made by `tipforce simulate --out` "
                "or `tipforce import`?"
            )
        self.doc: dict[str, Any] = json.loads(path.read_text())
        if self.doc.get("schema") != MANIFEST_SCHEMA:
            raise ValueError(
                f"{path}: schema {self.doc.get('schema')!r}, expected {MANIFEST_SCHEMA!r}"
            )
        try:
            self.schema = (SignalSchema.from_dict(self.doc[SCHEMA_META])
                           if SCHEMA_META in self.doc else SWAB)
        except SchemaError as exc:
            raise ValueError(f"{path}: its signal schema is malformed: {exc}") from exc
        order = self.schema.context_labels
        self.entries = [_in_order(TrialEntry.from_dict(e), order) for e in self.doc["trials"]]

    @property
    def digest(self) -> str:
        """sha256 over the manifest's trial list: identifies the data a model saw."""
        blob = json.dumps([e.to_dict() for e in self.entries], sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()

    def regimes(self) -> list[str]:
        """Return the regime names present, sorted."""
        return sorted({e.regime for e in self.entries})

    def contexts(self) -> list[dict[str, str]]:
        """Return each regime's context labels once, sorted by regime name."""
        seen: dict[str, dict[str, str]] = {}
        for e in self.entries:
            seen.setdefault(e.regime, e.labels)
        return [seen[k] for k in sorted(seen)]

    def select(self, *, surface: str | None = None, tool: str | None = None,
               split: str | None = None, context: Mapping[str, str] | None = None
               ) -> list[TrialEntry]:
        """Return the entries matching every given field, in file order."""
        if split is not None and split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
        want = dict(context or {})
        if surface is not None:
            want["surface"] = surface
        if tool is not None:
            want["tool"] = tool
        return [e for e in self.entries
                if e.matches(want) and (split is None or e.split == split)]

    def load(self, entries: list[TrialEntry]) -> list[Trial]:
        """Read the trial files of the given entries, with their regime's FSR calibration.

        The calibration lives in the manifest (one per regime, fitted before the trials),
        so it is added to each trial's ``meta["calibration"]`` unless the file has one.
        """
        cal: dict[str, Any] = self.doc.get("calibration", {})
        trials = []
        for e in entries:
            trial = read_trial(self.root / e.file, schema=self.schema)
            if e.regime in cal:
                trial.meta.setdefault("calibration", cal[e.regime])
            trials.append(trial)
        return trials
