"""UR RTDE CSV logs (ur_rtde's ``RTDEReceiveInterface.startFileRecording``) → trials.

ur_rtde writes one header line of the recorded variable names, vector variables expanded
as ``name_0 … name_5`` (``actual_q_0``, …), then one line per RTDE package (500 Hz on
e-Series, 125 Hz on CB3) with 6 decimals; ``timestamp`` is the controller's time since it
started, in seconds (RTDE output ``timestamp``, DOUBLE, [s]).

Channels: ``actual_q`` → q, ``actual_qd`` → dq, ``target_moment`` → tau (commanded joint
torques), the wrench from ``actual_TCP_force`` (base frame; rotated into the tool frame
with ``actual_TCP_pose`` when the log has it) or ``ft_raw_wrench`` (the sensor's raw
wrench, sensor frame), and the FSR from a column of the user's choice (an analog input or
register), times ``fsr_scale`` to give ADC counts.

Any delimiter: commas (ur_rtde), semicolons, tabs, or runs of spaces (UR's own RTDE client
``record.py`` writes space-delimited logs); it is read from the header line. Rows that
repeat the previous row exactly (a recorder that wrote one package twice) are dropped and
the trial's notes say how many; a repeated timestamp with other values is still refused.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from physics.trial import JOINT_POSITIONS, JOINT_TORQUES, JOINT_VELOCITIES, LABEL, WRENCH
from robotio.errors import MissingColumnError, RobotIOError, StampError
from robotio.resample import Series

TIMESTAMP = "timestamp"
#: Vector variables of the log and the trial columns they fill.
VECTORS: dict[str, tuple[str, ...]] = {
    "actual_q": JOINT_POSITIONS,
    "actual_qd": JOINT_VELOCITIES,
    "target_moment": JOINT_TORQUES,
}
WRENCH_VARIABLES = ("actual_TCP_force", "ft_raw_wrench")
POSE = "actual_TCP_pose"
DEFAULT_FSR_COLUMN = "fsr"


@dataclass(frozen=True)
class RtdeLog:
    """An RTDE log read into arrays: stamps (s) and the 24 features (+ FSR) per row."""

    t: np.ndarray  # (n,) controller time, s
    features: np.ndarray  # (n, 24) in trial order
    fsr: np.ndarray | None  # (n,) ADC counts
    notes: list[str]
    source: dict[str, Any]

    def series(self) -> Series:
        cols = (*JOINT_POSITIONS, *JOINT_VELOCITIES, *JOINT_TORQUES, *WRENCH)
        values = self.features if self.fsr is None else np.column_stack([self.features,
                                                                        self.fsr])
        return Series("rtde", self.t, values, cols if self.fsr is None else (*cols, LABEL),
                      stamp_column=self.source.get("timestamp_column", TIMESTAMP))


def parse_map(items: Iterable[str]) -> dict[str, str]:
    """``--map NAME=COLUMN`` pairs; for a vector NAME, COLUMN is the prefix of its 6 columns."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, column = item.partition("=")
        if not sep or not name.strip() or not column.strip():
            raise RobotIOError(f"--map {item!r}: expected NAME=COLUMN, e.g. actual_q=q "
                               "(columns q_0..q_5) or timestamp=time")
        out[name.strip()] = column.strip()
    return out


def _vector_columns(frame: pd.DataFrame, name: str, mapping: Mapping[str, str],
                    file: str) -> list[str]:
    prefix = mapping.get(name, name)
    for sep in ("_", ""):
        cols = [f"{prefix}{sep}{i}" for i in range(6)]
        if all(c in frame.columns for c in cols):
            return cols
    cols = [f"{prefix}_{i}" for i in range(6)]
    missing = [c for c in cols if c not in frame.columns]
    hint = f" (mapped from {name!r} by --map)" if name in mapping else (
        f"; if the log names it otherwise, pass --map {name}=PREFIX")
    raise MissingColumnError(f"missing {missing}{hint}; the log has {list(frame.columns)[:12]}"
                             + (" …" if len(frame.columns) > 12 else ""),
                             source=file, column=missing[0])


