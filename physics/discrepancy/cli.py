"""`tipforce diagnose`: locate a sim-versus-real mismatch, name the missing physics, fit it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer


def _fail(message: str) -> None:
    from rich.console import Console

    Console(stderr=True).print(f"[red]error:[/red] {message}")
    raise typer.Exit(code=2)


def diagnose(
    recordings: Annotated[list[Path], typer.Argument(
        help="Trial files (swab) or CSV files with a header (lumped).")],
    out: Annotated[Path, typer.Option("--out", help="REPORT.json to write.")],
    nominal: Annotated[str, typer.Option(
        help="swab, or lumped[:mass,damper,spring,offset] (term=value fixes a nominal value).")
    ] = "swab",
    measured: Annotated[str | None, typer.Option(
        help="Column to explain (default fsr for swab).")] = None,
    motion: Annotated[str | None, typer.Option(
        help="Position-like column for lumped.")] = None,
    time: Annotated[str | None, typer.Option("--time", help="Time column, s.")] = None,
    rate: Annotated[float | None, typer.Option("--rate", help="Sample rate, Hz.")] = None,
    holdout: Annotated[float, typer.Option(
        help="Fraction of time blocks held out for the reported fit.")] = 0.25,
    figures: Annotated[Path | None, typer.Option(help="Directory for PNG figures.")] = None,
    input_: Annotated[list[str] | None, typer.Option(
        "--input", help="Known external input column added as a fitted lumped term.")] = None,
    effects: Annotated[str | None, typer.Option(
        help="swab: switch simulator effects, e.g. -sponge_hysteresis (as tipforce simulate).")
    ] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", help="swab: override a simulator parameter, key=value (repeatable).")] = None,
) -> None:
    """Diagnose recordings against a nominal model and write REPORT.json.

    `tipforce diagnose apply REPORT.json RECORDING --out PRED.csv` instead recomputes the
    corrected prediction of a lumped report on a recording (no refit).
    """
    from rich.console import Console

    if recordings and str(recordings[0]) == "apply":
        _apply(recordings[1:], out)
        return

    from physics.discrepancy.api import diagnose_files
    from physics.discrepancy.problem import DiagnosisError
    from physics.discrepancy.report import summary, to_report
    from physics.params import ParameterError, parse_set
    from physics.trial import TrialFormatError

    try:
        d = diagnose_files(recordings, nominal, measured=measured, motion=motion,
                           time_col=time, rate=rate, holdout=holdout,
                           inputs=tuple(input_ or ()), effects=effects,
                           overrides=parse_set(set_ or []))
    except (DiagnosisError, TrialFormatError, ParameterError) as exc:
        _fail(str(exc))
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(to_report(d), indent=1) + "\n")
    console = Console()
    for line in summary(d):
        console.print(line)
    console.print(f"wrote {out}")
    if figures is not None:
        from physics.discrepancy.figures import write_figures

        for path in write_figures(d, figures):
            console.print(f"wrote {path}")


def _apply(args: list[Path], out: Path) -> None:
    """Run `diagnose apply REPORT.json RECORDING --out PRED.csv`."""
    from rich.console import Console

    from physics.discrepancy.apply import apply_file
    from physics.discrepancy.problem import DiagnosisError

    if len(args) != 2:
        _fail(f"diagnose apply takes REPORT.json RECORDING (got {len(args)} paths)")
        return
    try:
        frame = apply_file(args[0], args[1], out)
    except DiagnosisError as exc:
        _fail(str(exc))
        return
    measured = str(frame.columns[1])
    y = frame[measured].to_numpy()
    for col in ("nominal", "corrected"):
        rmse = float(((y - frame[col].to_numpy()) ** 2).mean() ** 0.5)
        Console().print(f"{col}: RMSE {rmse:.4g} {measured} over {len(frame)} samples")
    Console().print(f"wrote {out}")


def register(app: typer.Typer) -> None:
    """Add `diagnose` to the root CLI."""
    app.command("diagnose")(diagnose)
