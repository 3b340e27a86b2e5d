"""`tipforce import mis-tool`: the published da Vinci instrument recordings, read as they are.

The files (MRDLab/mis-tool-characterization; O'Neill, Stephens, Kowalewski, RA-L 2018) are
``Tool_<n>_<type>_<jaw>_<condition>/<grid>.TXT`` (or ``.TXT.xz``): ``%`` header lines, then
ten comma-separated columns at 1 kHz. This module turns each into a trial of the
``mis-tool`` schema:

* inputs, all measured at the near end: input disc angle (col 2, 8192 counts/rev → rad),
  input torque (col 3, 3.9811e-5 N·m/count → mN·m), motor current (col 4, A), the drive
  command (col 8, −1…1), the motor angle (col 9, 4196·35 counts per output rev → rad) and
  the trajectory target (col 10, input-disc counts → rad);
* the label: the jaw torque (col 6 → mN·m); the jaw angle (col 5, 4000 counts/rev) and the
  rig's resistive-torque command (col 7, A) are kept as ``gt_`` columns, never inputs;
* context labels from the folder name: ``instrument`` (``Tool_4_Maryland``), ``jaw``
  (``L``/``R``) and ``condition`` (``4``, ``Pitch_2`` …); the pose that a folder's ReadME
  states (roll, pitch in degrees), the header's nominal frequency, amplitude and torque
  level, and the file name's grid indices go into the metadata.

Sensor offsets. The recordings start with the sweep moving and the load on, so there is
no rest period to zero a sensor from, and a trial's first samples hold the grip torque
itself. Instead each torque and current channel's offset is worked out per condition
folder (one mounting, one session): the trial means of the channel are regressed on the
rig's load command (column 7, constant in a trial) across the folder's trials, and the
intercept — the reading at zero commanded load — is the offset subtracted from every
trial of that folder. The sine sweep is symmetric, so friction cancels in a trial's mean.
A folder with a single load level cannot separate the two and is left unzeroed (said so).
Pass ``offsets="none"`` to keep the raw readings.
"""

from __future__ import annotations

import lzma
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from robotio.errors import RobotIOError
from signals.schema import Channel, SignalSchema

CUI_COUNTS_PER_REV = 8192
MAXON_JAW_COUNTS_PER_REV = 4000
MOTOR_COUNTS_PER_REV = 4196 * 35  # motor encoder through the 35:1 gearbox
FUTEK_NM_PER_COUNT = 3.9811e-5
NATIVE_RATE_HZ = 1000.0
DEFAULT_RATE_HZ = 50.0  # the sweeps are 0.1-0.5 Hz: 50 Hz keeps 25 Hz of bandwidth
N_COLUMNS = 10
# The instrument type may itself hold underscores (Tool_5_Maryland_Bipolar_R_4): the jaw is
# the first single L or R after it.
FOLDER_RE = re.compile(r"^Tool_(?P<n>\d+)_(?P<kind>.+?)_(?P<jaw>[LRlr])_(?P<cond>.+)$")
HEADER_RE = re.compile(r"(?P<freq>[\d.]+)\s*Hz.*?amplitude of\s*(?P<amp>[\d.]+)\s*degrees.*?"
                       r"(?P<load>[\d.]+)\s*percent", re.IGNORECASE)
POSE_RE = re.compile(r"(?P<what>roll|pitch) of\s*(?P<deg>[+-]?\d+(?:\.\d+)?)\s*degrees",
                     re.IGNORECASE)
#: Channels whose per-folder offset is worked out (see the module docstring).
OFFSET_CHANNELS = ("tau_in", "current", "tau_jaw")
OffsetMode = Literal["fit", "none"]


#: The model inputs by default: the encoders' rates, the input torque, the drive's current.
RATE_CHANNELS = (
    Channel("omega_in", "rad/s", "velocity", "input disc angular rate (from the CUI encoder)"),
    Channel("omega_motor", "rad/s", "velocity", "motor angular rate after the 35:1 gearbox"),
    Channel("tau_in", "mN·m", "torque", "input torque (back-end Futek sensor)"),
    Channel("current", "A", "current", "measured motor current"),
    Channel("command", "1", "current", "back-end drive command (−1…1)"),
)
#: The absolute angles, added with ``channels="all"``. Left out by default: the motor
#: encoder has no index (its zero differs between sessions), the disc angle's range moves
#: with the jaw stop position, and a backbone trained on one stop position turns them into
#: inputs it never saw (docs/results/real/mis-tool.md: zero-shot error 3× larger).
ANGLE_CHANNELS = (
    Channel("theta_in", "rad", "angle", "input disc angle (CUI encoder)"),
    Channel("theta_motor", "rad", "angle", "motor angle after the 35:1 gearbox"),
    Channel("target", "rad", "angle", "trajectory target of the input disc"),
)
ChannelSet = Literal["default", "all"]


