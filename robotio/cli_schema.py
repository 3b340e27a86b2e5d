"""`tipforce import mis-tool` and `tipforce import csv`: recordings of any signal set."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from robotio.cli_options import Fmt, MinSeconds, OnGap, Out, Split, _fail, import_app


def parse_context(items: list[str] | None) -> dict[str, str]:
    """Parse ``--context k=v`` options (repeatable, or comma-separated) into labels."""
    out: dict[str, str] = {}
    for item in items or []:
        for part in item.split(","):
            name, sep, value = part.partition("=")
            if not sep or not name.strip() or not value.strip():
                raise ValueError(f"--context {part!r}: expected LABEL=VALUE")
            out[name.strip()] = value.strip()
    return out


@import_app.command("mis-tool")
def mis_tool(
    root: Annotated[Path, typer.Argument(
        help="A Tool_<n>_<type>_<jaw>_<condition> folder, or a folder of them (files "
             "*.TXT or *.TXT.xz as published).")],
    out: Out,
    rate: Annotated[float, typer.Option(
        help="Model sample rate (Hz): the 1 kHz files are resampled, anti-aliased.")] = 50.0,
    channels: Annotated[str, typer.Option(
        help="default: encoder rates, input torque, current, command; all: also the absolute "
             "angles (they move with the jaw stop position: see the docs).")] = "default",
    base: Annotated[str | None, typer.Option(
        help="The base condition (folder or condition label, e.g. 4): its trials get "
             "train/val, stratified over the speed × load grid.")] = None,
    val_fraction: Annotated[float, typer.Option(help="Share of the base trials for val.")
                            ] = 0.2,
    seed: Annotated[int, typer.Option(help="Seed of the base condition's split.")] = 0,
    split: Annotated[str, typer.Option(help="Split of the other conditions' trials.")
                     ] = "support",
    offsets: Annotated[str, typer.Option(
        help="fit: subtract each folder's torque/current offsets (the reading at zero "
             "commanded load, from the trial means); none: raw readings.")] = "fit",
    context: Annotated[list[str] | None, typer.Option(
        help="LABEL=VALUE overriding the labels from folder names (instrument, jaw, "
             "condition); repeatable.")] = None,
    fmt: Fmt = "parquet",
) -> None:
    """Import published da Vinci instrument recordings (MRDLab mis-tool) as trials."""
    from rich.console import Console
    from rich.progress import Progress

    from robotio.errors import RobotIOError
    from robotio.mistool_import import import_mis_tool
    from signals.schema import SchemaError

    if channels not in ("default", "all"):
        _fail(f"--channels {channels!r}: expected default or all")
    if offsets not in ("fit", "none"):
        _fail(f"--offsets {offsets!r}: expected fit or none")
    if fmt not in ("parquet", "csv"):
        _fail(f"--format {fmt!r}: expected parquet or csv")
    console = Console(highlight=False)
    try:
        labels = parse_context(context)
        with Progress(console=console, transient=True) as bar:
            task = bar.add_task("reading", total=None)

            def step(folder: str, done: int, total: int) -> None:
                bar.update(task, total=total, completed=done, description=folder)

            result = import_mis_tool(root, out, rate_hz=rate, base=base,
                                     channels="all" if channels == "all" else "default",
                                     val_fraction=val_fraction, seed=seed, split=split,
                                     fmt="csv" if fmt == "csv" else "parquet",
                                     offsets="fit" if offsets == "fit" else "none",
                                     context=labels, progress=step)
    except (RobotIOError, SchemaError, ValueError) as exc:
        _fail(str(exc))
        return
    for r in result.folders:
        offs = ", ".join(f"{k} {v:+.3f}" for k, v in r.offsets.values.items()) or "none"
        splits = ", ".join(f"{k} {v}" for k, v in r.splits.items())
        pose = ", ".join(f"{k} {v:+g}" for k, v in r.pose.items())
        console.print(f"{r.folder}: {r.trials} trials ({splits}); offsets {offs}"
                      + (f"; pose {pose}" if pose else ""))
    console.print(f"wrote {len(result.files)} trials at {rate:g} Hz; manifest {result.manifest}")


@import_app.command("csv")
def csv_logs(
    files: Annotated[list[Path], typer.Argument(
        help="CSV logs (any delimiter), one trial each (split at gaps).")],
    map_: Annotated[Path, typer.Option(
        "--map", help="Mapping file (TOML): the schema, each channel's column, unit, scale "
                      "and offset, the label, the file layout and default context labels "
                      "(docs/results/robotio.md).")],
    out: Out,
    context: Annotated[list[str] | None, typer.Option(
        help="LABEL=VALUE overriding the mapping's context table; repeatable.")] = None,
    split: Split = "support",
    fmt: Fmt = "parquet",
    min_seconds: MinSeconds = 1.0,
    on_gap: OnGap = "split",
) -> None:
    """Import your own CSV logs through a mapping file: resampled to its rate, anti-aliased."""
    from rich.console import Console

    from robotio.csv_import import describe, import_csv
    from robotio.errors import RobotIOError
    from signals.schema import SchemaError

    if fmt not in ("parquet", "csv"):
        _fail(f"--format {fmt!r}: expected parquet or csv")
    if on_gap not in ("split", "fail"):
        _fail(f"--on-gap {on_gap!r}: expected split or fail")
    try:
        result = import_csv(files, map_, out, context=parse_context(context), split=split,
                            fmt="csv" if fmt == "csv" else "parquet", min_seconds=min_seconds,
                            split_gaps=on_gap == "split")
    except (RobotIOError, SchemaError, ValueError) as exc:
        _fail(str(exc))
        return
    console = Console(highlight=False)
    for line in describe(result):
        console.print(line, markup=False, soft_wrap=True)
