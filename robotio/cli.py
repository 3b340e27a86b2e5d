"""`tipforce import rosbag|rtde` and `tipforce robot stream`: recordings in, live robots out.

Only typer is imported here; numpy, scipy, pandas, rosbags and ur_rtde load inside the
commands, so `tipforce --help` stays fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

if TYPE_CHECKING:
    from collections.abc import Callable

    from robotio.output import ImportResult

from robotio.cli_options import (
    Fmt,
    MinSeconds,
    OnGap,
    Out,
    Split,
    Surface,
    Tool,
    _fail,
    import_app,
    robot_app,
)


def _check(fmt: str, on_gap: str) -> None:
    if fmt not in ("parquet", "csv"):
        _fail(f"--format {fmt!r}: expected parquet or csv")
    if on_gap not in ("split", "fail"):
        _fail(f"--on-gap {on_gap!r}: expected split or fail")


def _run_import(importer: Callable[..., ImportResult], source: Path, out: Path, *, fmt: str,
                on_gap: str, **options: Any) -> None:
    """Check the shared options, run one importer, and report or fail with a clear error."""
    from robotio.errors import RobotIOError

    _check(fmt, on_gap)
    try:
        result = importer(source, out, fmt="csv" if fmt == "csv" else "parquet",
                          split_gaps=on_gap == "split", **options)
    except (RobotIOError, ValueError) as exc:
        _fail(str(exc))
        return
    _report(result)


def _report(result: ImportResult) -> None:
    from rich.console import Console

    console = Console(highlight=False)
    al = result.alignment
    rates = ", ".join(f"{k} {v:.1f} Hz" for k, v in al.rates_hz.items())
    console.print(f"streams: {rates} → 300 Hz")
    for gap in al.gaps:
        console.print(f"[yellow]gap[/yellow] {gap.describe(al.origin)}: split there")
    for piece in al.dropped:
        console.print(f"[yellow]dropped[/yellow] {piece}")
    for note in result.notes:
        console.print(f"note: {note}")
    for path, seg in zip(result.files, al.segments, strict=True):
        console.print(f"wrote {path} ({seg.n} samples, {seg.n / 300:.2f} s, from "
                      f"t = {seg.t0 - al.origin:.3f} s)")
    console.print(f"manifest {result.manifest}")


@import_app.command("rosbag")
def rosbag(
    bag: Annotated[Path, typer.Argument(help="ROS 1 .bag, ROS 2 bag folder, .db3 or .mcap.")],
    out: Out,
    surface: Surface,
    tool: Tool,
    joint_states: Annotated[str, typer.Option(
        help="sensor_msgs/JointState topic (q, dq, tau from position, velocity, effort).")
    ] = "/joint_states",
    wrench: Annotated[str, typer.Option(help="geometry_msgs/WrenchStamped topic.")
                      ] = "/force_torque_sensor_broadcaster/wrench",
    fsr: Annotated[str, typer.Option(
        help="std_msgs number topic with the FSR in ADC counts ('' for unlabelled trials).")
    ] = "/fsr",
    split: Split = "support",
    fmt: Fmt = "parquet",
    min_seconds: MinSeconds = 1.0,
    on_gap: OnGap = "split",
) -> None:
    """Import a ROS bag: joints reordered to UR order, stamps aligned, 300 Hz, anti-aliased."""
    from robotio.importers import import_rosbag

    _run_import(import_rosbag, bag, out, fmt=fmt, on_gap=on_gap, surface=surface, tool=tool,
                joint_states=joint_states, wrench=wrench, fsr=fsr or None, split=split,
                min_seconds=min_seconds)


@import_app.command("rtde")
def rtde(
    log: Annotated[Path, typer.Argument(help="RTDE CSV log (ur_rtde startFileRecording).")],
    out: Out,
    surface: Surface,
    tool: Tool,
    fsr_column: Annotated[str, typer.Option(
        help="Column with the FSR ('' for unlabelled trials), e.g. standard_analog_input0.")
    ] = "fsr",
    fsr_scale: Annotated[float, typer.Option(
        help="ADC counts per unit of the FSR column (e.g. counts per volt).")] = 1.0,
    wrench: Annotated[str, typer.Option(
        help="actual_TCP_force (rotated to the TCP frame if the log has actual_TCP_pose) "
             "or ft_raw_wrench.")] = "actual_TCP_force",
    map_: Annotated[list[str] | None, typer.Option(
        "--map", help="NAME=COLUMN for variant names (repeatable); for a vector, the prefix "
                      "of its 6 columns: --map actual_q=q (q_0..q_5), --map timestamp=time.")
    ] = None,
    split: Split = "support",
    fmt: Fmt = "parquet",
    min_seconds: MinSeconds = 1.0,
    on_gap: OnGap = "split",
) -> None:
    """Import a UR RTDE CSV log (500 Hz e-Series, 125 Hz CB3) as 300 Hz trials."""
    from robotio.errors import RobotIOError
    from robotio.importers import import_rtde
    from robotio.rtde import parse_map

    try:
        mapping = parse_map(map_ or [])
    except (RobotIOError, ValueError) as exc:
        _fail(str(exc))
        return
    _run_import(import_rtde, log, out, fmt=fmt, on_gap=on_gap, surface=surface, tool=tool,
                mapping=mapping, fsr_column=fsr_column or None, fsr_scale=fsr_scale,
                wrench=wrench, split=split, min_seconds=min_seconds)


@robot_app.command("stream")
def stream(
    url: Annotated[str, typer.Option(help="Server base URL.")] = "http://127.0.0.1:8000",
    robot_ip: Annotated[str | None, typer.Option(
        help="UR controller (or URSim) address: read RTDE live with ur_rtde.")] = None,
    replay: Annotated[Path | None, typer.Option(
        help="Instead of a robot: an RTDE CSV log replayed in real time.")] = None,
    model: Annotated[str, typer.Option(help="Model name.")] = "tipforce-lstm",
    version: Annotated[str | None, typer.Option(help="Version number or alias.")] = None,
    surface: Annotated[str | None, typer.Option(help="Context surface.")] = None,
    tool: Annotated[str | None, typer.Option(help="Context tool.")] = None,
    log: Annotated[Path | None, typer.Option(
        help="Write what was streamed as a trial (.parquet/.csv) and the estimates beside it "
             "(<name>.estimates.csv).")] = None,
    frequency: Annotated[float, typer.Option(help="RTDE rate asked of the robot (Hz).")
                         ] = 500.0,
    wrench: Annotated[str | None, typer.Option(
        help="ft_raw_wrench (sensor frame; live default) or actual_TCP_force (base frame; "
             "--replay default, rotated to the TCP frame if the log has actual_TCP_pose).")
    ] = None,
    frame: Annotated[int, typer.Option(min=1, help="300 Hz samples per frame sent.")] = 10,
    duration: Annotated[float | None, typer.Option(help="Stop after this many seconds.")
                        ] = None,
    speed: Annotated[float, typer.Option(help="--replay: times real time.")] = 1.0,
    fsr_column: Annotated[str, typer.Option(help="--replay: the log's FSR column ('' none).")
                          ] = "fsr",
    fsr_scale: Annotated[float, typer.Option(
        help="--replay: ADC counts per unit of the FSR column (e.g. counts per volt).")
    ] = 1.0,
    api_key: Annotated[str | None, typer.Option(
        envvar="TIPFORCE_API_KEY", show_default=False,
        help="API key (default $TIPFORCE_API_KEY; never shown here).")] = None,
    quiet: Annotated[bool, typer.Option(help="No live display.")] = False,
) -> None:
    """Stream a robot's RTDE data at 300 Hz to WS /v2/models/{name}/stream; show estimates."""
    from client.stream import StreamClosed, StreamError
    from robotio.bridge import BridgeConfig, LogSource, RobotSource, RtdeSource, run_bridge
    from robotio.errors import RobotIOError

    if (robot_ip is None) == (replay is None):
        _fail("give exactly one source: --robot-ip IP (live) or --replay LOG.csv")
    try:
        source: RobotSource
        if robot_ip is not None:
            source = RtdeSource(robot_ip, frequency=frequency, wrench=wrench or "ft_raw_wrench")
        else:
            assert replay is not None
            source = LogSource(replay, speed=speed, fsr_column=fsr_column or None,
                               wrench=wrench or "actual_TCP_force", fsr_scale=fsr_scale)
        cfg = BridgeConfig(url=url, model=model, version=version, surface=surface, tool=tool,
                           frame=frame, duration=duration, log=log, api_key=api_key,
                           live=not quiet)
        summary = run_bridge(source, cfg)
    except RobotIOError as exc:
        _fail(str(exc))
        return
    except (StreamError, StreamClosed) as exc:
        _fail(f"the server refused the stream: {exc}")
        return
    except OSError as exc:
        _fail(f"cannot reach {url}: {exc}; is `tipforce serve` running?")
        return
    typer.echo(summary.describe())


def register(app: typer.Typer) -> None:
    """Add `tipforce import …` and `tipforce robot …` to the root app."""
    from robotio import cli_schema  # noqa: F401  (adds `import mis-tool` to import_app)

    app.add_typer(import_app, name="import")
    app.add_typer(robot_app, name="robot")