def mis_tool_schema(rate_hz: float = DEFAULT_RATE_HZ, channels: ChannelSet = "default"
                    ) -> SignalSchema:
    """Return the schema of imported instrument trials at ``rate_hz``."""
    if channels not in ("default", "all"):
        raise ValueError(f"channels {channels!r}: expected default or all")
    return SignalSchema(
        name="mis-tool" if channels == "default" else "mis-tool-all",
        channels=RATE_CHANNELS + (ANGLE_CHANNELS if channels == "all" else ()),
        label=Channel("tau_jaw", "mN·m", description="jaw torque (front-end Futek sensor)"),
        sample_rate_hz=rate_hz,
        context_labels=("instrument", "jaw", "condition"),
        description="da Vinci Maryland instrument on a calibration rig: near-end signals → "
                    "jaw torque behind the cable transmission (O'Neill et al., RA-L 2018)",
        extra={"source": "MRDLab/mis-tool-characterization"},
    )


@dataclass
class RawFile:
    """One recording as published: its header facts and the ten columns at 1 kHz."""

    path: Path
    data: np.ndarray  # (n, 10)
    header: list[str]
    nominal: dict[str, float] = field(default_factory=dict)  # freq_hz, amplitude_deg, load_pct
    grid: dict[str, int] = field(default_factory=dict)  # stop, speed, load indices

    def channels(self) -> dict[str, np.ndarray]:
        """Return the columns in the schema's units (inputs, label, gt_ columns), at 1 kHz."""
        d = self.data
        rev = 2.0 * np.pi
        return {
            "t": d[:, 0],
            "theta_in": d[:, 1] * rev / CUI_COUNTS_PER_REV,
            "tau_in": d[:, 2] * FUTEK_NM_PER_COUNT * 1e3,
            "current": d[:, 3],
            "command": d[:, 7],
            "theta_motor": d[:, 8] * rev / MOTOR_COUNTS_PER_REV,
            "target": d[:, 9] * rev / CUI_COUNTS_PER_REV,
            "tau_jaw": d[:, 5] * FUTEK_NM_PER_COUNT * 1e3,
            "gt_theta_jaw": d[:, 4] * rev / MAXON_JAW_COUNTS_PER_REV,
            "gt_load_command": d[:, 6],
        }


def _open_text(path: Path) -> list[str]:
    try:
        if path.suffix == ".xz":
            with lzma.open(path, "rt", encoding="utf-8", errors="replace") as fh:
                return fh.read().splitlines()
        return path.read_text(encoding="utf-8", errors="replace").splitlines()
    except (OSError, lzma.LZMAError) as exc:
        raise RobotIOError(f"cannot read the file ({exc})", source=str(path)) from exc


def read_file(path: Path) -> RawFile:
    """Parse one published file (``.TXT`` or ``.TXT.xz``); errors name the file and row."""
    lines = _open_text(path)
    header = [ln[1:].strip() for ln in lines if ln.startswith("%")]
    rows: list[list[float]] = []
    for i, line in enumerate(lines):
        if not line.strip() or line.startswith("%"):
            continue
        parts = line.split(",")
        if len(parts) != N_COLUMNS:
            raise RobotIOError(f"{len(parts)} values, expected {N_COLUMNS} comma-separated "
                               "columns", source=path.name, row=i + 1)
        try:
            rows.append([float(p) for p in parts])
        except ValueError as exc:
            raise RobotIOError(f"not a number ({exc})", source=path.name, row=i + 1) from exc
    if len(rows) < 2:
        raise RobotIOError(f"{len(rows)} data row(s); a trial needs more", source=path.name)
    data = np.asarray(rows, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(data).all(axis=1))
    if bad.size:
        raise RobotIOError("a value is NaN or infinite", source=path.name,
                           row=int(bad[0]) + 1 + len(header))
    return RawFile(path=path, data=data, header=header, nominal=_nominal(header),
                   grid=_grid(path))


def _nominal(header: list[str]) -> dict[str, float]:
    # The source warns that header text was sometimes edited by hand: these are nominal
    # values for the record, never used to compute anything.
    for line in header:
        m = HEADER_RE.search(line)
        if m:
            return {"freq_hz": float(m["freq"]), "amplitude_deg": float(m["amp"]),
                    "load_pct": float(m["load"])}
    return {}


def _grid(path: Path) -> dict[str, int]:
    stem = path.name.split(".")[0]
    if not stem.isdigit():
        return {}
    digits = [int(c) for c in stem]
    names = ("speed", "load") if len(digits) == 2 else ("stop", "speed", "load")
    return dict(zip(names, digits, strict=False)) if len(digits) in (2, 3) else {}


