"""Real recordings: play between a da Vinci instrument's input disc and its jaw is backlash.

The shared MRDLab mis-tool files (../shared/data/real/mis-tool): input disc angle → jaw
angle, slowest and fastest sweep of the base condition, diagnosed with a transmission
ratio and offset as the nominal. Skipped when the data are absent.
bench/diagnose_mistool.py runs every condition folder.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real" / "mis-tool"
FOLDER = ROOT / "Tool_4_Maryland_L_4"

pytestmark = pytest.mark.skipif(
    not (FOLDER / "00.TXT.xz").exists(),
    reason=f"mis-tool recordings not found at {FOLDER} (the shared data folder beside the repo)")


def test_play_width_is_the_same_at_the_slowest_and_fastest_sweep(tmp_path: Path) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "bench"))
    from diagnose_mistool import diagnose_one  # the bench's converter and diagnosis

    slow = diagnose_one(FOLDER, FOLDER / "00.TXT.xz", tmp_path, 100.0)  # 0.1 Hz
    fast = diagnose_one(FOLDER, FOLDER / "40.TXT.xz", tmp_path, 100.0)  # 0.5 Hz
    for row in (slow, fast):
        assert row.ranked[0] == "backlash", row.ranked
        assert row.after < 0.5 * row.before
        assert "does not grow with speed" in row.evidence, row.evidence
    assert abs(fast.play_width / slow.play_width - 1.0) <= 0.3, (slow.play_width,
                                                                 fast.play_width)
