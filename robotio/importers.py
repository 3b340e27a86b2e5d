"""`tipforce import rosbag|rtde`: a recording → aligned 300 Hz trials in a dataset folder."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from physics.trial import Format, check_regime
from robotio.output import ImportResult, write_segments
from robotio.resample import GAP_FACTOR, align


def import_rosbag(bag: Path, out: Path, *, surface: str, tool: str,
                  joint_states: str = "/joint_states",
                  wrench: str = "/force_torque_sensor_broadcaster/wrench",
                  fsr: str | None = "/fsr", split: str = "support", fmt: Format = "parquet",
                  min_seconds: float = 1.0, gap_factor: float = GAP_FACTOR,
                  split_gaps: bool = True) -> ImportResult:
    """Read a ROS 1/2 bag, align its topics on their stamps at 300 Hz, write the trials."""
    from robotio.rosbag import read_bag

    check_regime(surface, tool)
    streams = read_bag(bag, joint_states=joint_states, wrench=wrench, fsr=fsr)
    alignment = align(streams.series, source=bag.name, min_seconds=min_seconds,
                      gap_factor=gap_factor, split_gaps=split_gaps)
    return write_segments(alignment, out, surface=surface, tool=tool, split=split, fmt=fmt,
                          source=streams.source, notes=streams.notes, has_label=bool(fsr))


def import_rtde(log: Path, out: Path, *, surface: str, tool: str,
                mapping: Mapping[str, str] | None = None, fsr_column: str | None = "fsr",
                fsr_scale: float = 1.0, wrench: str = "actual_TCP_force",
                split: str = "support", fmt: Format = "parquet", min_seconds: float = 1.0,
                gap_factor: float = GAP_FACTOR, split_gaps: bool = True) -> ImportResult:
    """Read an RTDE CSV log, resample it to 300 Hz (anti-aliased), write the trials."""
    from robotio.rtde import read_rtde_log

    check_regime(surface, tool)
    rec = read_rtde_log(log, mapping=mapping, fsr_column=fsr_column, fsr_scale=fsr_scale,
                        wrench=wrench)
    alignment = align([rec.series()], source=log.name, min_seconds=min_seconds,
                      gap_factor=gap_factor, split_gaps=split_gaps)
    return write_segments(alignment, out, surface=surface, tool=tool, split=split, fmt=fmt,
                          source=rec.source, notes=rec.notes, has_label=rec.fsr is not None)
