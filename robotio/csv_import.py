"""`tipforce import csv`: a user's own CSV logs, any signal set, into trials of their schema.

Each log is read through the mapping file (robotio.csv_mapping), its stamps checked and
its rate measured, cut at gaps and resampled to the schema's rate, anti-aliased
(robotio.resample.align, as the RTDE importer does). A log gives one trial named after
the file (``<stem>``), or ``<stem>_part<k>`` when gaps cut it into pieces; importing the
same file name again replaces its trials, other files' trials are kept. Every log is read
before anything is written, so a bad file leaves the dataset as it was.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from robotio.csv_log import CsvLog, read_log
from robotio.csv_mapping import CsvMapping, read_mapping
from robotio.errors import DatasetMismatchError, RobotIOError, TooShortError
from robotio.output import write_trials
from robotio.resample import GAP_FACTOR, Alignment, align
from signals.dataset import MANIFEST, SPLITS, read_manifest, write_manifest
from signals.schema import SchemaError, SignalSchema
from signals.trial import SCHEMA_META, Format, Trial, sidecar_path

STEM_RE = re.compile(r"[^A-Za-z0-9_.+-]+")


@dataclass
class LogReport:
    """What one CSV log gave."""

    file: Path
    rows: int
    rate_hz: float
    alignment: Alignment
    trials: list[str] = field(default_factory=list)  # file stems written
    notes: list[str] = field(default_factory=list)


@dataclass
class CsvImport:
    """The result of one `import csv`: the schema, the regime, what was written."""

    schema: SignalSchema
    context: dict[str, str]
    files: list[Path]
    manifest: Path
    logs: list[LogReport]
    labelled: bool


def resolve_context(mapping: CsvMapping, given: Mapping[str, str] | None) -> dict[str, str]:
    """Return the mapping's [context] updated by ``given`` (``--context``), checked."""
    given = dict(given or {})
    labels = mapping.schema.context_labels
    extra = [k for k in given if k not in labels]
    if extra:
        raise RobotIOError(f"--context names undeclared label(s) {extra}; schema "
                           f"{mapping.schema.name!r} ({mapping.path}) names a regime by "
                           f"{list(labels)}")
    ctx = {**mapping.context, **given}
    missing = [k for k in labels if k not in ctx]
    if missing:
        raise RobotIOError(f"no value for context label(s) {missing}: give them in [context] "
                           f"of {mapping.path} or as --context LABEL=VALUE")
    try:
        return mapping.schema.context(ctx, what="--context")
    except SchemaError as exc:
        raise RobotIOError(str(exc)) from exc


def check_out(out: Path, schema: SignalSchema) -> None:
    """Raise DatasetMismatchError unless ``out`` is new or holds trials of ``schema``."""
    if out.exists() and not out.is_dir():
        raise DatasetMismatchError("--out is a file, not a folder", source=str(out))
    try:
        entries, info = read_manifest(out)
    except (ValueError, KeyError) as exc:
        raise DatasetMismatchError(f"not a readable dataset manifest ({exc})",
                                   source=str(out / MANIFEST)) from exc
    declared = info.get(SCHEMA_META)
    if declared is None:
        if entries:
            raise DatasetMismatchError(
                f"holds UR5e swab trials; schema {schema.name!r} cannot join them: import "
                "into a new --out folder", source=str(out / MANIFEST))
        return
    try:
        other = SignalSchema.from_dict(declared)
    except SchemaError as exc:
        raise DatasetMismatchError(f"its signal schema is malformed ({exc})",
                                   source=str(out / MANIFEST)) from exc
    diff = other.differences(schema)
    if other.name != schema.name:
        diff.insert(0, f"name {schema.name!r}, expected {other.name!r}")
    if diff:
        raise DatasetMismatchError(
            f"holds trials of schema {other.name!r}; the mapping's schema differs ("
            + "; ".join(diff) + "): import into a new --out folder, or map the logs to "
            f"schema {other.name!r}", source=str(out / MANIFEST))


def _stems(files: Sequence[Path]) -> list[str]:
    stems: dict[str, Path] = {}
    for f in files:
        stem = STEM_RE.sub("_", f.name.rsplit(".", 1)[0] if "." in f.name else f.name)
        stem = stem.strip("._") or "log"
        if stem in stems:
            raise RobotIOError(f"two logs would make the same trial {stem!r} ({stems[stem]} "
                               f"and {f}): rename one, or import them separately into "
                               "different regimes", source=str(f))
        stems[stem] = f
    return list(stems)


def _frame(log: CsvLog, seg_data: Mapping[str, np.ndarray], n: int,
           schema: SignalSchema) -> pd.DataFrame:
    cols: dict[str, np.ndarray] = {"t": np.arange(n) / schema.sample_rate_hz}
    order = [*schema.columns[1:], *(c for c in log.columns if c not in schema.columns)]
    cols.update({c: seg_data[c] for c in order if c in seg_data})
    return pd.DataFrame(cols, columns=list(cols))


