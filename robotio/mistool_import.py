"""Import condition folders of instrument recordings into a dataset of the mis-tool schema."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from robotio.errors import RobotIOError
from robotio.mistool import (
    DEFAULT_RATE_HZ,
    ChannelSet,
    OffsetMode,
    Offsets,
    RawFile,
    condition_folders,
    data_files,
    fit_offsets,
    folder_context,
    folder_pose,
    mis_tool_schema,
    read_file,
    resample,
)
from robotio.output import write_trials
from signals.schema import SignalSchema
from signals.splits import stratified_holdout
from signals.trial import Format, Trial


@dataclass
class FolderReport:
    """What one condition folder gave."""

    folder: str
    context: dict[str, str]
    trials: int
    splits: dict[str, int]
    offsets: Offsets
    pose: dict[str, float] = field(default_factory=dict)


@dataclass
class MisToolImport:
    """The result of one import."""

    schema: SignalSchema
    files: list[Path]
    manifest: Path
    folders: list[FolderReport]


def _trial(raw: RawFile, *, schema: SignalSchema, context: dict[str, str], split: str,
           offsets: Offsets, pose: dict[str, float], readme: str) -> Trial:
    cols = raw.channels()
    for name, value in offsets.values.items():
        cols[name] = cols[name] - value
    res = resample(cols, schema.sample_rate_hz, source=raw.path.name)
    order = [*schema.columns, "gt_theta_jaw", "gt_load_command"]
    frame = pd.DataFrame({c: res[c] for c in order}, columns=order)
    meta = {
        "context": context, "split": split, "trial_id": raw.path.name.split(".")[0],
        "kind": "recorded", "pose": pose, "grid": raw.grid, "nominal": raw.nominal,
        "offsets": offsets.as_meta(),
        "source": {"file": f"{raw.path.parent.name}/{raw.path.name}", "rate_hz": 1000.0,
                   "rows": len(raw.data), "readme": readme,
                   "header": raw.header[:2]},
    }
    return Trial(frame=frame, meta=meta)


def _splits(raws: list[RawFile], *, base: bool, val_fraction: float, seed: int,
            split: str) -> list[str]:
    if not base:
        return [split] * len(raws)
    cells = [(r.grid.get("speed", 0), r.grid.get("load", i)) for i, r in enumerate(raws)]
    val = set(stratified_holdout(cells, val_fraction, seed))
    return ["val" if i in val else "train" for i in range(len(raws))]


def import_mis_tool(root: Path, out: Path, *, rate_hz: float = DEFAULT_RATE_HZ,
                    channels: ChannelSet = "default",
                    base: str | None = None, val_fraction: float = 0.2, seed: int = 0,
                    split: str = "support", fmt: Format = "parquet",
                    offsets: OffsetMode = "fit", context: Mapping[str, str] | None = None,
                    progress: Callable[[str, int, int], None] | None = None
                    ) -> MisToolImport:
    """Import every condition folder under ``root`` (or ``root`` itself) into ``out``.

    ``base``: the condition (folder name or its ``condition`` label) whose trials get
    ``train``/``val`` (a hold-out stratified over the speed × load grid); every other
    folder's trials get ``split``. ``context`` overrides the labels from folder names.
    """
    schema = mis_tool_schema(rate_hz, channels)
    folders = condition_folders(root)
    contexts = {}
    given = dict(context or {})
    for folder in folders:
        # Labels the options give in full need no folder name of the published pattern.
        ctx = {} if set(given) >= set(schema.context_labels) else folder_context(folder)
        ctx.update(given)
        contexts[folder] = schema.context(ctx, what=f"folder {folder.name}")
    if base is not None:
        named = [f for f, c in contexts.items() if base in (f.name, c["condition"])]
        exact = [f for f in named if f.name == base]
        named = exact or named
        if len(named) != 1:
            names = ", ".join(f.name for f in (named or folders))
            raise RobotIOError(
                f"--base {base!r} names {'no' if not named else len(named)} condition "
                f"folder(s) here ({names}); give the folder's full name", source=str(root))
        base = named[0].name
    trials: list[tuple[str, Trial]] = []
    reports = []
    total = sum(len(data_files(f)) for f in folders)
    done = 0
    for folder in folders:
        ctx = contexts[folder]
        raws = []
        for path in data_files(folder):
            raws.append(read_file(path))
            done += 1
            if progress is not None:
                progress(folder.name, done, total)
        is_base = base is not None and folder.name == base
        offs = fit_offsets(raws, offsets)
        pose, readme = folder_pose(folder)
        splits = _splits(raws, base=is_base, val_fraction=val_fraction, seed=seed, split=split)
        for raw, sp in zip(raws, splits, strict=True):
            trials.append((raw.path.name.split(".")[0],
                           _trial(raw, schema=schema, context=ctx, split=sp, offsets=offs,
                                  pose=pose, readme=readme)))
        reports.append(FolderReport(folder=folder.name, context=ctx, trials=len(raws),
                                    splits={s: splits.count(s) for s in sorted(set(splits))},
                                    offsets=offs, pose=pose))
    files, manifest = write_trials(
        out, trials, schema=schema, fmt=fmt,
        source={"kind": "mis-tool", "root": str(root), "offsets": offsets, "channels": channels,
                "base": base, "val_fraction": val_fraction, "seed": seed})
    return MisToolImport(schema=schema, files=files, manifest=manifest, folders=reports)


def grid_cells(trials: list[Trial]) -> list[tuple[int, int]]:
    """Return each imported trial's (speed, load) grid cell (for stratified splits)."""
    out = []
    for i, t in enumerate(trials):
        grid = t.meta.get("grid") or {}
        out.append((int(grid.get("speed", 0)), int(grid.get("load", i))))
    return out


def offsets_table(reports: list[FolderReport]) -> list[dict[str, object]]:
    """Return one row per folder with its offsets (for the CLI and the docs)."""
    return [{"folder": r.folder, **{k: round(v, 3) for k, v in r.offsets.values.items()},
             "trials": r.trials, **{f"n_{k}": v for k, v in r.splits.items()}}
            for r in reports]


__all__ = ["FolderReport", "MisToolImport", "grid_cells", "import_mis_tool",
           "offsets_table"]
