"""A mis-tool calibration rig written in the published layout: known offsets and gains."""

from __future__ import annotations

import lzma
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real" / "mis-tool"
COUNT_MNM = 3.9811e-5 * 1e3  # mN·m per Futek count
SECONDS = 2.0
SINE_HZ = 1.0  # whole cycles in SECONDS: a trial's mean holds no sine
HEADER = [
    "%This file containts data collection taken by the tests",
    "%Used left spindle of tool number 4 Lot X with a 0.30 Hz Sine wave was implemented with "
    "and amplitude of 30.00 degrees, and a reaction torque of 20.00 percent torque",
    "%torque0AverageTorque=338.56",
    "%Back-end Time [ms], Back-end CUI Encoder [counts], Back-end Futek Torque [counts], "
    "Measured Current [Amps], Front-end Maxon Encoder [counts], Front-end Futek Torque "
    "[counts], Front-end Command [amps?], Back-end Command [-1:1], Back-end Maxon [counts], "
    "Trajectory Target [counts?]",
]
README = ("This is a roll of 0 degrees (i.e. 90 degrees on the outer ring of the protractor)\n"
          "This is a pitch of +30 degrees\n")


@dataclass(frozen=True)
class Rig:
    """Known sensor offsets (at zero load command) and gains per ampere of load command."""

    tau_in: tuple[float, float] = (510.0, 2000.0)  # counts, counts/A
    current: tuple[float, float] = (0.05, 0.8)  # A, A/A
    tau_jaw: tuple[float, float] = (-300.0, -5000.0)  # counts, counts/A
    theta_amp: float = 400.0  # CUI counts
    motor_amp: float = 2.0  # rad after the gearbox


RIG = Rig()


def load_command(load: int) -> float:
    return 0.1 * (load + 1)


def rows(load_cmd: float, rig: Rig = RIG, seconds: float = SECONDS) -> np.ndarray:
    """Return the ten published columns at 1 kHz for one trial."""
    n = round(seconds * 1000)
    t = np.arange(n) / 1000.0
    s = np.sin(2 * np.pi * SINE_HZ * t)
    c = np.cos(2 * np.pi * SINE_HZ * t)
    cols = [
        t,
        rig.theta_amp * s + 1000.0,
        rig.tau_in[0] + rig.tau_in[1] * load_cmd + 300.0 * c,
        rig.current[0] + rig.current[1] * load_cmd + 0.2 * s,
        100.0 * s,
        rig.tau_jaw[0] + rig.tau_jaw[1] * load_cmd + 250.0 * c,
        np.full(n, load_cmd),
        0.5 * s,
        rig.motor_amp * s * (4196 * 35) / (2 * np.pi),
        rig.theta_amp * s + 1000.0,
    ]
    return np.column_stack(cols)


def write_file(path: Path, data: np.ndarray, *, header: list[str] = HEADER) -> Path:
    """Write a recording as published: `%` lines, then comma-separated rows (xz if .xz)."""
    lines = [*header, *(",".join(f"{v:.6f}" if j else f"{v:.3f}" for j, v in enumerate(r))
                        for r in data)]
    text = "\n".join(lines) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".xz":
        with lzma.open(path, "wt", encoding="utf-8") as fh:
            fh.write(text)
    else:
        path.write_text(text)
    return path


def write_folder(root: Path, name: str, names: list[str], *, readme: str | None = README,
                 loads: list[int] | None = None) -> Path:
    """Write a condition folder; each file's load command from its name's last digit."""
    folder = root / name
    for k, fname in enumerate(names):
        load = int(fname.split(".")[0][-1]) if loads is None else loads[k]
        write_file(folder / fname, rows(load_command(load)))
    if readme is not None:
        (folder / "ReadME.txt").write_text(readme)
    return folder


PITCH = "Tool_9_Maryland_R_Pitch_7"
PITCH_FILES = ["000.TXT", "001.TXT.xz", "012.TXT", "013.TXT.xz"]




def want_offset(channel: str) -> float:
    off = float(getattr(RIG, channel)[0])
    return off if channel == "current" else off * COUNT_MNM


def want_gain(channel: str) -> float:
    gain = float(getattr(RIG, channel)[1])
    return gain if channel == "current" else gain * COUNT_MNM


def write_base(root: Path) -> Path:
    """A base folder of 2 speeds × 5 loads, two-digit names (speed, load), no ReadME."""
    return write_folder(root, "Tool_9_Maryland_R_4",
                        [f"{s}{lo}.TXT" for s in range(2) for lo in range(5)], readme=None)