def _forget(out: Path, regime: str, stems: Sequence[str]) -> None:
    """Drop the trials that an earlier import of the same log names wrote (re-import)."""
    entries, info = read_manifest(out)
    if not entries:
        return
    pattern = re.compile(rf"^{re.escape(regime)}/(?:{'|'.join(map(re.escape, stems))})"
                         r"(?:_part\d+)?\.(?:parquet|csv)$")
    gone = [e for e in entries if pattern.match(e.file)]
    if not gone:
        return
    for e in gone:
        path = out / e.file
        path.unlink(missing_ok=True)
        if path.suffix == ".csv":
            sidecar_path(path).unlink(missing_ok=True)
    declared = info.pop(SCHEMA_META, None)
    schema = SignalSchema.from_dict(declared) if declared is not None else None
    write_manifest(out, [e for e in entries if e not in gone], info, schema=schema)


def import_csv(files: Sequence[Path], mapping: CsvMapping | Path, out: Path, *,
               context: Mapping[str, str] | None = None, split: str = "support",
               fmt: Format = "parquet", min_seconds: float = 1.0,
               gap_factor: float = GAP_FACTOR, split_gaps: bool = True) -> CsvImport:
    """Import CSV logs through a mapping file into ``out`` as trials of its schema."""
    if not isinstance(mapping, CsvMapping):
        mapping = read_mapping(mapping)
    schema = mapping.schema
    if split not in SPLITS:
        raise RobotIOError(f"--split {split!r}: expected one of {', '.join(SPLITS)}")
    if not files:
        raise RobotIOError("no CSV file given")
    ctx = resolve_context(mapping, context)
    check_out(out, schema)
    stems = _stems(files)
    rate = schema.sample_rate_hz
    trials: list[tuple[str, Trial]] = []
    logs: list[LogReport] = []
    for path, stem in zip(files, stems, strict=True):
        log = read_log(path, mapping)
        try:
            al = align([log.series()], source=str(path), rate_hz=rate, gap_factor=gap_factor,
                       min_seconds=min_seconds, split_gaps=split_gaps)
        except TooShortError as exc:
            raise TooShortError(f"{exc}; pass a smaller --min-seconds (now {min_seconds:g}) "
                                "to keep shorter pieces") from exc
        report = LogReport(file=path, rows=log.rows, rate_hz=al.rates_hz["log"], alignment=al)
        if report.rate_hz < rate:
            report.notes.append(f"upsampled from {report.rate_hz:.1f} Hz to {rate:g} Hz: the "
                                f"trials hold nothing above {report.rate_hz / 2:.1f} Hz")
        for k, seg in enumerate(al.segments):
            name = stem if len(al.segments) == 1 else f"{stem}_part{k + 1}"
            meta = {
                "context": ctx, "split": split, "trial_id": name, "kind": "recorded",
                "source": {"kind": "csv", "file": str(path), "rows": log.rows,
                           "rate_hz": round(report.rate_hz, 3), "mapping": str(mapping.path),
                           "mapping_sha256": mapping.sha256, "time_column": log.time_column,
                           "columns": mapping.to_meta()},
                "segment": {"index": k, "of": len(al.segments),
                            "start_s": round(seg.t0 - al.origin, 6), "start_stamp": seg.t0},
                "notes": report.notes,
            }
            trials.append((name, Trial(_frame(log, seg.data, seg.n, schema), meta)))
            report.trials.append(name)
        logs.append(report)
    _forget(out, schema.regime_name(ctx), stems)
    written, manifest = write_trials(
        out, trials, schema=schema, fmt=fmt,
        source={"kind": "csv", "mapping": str(mapping.path), "mapping_sha256": mapping.sha256,
                "split": split, "files": [str(f) for f in files]})
    return CsvImport(schema=schema, context=ctx, files=written, manifest=manifest, logs=logs,
                     labelled=mapping.label is not None and mapping.label.column is not None)


def describe(result: CsvImport) -> list[str]:
    """Return the lines the CLI prints about an import."""
    s = result.schema
    label = f"label {s.label.name} [{s.label.unit}]" if result.labelled else "unlabelled"
    lines = [f"schema {s.name}: {len(s.channels)} input(s), {label}, {s.sample_rate_hz:g} Hz; "
             f"context {s.context_key(result.context)}"]
    for r in result.logs:
        al = r.alignment
        lines.append(f"{r.file}: {r.rows} rows at {r.rate_hz:.1f} Hz → "
                     f"{len(r.trials)} trial(s) {', '.join(r.trials)}")
        lines += [f"  gap {g.describe(al.origin)}: split there" for g in al.gaps]
        lines += [f"  dropped {d}" for d in al.dropped]
        lines += [f"  note: {n}" for n in r.notes]
    lines.append(f"wrote {len(result.files)} trial(s); manifest {result.manifest}")
    return lines


__all__ = ["CsvImport", "LogReport", "check_out", "describe", "import_csv", "resolve_context"]
