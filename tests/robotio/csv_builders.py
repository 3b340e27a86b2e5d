"""CSV logs and mapping files for the `tipforce import csv` tests, from known signals.

A 7-joint arm logged at 1 kHz: joint angles in degrees (the mapping converts them to rad
with a scale and an offset), joint torques, and a wrist force whose sign the mapping
flips to give the label. Signals are functions of the time since the log's first stamp.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

JOINTS = 7
DEG = np.pi / 180.0
Q_OFFSET = 0.05  # rad added after the degrees' scale
TAU_OFFSET = -0.5  # N·m
STAMP0_MS = 5000  # the logger's clock at the first row


def q_true(t: np.ndarray) -> np.ndarray:
    """Return the joint angles (rad), shape (n, 7): slow, distinct sines."""
    j = np.arange(JOINTS)
    return 0.3 * np.sin(2 * np.pi * (0.5 + 0.4 * j) * t[:, None] + j) + 0.1 * j


def tau_true(t: np.ndarray) -> np.ndarray:
    """Return the joint torques (N·m), shape (n, 7)."""
    j = np.arange(JOINTS)
    return (j + 1.0) * (1.0 + 0.3 * np.sin(2 * np.pi * 3.0 * t[:, None] + 0.5 * j))


def force_true(t: np.ndarray) -> np.ndarray:
    """Return the contact force (N, pushing is positive), shape (n,)."""
    return 8.0 + 4.0 * np.sin(2 * np.pi * 1.3 * t)


def arm_columns(t: np.ndarray, *, alias_hz: float | None = None) -> dict[str, np.ndarray]:
    """Return the raw log columns at times ``t`` (s since the first stamp).

    ``alias_hz`` adds a tone above the 200 Hz model rate's Nyquist frequency to every joint
    angle: the anti-aliasing filter must remove it, plain decimation would fold it down.
    """
    q = q_true(t)
    if alias_hz is not None:
        q = q + 0.05 * np.sin(2 * np.pi * alias_hz * t)[:, None]
    cols: dict[str, np.ndarray] = {"stamp_ms": np.round(STAMP0_MS + t * 1000.0)}
    for j in range(JOINTS):
        cols[f"joint_pos_{j}"] = (q[:, j] - Q_OFFSET) / DEG
    for j in range(JOINTS):
        cols[f"joint_eff_{j}"] = tau_true(t)[:, j] - TAU_OFFSET
    cols["ft_z"] = -force_true(t)
    cols["contact_flag"] = (force_true(t) > 8.0).astype(float)
    return cols


def write_log(path: Path, columns: Mapping[str, np.ndarray], *, delimiter: str = ",",
              decimal: str = ".", preamble: Sequence[str] = (),
              edit: Mapping[tuple[int, str], str] | None = None) -> Path:
    """Write columns as a CSV log; ``edit`` replaces cells, keyed by (data row, column)."""
    names = list(columns)
    n = len(next(iter(columns.values())))
    lines = [*preamble, delimiter.join(names)]
    edit = dict(edit or {})
    for i in range(n):
        cells = [edit[(i, c)] if (i, c) in edit
                 else f"{columns[c][i]:.6f}".replace(".", decimal) for c in names]
        lines.append(delimiter.join(cells))
    path.write_text("\n".join(lines) + "\n")
    return path


def arm_log(path: Path, seconds: float = 3.0, *, rate_hz: float = 1000.0,
            **options: object) -> Path:
    """Write ``seconds`` of the 7-joint arm at ``rate_hz`` (options as write_log's)."""
    t = np.arange(round(seconds * rate_hz)) / rate_hz
    return write_log(path, arm_columns(t), **options)  # type: ignore[arg-type]


def arm_mapping(*, delimiter: str = ",", decimal: str = ".", comment: str | None = None,
                label: bool = True, context: str = 'robot = "panda"',
                rate_hz: float = 200.0, name: str = "franka-peg") -> str:
    """Return the mapping file's text for the arm's logs."""
    # JSON strings are TOML basic strings ("\t" included).
    file = [f"delimiter = {json.dumps(delimiter)}", f"decimal = {json.dumps(decimal)}"]
    if comment:
        file.append(f"comment = {json.dumps(comment)}")
    file.append('time = { column = "stamp_ms", scale = 0.001 }')
    parts = ["[schema]", f'name = "{name}"', f"sample_rate_hz = {rate_hz}",
             'context_labels = ["robot", "peg"]', "", "[file]", *file, ""]
    for j in range(JOINTS):
        parts += ["[[channel]]", f'name = "q{j + 1}"', f'column = "joint_pos_{j}"',
                  'unit = "rad"', 'group = "position"', f"scale = {DEG!r}",
                  f"offset = {Q_OFFSET}", ""]
    for j in range(JOINTS):
        parts += ["[[channel]]", f'name = "tau{j + 1}"', f'column = "joint_eff_{j}"',
                  'unit = "N·m"', 'group = "torque"', f"offset = {TAU_OFFSET}", ""]
    if label:
        parts += ["[label]", 'name = "force"', 'column = "ft_z"', 'unit = "N"', "scale = -1.0",
                  ""]
    parts += ["[[gt]]", 'name = "contact"', 'column = "contact_flag"', ""]
    parts += ["[context]", context, ""]
    return "\n".join(parts)