def folder_context(folder: Path) -> dict[str, str]:
    """Return the context labels a condition folder's name gives, or raise RobotIOError."""
    m = FOLDER_RE.match(folder.name)
    if not m:
        raise RobotIOError(
            "folder name is not Tool_<n>_<type>_<jaw>_<condition> (e.g. "
            "Tool_4_Maryland_L_Pitch_2); pass --context instrument=…,jaw=…,condition=…",
            source=str(folder))
    # Folder names may hold characters a label value cannot (spaces, brackets): keep the
    # rest of the name and put '_' in their place.
    return {"instrument": _label(f"Tool_{m['n']}_{m['kind']}"), "jaw": m["jaw"].upper(),
            "condition": _label(m["cond"])}


def _label(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", text.strip()).strip("_.+-")[:64] or "unnamed"


def folder_pose(folder: Path) -> tuple[dict[str, float], str]:
    """Return the pose a folder's ReadME states (roll_deg, pitch_deg) and its text."""
    text = ""
    for f in sorted(folder.iterdir()):
        if f.is_file() and f.name.lower() == "readme.txt":
            text = f.read_text(encoding="utf-8", errors="replace").strip()
    pose = {f"{m['what'].lower()}_deg": float(m["deg"]) for m in POSE_RE.finditer(text)}
    return pose, text


def data_files(folder: Path) -> list[Path]:
    """Return a condition folder's recordings (``*.TXT`` or ``*.TXT.xz``), sorted."""
    return sorted(f for f in folder.iterdir() if f.is_file()
                  and re.search(r"\.txt(\.xz)?$", f.name, re.IGNORECASE)
                  and f.name.lower() != "readme.txt")


def condition_folders(root: Path) -> list[Path]:
    """Return the condition folders under ``root`` (``root`` itself if it holds data)."""
    if not root.is_dir():
        raise RobotIOError("no such folder", source=str(root))
    if data_files(root):
        return [root]
    folders = sorted(d for d in root.iterdir() if d.is_dir() and data_files(d))
    if not folders:
        raise RobotIOError("no recordings (*.TXT or *.TXT.xz) in the folder or its "
                           "sub-folders", source=str(root))
    return folders


@dataclass
class Offsets:
    """Per-folder sensor offsets: the channel's reading at zero commanded load."""

    values: dict[str, float]
    gains: dict[str, float]  # slope against the load command (per A), for the record
    method: str

    def as_meta(self) -> dict[str, Any]:
        """Return the offsets as trial metadata."""
        return {"method": self.method, "subtracted": self.values, "per_load_command": self.gains}


def fit_offsets(files: Iterable[RawFile], mode: OffsetMode = "fit") -> Offsets:
    """Work out the offsets of one folder's torque and current channels (see module doc)."""
    files = list(files)
    if mode == "none":
        return Offsets({}, {}, "none: raw readings")
    load = np.array([float(np.mean(f.data[:, 6])) for f in files])
    if len(files) < 2 or np.ptp(load) < 1e-6:
        return Offsets({}, {}, "none: the folder has a single load level, so a sensor "
                               "offset cannot be told from the load")
    design = np.column_stack([load, np.ones_like(load)])
    values, gains = {}, {}
    for name in OFFSET_CHANNELS:
        means = np.array([float(np.mean(f.channels()[name])) for f in files])
        (gain, intercept), *_ = np.linalg.lstsq(design, means, rcond=None)
        values[name], gains[name] = float(intercept), float(gain)
    return Offsets(values, gains, "intercept of the trial means against the rig's load "
                                  "command (column 7), per condition folder")


def resample(channels: Mapping[str, np.ndarray], rate_hz: float, *, source: str
             ) -> dict[str, np.ndarray]:
    """Anti-aliased resampling of 1 kHz columns to ``rate_hz`` (``robotio.resample.align``)."""
    from robotio.resample import Series, align

    names = [k for k in channels if k != "t"]
    series = Series(name="rig", t=np.asarray(channels["t"]),
                    values=np.column_stack([channels[k] for k in names]),
                    columns=tuple(names), stamp_column="back-end time")
    al = align([series], source=source, rate_hz=rate_hz, split_gaps=False, min_seconds=1.0)
    seg = al.segments[0]
    out = {"t": np.arange(seg.n) / rate_hz}
    out.update({k: seg.data[k] for k in names})
    # Rates by a backward difference of the anti-aliased angles at the model rate: what a
    # live client can compute from the samples it has sent (the first repeats the second).
    for angle, rate in (("theta_in", "omega_in"), ("theta_motor", "omega_motor")):
        if angle in out:
            d = np.diff(out[angle]) * rate_hz
            out[rate] = np.concatenate([d[:1], d]) if len(d) else np.zeros_like(out[angle])
    return out
