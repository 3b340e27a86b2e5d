"""`tipforce simulate` and `tipforce plot`: the simulator's command line."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

DEFAULT_REPORT_DIR = Path("docs/results/simulator")


def _fail(message: str) -> None:
    from rich.console import Console

    Console(stderr=True).print(f"[red]error:[/red] {message}")
    raise typer.Exit(code=2)


def simulate(
    out: Annotated[Path | None, typer.Option(
        "--out", help="Dataset directory to write (or the replay's output file).")] = None,
    surface: Annotated[str | None, typer.Option(
        help="Only this surface (wood, steel, composite); with --tool, one regime.")] = None,
    tool: Annotated[str | None, typer.Option(
        help="Only this tool (standard, hard, soft).")] = None,
    trials: Annotated[int, typer.Option(
        help="Trials to write for one regime (split train for the baseline, test otherwise).")
    ] = 10,
    seed: Annotated[int | None, typer.Option(
        help="Benchmark seed (trial seeds derive from it; default 0). With --replay: the "
             "noise/texture seed (default: the trial's recorded seed).")] = None,
    fmt: Annotated[str, typer.Option("--format", help="parquet or csv.")] = "parquet",
    set_: Annotated[list[str] | None, typer.Option(
        "--set", help="Override a parameter, key=value (repeatable), e.g. sponge.k1=1500.")
    ] = None,
    effects: Annotated[str | None, typer.Option(
        help="Switch effects on/off, e.g. +tracking_error,-depth_modulation.")] = None,
    oracle: Annotated[int, typer.Option(
        help="Extra in-domain training trials per shifted regime (upper bound).")] = 0,
    replay: Annotated[Path | None, typer.Option(
        help="Recorded trial whose sensor channels to predict from its joint path.")] = None,
    patch: Annotated[Path | None, typer.Option(
        help="With --replay: a `tipforce diagnose --nominal swab` REPORT.json whose simulator "
             "patch (effect switches, --set values) is applied on top.")] = None,
    report: Annotated[bool, typer.Option(
        help="Write the simulator report (ranges, history, regimes) on the dataset at --out "
             "(without --out: on a small set simulated now).")
    ] = False,
    report_dir: Annotated[Path, typer.Option(help="Where the report goes.")] = DEFAULT_REPORT_DIR,
    workers: Annotated[int, typer.Option(help="Simulation processes (at most 2).")] = 2,
    protocol: Annotated[str, typer.Option(
        help="Benchmark protocol (physics/data/protocols.toml): paper = one planned "
             "trajectory per regime and the F/T tared per trial; varied = every trial "
             "redraws its plan.")] = "paper",
) -> None:
    """Simulate swabbing trials: the nine-regime benchmark, one regime, a replay or the report."""
    from physics.params import ParameterError, parse_effects, parse_set

    if fmt not in ("parquet", "csv"):
        _fail(f"--format {fmt!r}: expected parquet or csv")
    try:
        overrides, switches = parse_set(set_ or []), parse_effects(effects)
        if replay is not None:
            _replay(replay, out, overrides, switches, seed, patch)
        elif patch is not None:
            _fail("--patch REPORT.json only goes with --replay FILE")
        elif report:
            _report(out, report_dir, seed=seed or 0)
        else:
            _generate(out, surface, tool, trials=trials, seed=seed or 0, fmt=fmt,
                      overrides=overrides,
                      effects=switches, oracle=oracle, workers=workers, protocol=protocol)
    except (ParameterError, ValueError, FileNotFoundError) as exc:
        _fail(str(exc))


def _generate(out: Path | None, surface: str | None, tool: str | None, *, trials: int,
              seed: int, fmt: str, overrides: dict[str, float], effects: dict[str, bool],
              oracle: int, workers: int, protocol: str = "paper") -> None:
    from rich.console import Console

    from physics.benchmark import load_protocol, write_benchmark, write_regime
    from physics.params import load_regime
    from physics.trial import BASELINE, Format

    if out is None:
        _fail("--out DIR is required: where should the trials go?")
        return
    fmt_: Format = "csv" if fmt == "csv" else "parquet"
    load_protocol(protocol)  # fail fast on an unknown name (ValueError → exit 2)
    if surface is None and tool is None:
        load_regime(*BASELINE, overrides=overrides, effects=effects)  # fail fast on typos
        path = write_benchmark(out, seed=seed, oracle=oracle, fmt=fmt_, overrides=overrides,
                               effects=effects, workers=workers, protocol=protocol)
    else:
        s, t = surface or BASELINE[0], tool or BASELINE[1]
        load_regime(s, t, overrides=overrides, effects=effects)
        if trials < 1:
            _fail(f"--trials {trials}: need at least one trial")
        path = write_regime(out, s, t, trials=trials, seed=seed, fmt=fmt_, overrides=overrides,
                            effects=effects, workers=workers, protocol=protocol)
    Console().print(f"wrote {path} (simulated data)")


def _replay(file: Path, out: Path | None, overrides: dict[str, float],
            effects: dict[str, bool], seed: int | None, patch: Path | None = None) -> None:
    from rich.console import Console

    from physics.replay import read_patch, replay_trial
    from physics.trial import read_trial, write_trial

    if out is None or out.suffix not in (".parquet", ".csv"):
        _fail("--replay FILE needs --out FILE2 ending in .parquet or .csv")
        return
    note = ""
    if patch is not None:
        fix = read_patch(patch)
        effects, overrides = fix.switches(effects), fix.parameters(overrides)
        note = f", patched from {patch}: {fix.describe()}"
    result = replay_trial(read_trial(file), overrides=overrides, effects=effects, seed=seed)
    Console().print(f"wrote {write_trial(result, out)} (replayed from {file}{note})")


def _report(out: Path | None, report_dir: Path, *, seed: int) -> None:
    from rich.console import Console

    from physics.dataset import MANIFEST
    from physics.report import write_report

    if out is not None and not (out / MANIFEST).exists():
        _fail(f"{out / MANIFEST} not found: write the benchmark first (tipforce simulate "
              f"--out {out}), or leave out --out to report on a small set simulated now")
    path = write_report(dataset=out, out_dir=report_dir, seed=seed)
    Console().print(f"wrote {path}")


def plot(
    file: Annotated[Path, typer.Argument(help="Trial file (.parquet or .csv).")],
    out: Annotated[Path | None, typer.Option(help="PNG to write (default: FILE with .png).")]
    = None,
) -> None:
    """Plot a trial: joints, torques, wrench, FSR and phases, as a PNG."""
    from rich.console import Console

    from physics.plot import plot_trial
    from physics.trial import TrialFormatError, read_trial

    try:
        trial = read_trial(file)
    except TrialFormatError as exc:
        _fail(str(exc))
        return
    path = plot_trial(trial, out or file.with_suffix(".png"))
    Console().print(f"wrote {path}")


def register(app: typer.Typer) -> None:
    """Add the simulator's commands to the root CLI."""
    app.command("simulate")(simulate)
    app.command("plot")(plot)
