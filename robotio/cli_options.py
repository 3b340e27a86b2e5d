"""The `tipforce import` and `tipforce robot` command groups and their shared options."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

import_app = typer.Typer(
    help="Turn recordings (ROS bags, UR RTDE logs, instrument rigs, CSV) into trials.",
    no_args_is_help=True)
robot_app = typer.Typer(help="Connect a live robot (UR RTDE) to a server's stream.",
                        no_args_is_help=True)

Out = Annotated[Path, typer.Option("--out", help="Dataset directory (trials + manifest).")]
Surface = Annotated[str, typer.Option(help="Surface of the recording (wood, steel, composite).")]
Tool = Annotated[str, typer.Option(help="Tool of the recording (standard, hard, soft).")]
Split = Annotated[str, typer.Option(help="Manifest split of the trials (support, test, …).")]
Fmt = Annotated[str, typer.Option("--format", help="parquet or csv (with a JSON sidecar).")]
MinSeconds = Annotated[float, typer.Option(
    help="Drop continuous pieces shorter than this (s).")]
OnGap = Annotated[str, typer.Option(
    help="split: one trial per continuous piece; fail: refuse a recording with a gap.")]


def _fail(message: str) -> None:
    from rich.console import Console
    from rich.markup import escape

    # Messages quote mapping tables ("[context]"): printed as text, not as rich markup.
    Console(stderr=True).print(f"[red]error:[/red] {escape(message)}", highlight=False)
    raise typer.Exit(code=2)