def _numeric(frame: pd.DataFrame, cols: list[str], file: str) -> np.ndarray:
    out = np.empty((len(frame), len(cols)))
    for j, c in enumerate(cols):
        values = pd.to_numeric(frame[c], errors="coerce").to_numpy(dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            i = int(bad[0])
            row = int(frame.index[i])  # the row in the file (repeated rows dropped before)
            raise RobotIOError(f"value {frame[c].iloc[i]!r} is not a finite number "
                               f"(line {row + 2} of the file)", source=file, column=c, row=row)
        out[:, j] = values
    return out


def _tool_frame(wrench: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Rotate base-frame force and torque into the TCP frame (pose: x, y, z, rotation vector)."""
    from scipy.spatial.transform import Rotation

    inv = Rotation.from_rotvec(pose[:, 3:6]).inv()
    return np.column_stack([inv.apply(wrench[:, :3]), inv.apply(wrench[:, 3:])])


def _delimiter(path: Path) -> str:
    """Return the log's delimiter, read from its header line (runs of spaces: a regex)."""
    with path.open(encoding="utf-8", errors="replace") as fh:
        header = fh.readline()
    for sep in (",", ";", "\t"):
        if sep in header:
            return sep
    return r"\s+"


def _drop_repeats(frame: pd.DataFrame, file: str) -> tuple[pd.DataFrame, str | None]:
    """Drop rows equal to the row before them; return the frame and a note, if any."""
    repeat = frame.eq(frame.shift()).all(axis=1).to_numpy(copy=True)
    repeat[0] = False
    if not repeat.any():
        return frame, None
    first = int(np.flatnonzero(repeat)[0])
    note = (f"dropped {int(repeat.sum())} row(s) that repeat the row before them exactly "
            f"(the first at line {first + 2} of {file})")
    return frame.loc[~repeat], note  # the index keeps each row's place in the file


def read_rtde_log(path: Path, *, mapping: Mapping[str, str] | None = None,
                  fsr_column: str | None = DEFAULT_FSR_COLUMN, fsr_scale: float = 1.0,
                  wrench: str = "actual_TCP_force") -> RtdeLog:
    """Read an RTDE CSV log; raise a RobotIOError naming the column and row on bad input."""
    mapping = dict(mapping or {})
    file = path.name
    if wrench not in WRENCH_VARIABLES:
        raise RobotIOError(f"--wrench {wrench!r}: expected one of {', '.join(WRENCH_VARIABLES)}")
    if not path.exists():
        raise RobotIOError("no such file", source=str(path))
    sep = _delimiter(path)
    try:
        frame = pd.read_csv(path, sep=sep, skipinitialspace=True,
                            engine="python" if len(sep) > 1 else "c")
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise RobotIOError(f"not a readable CSV log ({exc})", source=file) from exc
    frame.columns = [str(c).strip() for c in frame.columns]
    ts_col = mapping.get(TIMESTAMP, TIMESTAMP)
    if ts_col not in frame.columns:
        seen = list(frame.columns)[:12]
        hint = (f"the header reads as {len(frame.columns)} column(s) split on {sep!r}: "
                f"{seen}" + (" …" if len(frame.columns) > 12 else ""))
        raise MissingColumnError(f"no time column {ts_col!r}; {hint} (if the log names it "
                                 f"otherwise, pass --map {TIMESTAMP}=COLUMN)", source=file,
                                 column=ts_col)
    frame, dropped = _drop_repeats(frame, file)
    t = _numeric(frame, [ts_col], file)[:, 0]
    steps = np.diff(t)
    back = np.flatnonzero(steps <= 0)
    if back.size:
        i = int(back[0]) + 1
        row = int(frame.index[i])
        raise StampError(f"timestamp {t[i]:.6f} s does not increase after {t[i - 1]:.6f} s "
                         f"(line {row + 2}; rows that repeat the one before exactly are "
                         "dropped, this one differs)", source=file, column=ts_col, row=row,
                         time_s=float(t[i] - t[0]))
    blocks = [_numeric(frame, _vector_columns(frame, name, mapping, file), file)
              for name in VECTORS]
    w = _numeric(frame, _vector_columns(frame, wrench, mapping, file), file)
    notes: list[str] = [dropped] if dropped else []
    if wrench == "actual_TCP_force":
        pose_prefix = mapping.get(POSE, POSE)
        if all(f"{pose_prefix}_{i}" in frame.columns for i in range(6)):
            w = _tool_frame(w, _numeric(frame, _vector_columns(frame, POSE, mapping, file),
                                        file))
            notes.append("wrench: actual_TCP_force rotated from the base frame into the TCP "
                         "frame with actual_TCP_pose")
        else:
            notes.append("wrench: actual_TCP_force in the robot BASE frame (the log has no "
                         "actual_TCP_pose to rotate it; the trial format expects the sensor "
                         "frame: record actual_TCP_pose or ft_raw_wrench)")
    else:
        notes.append("wrench: ft_raw_wrench (sensor frame, not zeroed by zero_ftsensor)")
    fsr = None
    if fsr_column:
        col = mapping.get(fsr_column, fsr_column)
        if col not in frame.columns:
            raise MissingColumnError(
                f"no FSR column; the log has {list(frame.columns)[:12]}; name it with "
                "--fsr-column (e.g. standard_analog_input0 with --fsr-scale) or pass "
                "--fsr-column '' for unlabelled trials", source=file, column=col)
        fsr = _numeric(frame, [col], file)[:, 0] * fsr_scale
    features = np.column_stack([*blocks, w])
    source = {"kind": "rtde", "file": file, "wrench": wrench, "timestamp_column": ts_col,
              "fsr_column": fsr_column or None, "fsr_scale": fsr_scale,
              "rows": len(frame)}
    return RtdeLog(t=t, features=features, fsr=fsr, notes=notes, source=source)
