"""Write imported segments as a dataset in the trial format: trials, sidecars, manifest."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from physics.dataset import (
    MANIFEST,
    TrialEntry,
    entry_for,
    file_digest,
    read_manifest,
    write_manifest,
)
from physics.trial import (
    COLUMNS,
    FEATURES,
    LABEL,
    SAMPLE_RATE_HZ,
    Format,
    Trial,
    check_regime,
    regime_name,
    write_trial,
)
from robotio.resample import Alignment, Segment
from signals.schema import SignalSchema
from signals.trial import SCHEMA_META


@dataclass
class ImportResult:
    """What an import wrote and what it left out."""

    files: list[Path]
    manifest: Path
    alignment: Alignment
    notes: list[str] = field(default_factory=list)


def segment_frame(segment: Segment, *, has_label: bool) -> pd.DataFrame:
    """The trial-format frame of one aligned segment (t from 0 at its first sample)."""
    n = segment.n
    cols: dict[str, np.ndarray] = {"t": np.arange(n) / SAMPLE_RATE_HZ}
    for c in FEATURES:
        cols[c] = segment.data[c]
    if has_label:
        # The FSR is ADC counts (integers, ≥ 0); the anti-aliasing filter rings slightly
        # around steps, so round back to counts and clip the small negative overshoot.
        cols[LABEL] = np.clip(np.round(segment.data[LABEL]), 0.0, None)
    return pd.DataFrame(cols, columns=[c for c in COLUMNS if c in cols])


def _existing(root: Path) -> tuple[list[TrialEntry], dict[str, Any]]:
    return read_manifest(root)


def write_segments(alignment: Alignment, out: Path, *, surface: str, tool: str,
                   split: str, fmt: Format, source: dict[str, Any], notes: list[str],
                   has_label: bool) -> ImportResult:
    """Write each segment as ``out/<surface>__<tool>/trial_NNNN.<fmt>`` and update the manifest.

    Trials already in ``out`` (an earlier import) are kept; new ones are numbered after them.
    """
    check_regime(surface, tool)
    entries, info = _existing(out)
    folder = regime_name(surface, tool)
    # Trial ids are unique per regime whatever the format (trial_0000.parquet and
    # trial_0000.csv would be the same trial to the manifest's readers).
    taken = {e.file.rsplit(".", 1)[0] for e in entries}
    taken |= {f"{folder}/{p.stem}" for p in (out / folder).glob("trial_*.*")}
    files: list[Path] = []
    index = 0
    for k, seg in enumerate(alignment.segments):
        while f"{folder}/trial_{index:04d}" in taken:
            index += 1
        rel = f"{folder}/trial_{index:04d}.{fmt}"
        taken.add(rel.rsplit(".", 1)[0])
        meta = {
            "surface": surface, "tool": tool, "trial_id": f"trial_{index:04d}",
            "split": split, "kind": "recorded", "source": source,
            "segment": {"index": k, "of": len(alignment.segments),
                        "start_s": round(seg.t0 - alignment.origin, 6),
                        "start_stamp": seg.t0},
            "rates_hz": {name: round(r, 3) for name, r in alignment.rates_hz.items()},
            "notes": notes,
        }
        path = write_trial(Trial(segment_frame(seg, has_label=has_label), meta), out / rel, fmt)
        files.append(path)
        entries.append(TrialEntry(file=rel, surface=surface, tool=tool, split=split, seed=0,
                                  sha256=file_digest(path)))
    info.setdefault("kind", "recorded")
    imports = list(info.get("imports", []))
    imports.append({"source": source, "files": [str(p.relative_to(out)) for p in files]})
    info["imports"] = imports
    manifest = write_manifest(out, entries, info)
    return ImportResult(files=files, manifest=manifest, alignment=alignment, notes=notes)


def write_trials(out: Path, trials: list[tuple[str, Trial]], *, schema: SignalSchema,
                 fmt: Format, source: dict[str, Any]) -> tuple[list[Path], Path]:
    """Write trials of any schema as ``out/<regime>/<name>.<fmt>`` and update the manifest.

    ``trials`` pairs each trial with its file stem; its metadata must hold ``context`` and
    ``split``. A trial already listed under the same file is replaced (a re-import is
    idempotent); the others are kept. The manifest's schema must match.
    """
    entries, info = _existing(out)
    declared = info.pop(SCHEMA_META, None)
    if declared is not None:
        diff = schema.differences(SignalSchema.from_dict(declared))
        if diff:
            raise ValueError(f"{out / MANIFEST} holds trials of another schema ("
                             + "; ".join(diff) + "); import into a new --out folder")
    elif entries:
        raise ValueError(f"{out / MANIFEST} holds swab trials; import into a new --out folder")
    written: list[Path] = []
    by_file = {e.file: e for e in entries}
    for stem, trial in trials:
        ctx = schema.context(trial.meta["context"], what=f"trial {stem}")
        rel = f"{schema.regime_name(ctx)}/{stem}.{fmt}"
        trial.meta["signal_schema"] = schema.to_dict()
        trial.meta["context"] = ctx
        path = write_trial(trial, out / rel, fmt)
        written.append(path)
        by_file[rel] = entry_for(file=rel, context=ctx, split=str(trial.meta["split"]),
                                 seed=int(trial.meta.get("seed", 0)), sha256=file_digest(path),
                                 schema=schema)
    info.setdefault("kind", "recorded")
    imports = list(info.get("imports", []))
    imports.append({"source": source, "files": [str(p.relative_to(out)) for p in written]})
    info["imports"] = imports
    manifest = write_manifest(out, list(by_file.values()), info, schema=schema)
    return written, manifest
