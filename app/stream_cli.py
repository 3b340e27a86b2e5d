"""`tipforce stream replay`: replay recorded trials at robot rate as N robots, live."""

from __future__ import annotations

from pathlib import Path

import typer

stream_app = typer.Typer(help="Stream samples to a server's WS /v2/models/{name}/stream.",
                         no_args_is_help=True)


@stream_app.command("replay")
def replay(
    files: list[Path] = typer.Argument(..., exists=True, dir_okay=False,
                                       help="Trial files (Parquet or CSV)."),
    url: str = typer.Option("http://127.0.0.1:8000", "--url", help="Server base URL."),
    model: str = typer.Option("tipforce-lstm", "--model", help="Model name."),
    version: str | None = typer.Option(None, "--version", help="Version number or alias."),
    robots: int = typer.Option(1, "--robots", min=1, max=5000,
                               help="Robots; robot i replays file i mod len(files)."),
    surface: str | None = typer.Option(None, "--surface",
                                       help="Context surface (default: the trial's)."),
    tool: str | None = typer.Option(None, "--tool", help="Context tool (default: the trial's)."),
    context: list[str] | None = typer.Option(
        None, "--context", metavar="LABEL=VALUE",
        help="A context label of the version (repeat, or a=1,b=2; default: the trial's)."),
    baseline: bool = typer.Option(False, "--baseline", help="Use the baseline context z₀."),
    strict: bool = typer.Option(False, "--strict",
                                help="A regime without a context is an error, not z₀."),
    rate: float = typer.Option(300.0, "--rate", min=1.0, help="Samples per second per robot."),
    frame: int = typer.Option(10, "--frame", min=1, help="Samples per frame."),
    loop: bool = typer.Option(False, "--loop", help="Start the trial again at its end."),
    duration: float | None = typer.Option(None, "--duration", help="Stop after this many s."),
    binary: bool = typer.Option(True, "--binary/--json", help="Frame format."),
    # envvar, not a default read from os.environ: a default would be printed by --help.
    api_key: str | None = typer.Option(None, "--api-key", envvar="TIPFORCE_API_KEY",
                                       show_default=False, show_envvar=False,
                                       help="API key (default $TIPFORCE_API_KEY; never shown)."),
) -> None:
    """Replay trials at robot rate as N robots; show live estimates against the FSR."""
    import asyncio

    from rich.console import Console

    from app.streaming.replay import ReplayConfig, run_replay

    labels = _labels(context or [])
    cfg = ReplayConfig(files=list(files), url=url, model=model, version=version,
                       robots=robots, surface=surface, tool=tool, baseline=baseline,
                       context=labels, strict=strict,
                       rate=rate, frame=frame, loop=loop, duration=duration, binary=binary,
                       api_key=api_key)
    console = Console()
    try:
        asyncio.run(run_replay(cfg, console))
    except KeyboardInterrupt:
        console.print("[yellow]stopped[/]")
    except OSError as exc:
        console.print(f"[red]cannot reach {url}: {exc}; is `tipforce serve` running?[/]")
        raise typer.Exit(1) from None


def _labels(items: list[str]) -> dict[str, str] | None:
    """Return ``--context`` options (``a=1``, repeated or comma-joined) as labels."""
    out: dict[str, str] = {}
    for item in items:
        for part in item.split(","):
            name, sep, value = (p.strip() for p in part.partition("="))
            if not sep or not name or not value:
                raise typer.BadParameter(f"{part!r} is not LABEL=VALUE", param_hint="--context")
            if name in out:
                raise typer.BadParameter(f"label {name!r} given twice", param_hint="--context")
            out[name] = value
    return out or None


def register(app: typer.Typer) -> None:
    """Add `tipforce stream ...` to the root app."""
    app.add_typer(stream_app, name="stream")
