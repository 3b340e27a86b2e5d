"""`tipforce import` on recordings of known signals: accuracy and speed, per bag storage.

Each recording is D seconds of ur_robot_driver-like topics (joint states and wrench at
500 Hz with 20 µs stamp jitter, an FSR at 100 Hz without header) or an RTDE log (500 Hz),
built from known sines (tests/robotio/builders.py). Written by rosbags' own writers, plus
one MCAP from an independent writer (Foxglove's mcap-ros2-support). The error columns are
the largest deviation from the true signal at the output stamps (away from the first and
last 0.1 s); the ratio column is the import time over the same run's RTDE log import.
The second table is the resampler's amplitude response (500 → 300 Hz, least-squares fit of
the tone at the output stamps) against plain linear interpolation: what survives below the
new 150 Hz Nyquist, and what would fold back into the trial from above it.
All data here are synthetic test signals (no robot).

    python bench/robotio_import.py [--seconds 20]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the test builders

from physics.trial import read_trial
from robotio.importers import import_rosbag, import_rtde
from robotio.resample import Series, align
from tests.robotio.builders import BagSpec, sines, write_bag, write_rtde_csv
from tests.robotio.test_independent_mcap import write_foxglove_mcap

GROUPS = {"q [rad]": slice(0, 6), "dq [rad/s]": slice(6, 12), "tau [N·m]": slice(12, 18),
          "wrench [N, N·m]": slice(18, 24)}


def errors(path: Path) -> dict[str, float]:
    tr = read_trial(path)
    tt = tr.meta["segment"]["start_s"] + tr.frame["t"].to_numpy()
    inner = slice(30, -30)
    err = np.abs(tr.features() - sines().features(tt))[inner]
    out = {g: float(err[:, s].max()) for g, s in GROUPS.items()}
    out["fsr [counts]"] = float(np.abs(tr.label() - sines().fsr(tt))[inner].max())
    return out


def amplitude(y: np.ndarray, t: np.ndarray, f: float, inner: slice) -> float:
    """Amplitude of the f Hz component by least squares (above 150 Hz, at 300 Hz samples,
    the same regressors measure the alias at 300 - f: what would fold into the trial)."""
    basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)])[inner]
    coef, *_ = np.linalg.lstsq(basis, y[inner], rcond=None)
    return float(np.hypot(*coef))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    d = args.seconds
    # Pay the one-time imports (scipy.signal alone takes seconds) before any timing.
    import rosbags.highlevel  # noqa: F401
    import scipy.signal  # noqa: F401
    rows: list[tuple[str, int, float, dict[str, float]]] = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        cases: list[tuple[str, Callable[[Path], Path], bool]] = [
            ("RTDE CSV log", lambda p: write_rtde_csv(p / "log.csv", duration=d), False),
            ("ROS 1 .bag (rosbags)", lambda p: write_bag(p / "r.bag", "ros1", BagSpec(d)), True),
            ("ROS 2 SQLite3 (rosbags)",
             lambda p: write_bag(p / "r_sqlite", "sqlite3", BagSpec(d)), True),
            ("ROS 2 MCAP (rosbags)", lambda p: write_bag(p / "r_mcap", "mcap", BagSpec(d)), True),
            ("ROS 2 MCAP (Foxglove mcap-ros2, independent)",
             lambda p: write_foxglove_mcap(p / "fox.mcap", d), True),
        ]
        for i, (label, make, is_bag) in enumerate(cases):
            where = root / str(i)
            where.mkdir()
            src = make(where)
            start = time.perf_counter()
            result = (import_rosbag if is_bag else import_rtde)(
                src, where / "out", surface="steel", tool="soft")
            took = time.perf_counter() - start
            n_msgs = round(d * (500 + 500 + 100)) if is_bag else round(d * 500)
            rows.append((label, n_msgs, took, errors(result.files[0])))
    base = rows[0][2]
    print(f"recordings of {d:g} s; one import each\n")
    head = " | ".join(["recording", "messages / rows", "import", "ratio to RTDE",
                       *GROUPS, "fsr [counts]"])
    print(f"| {head} |\n|{'---|' * (5 + len(GROUPS))}")
    for label, n, took, err in rows:
        cells = [label, str(n), f"{took:.2f} s", f"{took / base:.1f}×",
                 *(f"{err[g]:.1e}" for g in GROUPS), f"{err['fsr [counts]']:.0f}"]
        print("| " + " | ".join(cells) + " |")

    print("\n| tone at 500 Hz | amplitude after import (resample_poly 3/5) | after linear "
          "interpolation only |\n|---|---|---|")
    rng = np.random.default_rng(0)
    t = 10.0 + np.arange(0, 4, 1 / 500) + rng.uniform(-2e-5, 2e-5, 2000)
    for f in (10, 50, 100, 120, 140, 160, 200, 240):
        x = np.sin(2 * np.pi * f * t)[:, None]
        seg = align([Series("s", t, x, ("x",))], source="bench").segments[0]
        tt = seg.t0 + np.arange(seg.n) / 300
        inner = slice(60, -60)
        print(f"| {f} Hz | {amplitude(seg.data['x'], tt, f, inner):.3f} | "
              f"{amplitude(np.interp(tt, t, x[:, 0]), tt, f, inner):.3f} |")


if __name__ == "__main__":
    main()
