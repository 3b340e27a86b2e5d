"""`tipforce diagnose` on real instrument recordings: input disc angle → jaw angle (play).

Run: nice python bench/diagnose_mistool.py [--root ../shared/data/real/mis-tool]
         [--rate 100] [--all] [--out FILE.md] [--json FILE.json]

Each published file (MRDLab mis-tool, O'Neill et al. 2018; see the data's README) is read
with robotio's reader, block-averaged from 1 kHz to ``--rate`` (anti-aliasing) and written
as a lumped recording (t, theta_in, theta_jaw) to a temporary folder, never into the
repository; the engine then reads that CSV as `tipforce diagnose RECORDING --nominal
lumped:spring,offset --motion theta_in --measured theta_jaw` would. Per condition folder
the slowest and the fastest sweep are diagnosed (measured drive frequency, not the header:
the data's authors warn headers were edited by hand; lowest load level and first jaw-stop
position of the folder, so only the speed differs). ``--all`` diagnoses every trial.
The play width is the lost motion of the fitted play operator (input travel, rad).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from rich.console import Console

from physics.discrepancy.api import diagnose_files
from robotio.mistool import condition_folders, data_files, read_file

ROOT = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real" / "mis-tool"
NOMINAL = "lumped:spring,offset"
AGREE = 0.30  # the play widths of a folder's slowest and fastest sweep agree within 30 %


@dataclass
class Row:
    """One diagnosed trial."""

    folder: str
    trial: str
    freq_hz: float
    load: int
    ranked: list[str]
    play_width: float
    take_up: float
    standstill: float
    before: float
    after: float
    alternatives: list[str]
    evidence: str
    seconds: float


def drive_frequency(t: np.ndarray, x: np.ndarray) -> float:
    """Return the sine's frequency from the input's upward mean crossings, Hz."""
    z = x - float(np.mean(x))
    up = np.flatnonzero((z[:-1] < 0) & (z[1:] >= 0))
    if len(up) < 2:
        return 0.0
    return float((len(up) - 1) / (t[up[-1]] - t[up[0]]))


def to_csv(path: Path, out: Path, rate: float) -> tuple[Path, float, int]:
    """Write one instrument file as a lumped recording at `rate`; return it, freq, load."""
    raw = read_file(path)
    c = raw.channels()
    k = max(round(1000.0 / rate), 1)
    m = len(c["t"]) // k * k
    cols = {name: c[src][:m].reshape(-1, k).mean(axis=1)
            for name, src in (("t", "t"), ("theta_in", "theta_in"), ("theta_jaw", "gt_theta_jaw"))}
    frame = pd.DataFrame({**cols, "source": "real (MRDLab mis-tool)"})
    frame.to_csv(out, index=False)
    return out, drive_frequency(cols["t"], cols["theta_in"]), int(raw.grid.get("load", 0))


def diagnose_one(folder: Path, path: Path, tmp: Path, rate: float) -> Row:
    """Convert and diagnose one trial."""
    csv, freq, load = to_csv(path, tmp / f"{folder.name}__{path.name.split('.')[0]}.csv", rate)
    start = time.perf_counter()
    d = diagnose_files([csv], NOMINAL, measured="theta_jaw", motion="theta_in")
    seconds = time.perf_counter() - start
    top = d.findings[0]
    p = top.parameters
    return Row(folder=folder.name, trial=path.name.split(".")[0], freq_hz=round(freq, 3),
               load=load, ranked=[f.effect for f in d.findings],
               play_width=float(p.get("play_width", float("nan"))),
               take_up=float(p.get("take_up_travel", float("nan"))),
               standstill=float(p.get("standstill_share", float("nan"))),
               before=d.holdout_before, after=d.holdout_after,
               alternatives=[str(a["effect"]) for a in d.alternatives], evidence=top.evidence,
               seconds=seconds)


def pick(folder: Path) -> list[Path]:
    """Return the folder's slowest and fastest sweep (measured), lowest load level.

    Folders with two drive frequencies (L_4, Pitch) keep their first jaw-stop position, so
    only the speed differs; the Roll folders hold one drive frequency (0.3 Hz), so there
    the trials of lowest and highest measured frequency over the stop positions are taken.
    """
    files = data_files(folder)
    raws = {f: read_file(f) for f in files}
    low = min(r.grid.get("load", 0) for r in raws.values())
    same = [f for f in files if raws[f].grid.get("load", 0) == low]
    freqs = {f: drive_frequency(raws[f].channels()["t"], raws[f].channels()["theta_in"])
             for f in same}
    stop = min(raws[f].grid.get("stop", 0) for f in same)
    first = [f for f in same if raws[f].grid.get("stop", 0) == stop]
    if max(freqs[f] for f in first) > 1.2 * min(freqs[f] for f in first):
        same = first
    slow, fast = min(same, key=lambda f: freqs[f]), max(same, key=lambda f: freqs[f])
    return [slow] if slow == fast else [slow, fast]


def table(rows: list[Row]) -> list[str]:
    """Return the per-trial Markdown table."""
    lines = ["| folder | trial | drive, Hz | ranked | play width, rad (lost motion) | "
             "take-up travel, rad | standstill share | held-out RMSE before → after, rad | "
             "alternatives |", "|---" * 9 + "|"]
    for r in rows:
        lines.append(f"| {r.folder} | {r.trial} | {r.freq_hz:.3g} | {', '.join(r.ranked)} | "
                     f"{r.play_width:.4f} | {r.take_up:.4f} | {r.standstill:.2f} | "
                     f"{r.before:.3g} → {r.after:.3g} | {', '.join(r.alternatives) or '—'} |")
    return lines


def folder_table(rows: list[Row]) -> tuple[list[str], int, int]:
    """Return the per-folder slowest-against-fastest table and the pass counts."""
    lines = ["| folder | slowest: Hz, width | fastest: Hz, width | fastest / slowest | "
             "named backlash (both) | pass |", "|---" * 6 + "|"]
    ok = total = 0
    by: dict[str, list[Row]] = {}
    for r in rows:
        by.setdefault(r.folder, []).append(r)
    for folder, rs in by.items():
        ordered = sorted(rs, key=lambda r: r.freq_hz)  # stable: ties keep the trial order
        slow, fast = ordered[0], ordered[-1]
        named = all(r.ranked[0] == "backlash" for r in (slow, fast))
        ratio = fast.play_width / slow.play_width if slow.play_width > 0 else float("nan")
        passed = named and abs(ratio - 1.0) <= AGREE
        ok += passed
        total += 1
        lines.append(f"| {folder} | {slow.freq_hz:.3g}, {slow.play_width:.4f} | "
                     f"{fast.freq_hz:.3g}, {fast.play_width:.4f} | {ratio:.2f} | "
                     f"{'yes' if named else 'no'} | {'yes' if passed else '**no**'} |")
    return lines, ok, total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--root", type=Path, default=ROOT)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--all", action="store_true", help="diagnose every trial")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    console = Console()
    if not args.root.exists():
        console.print(f"skipped: no mis-tool recordings at {args.root}")
        return
    rows: list[Row] = []
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for folder in condition_folders(args.root):
            chosen = data_files(folder) if args.all else pick(folder)
            for path in chosen:
                rows.append(diagnose_one(folder, path, Path(tmp), args.rate))
                r = rows[-1]
                console.print(f"{r.folder} {r.trial} {r.freq_hz:.3g} Hz: {r.ranked} "
                              f"width {r.play_width:.4f} ({r.seconds:.1f} s)")
    folders, ok, total = folder_table(rows)
    named = sum(r.ranked[0] == "backlash" for r in rows)
    text = [*folders, "", f"Folders passing (backlash first in both, widths within "
                          f"{100 * AGREE:.0f} %): {ok}/{total}; trials named backlash first: "
                          f"{named}/{len(rows)}; {time.perf_counter() - start:.0f} s.", "",
            *table(rows), ""]
    console.print("\n".join(text))
    if args.out:
        args.out.write_text("\n".join(text) + "\n")
    if args.json:
        args.json.write_text(json.dumps([asdict(r) for r in rows], indent=1))


if __name__ == "__main__":
    main()
