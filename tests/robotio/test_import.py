"""`tipforce import rosbag|rtde` on real bags (rosbags' own writers) and RTDE-shaped logs."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from physics.dataset import Dataset
from physics.trial import read_trial
from robotio.cli import register
from robotio.errors import (
    GapError,
    MessageTypeError,
    MissingColumnError,
    MissingTopicError,
    RobotIOError,
    StampError,
    TooShortError,
)
from robotio.importers import import_rosbag, import_rtde
from robotio.resample import Series, align
from tests.robotio.builders import UR_JOINTS, BagSpec, sines, write_bag, write_rtde_csv

STORAGES = ["ros1", "sqlite3", "mcap"]
INNER = slice(30, -30)  # away from the resampler's edges


def bag_path(tmp_path: Path, storage: str) -> Path:
    return tmp_path / ("rec.bag" if storage == "ros1" else f"rec_{storage}")


def truth_at(trial_path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    tr = read_trial(trial_path)
    tt = tr.meta["segment"]["start_s"] + tr.frame["t"].to_numpy()
    sig = sines()
    return tr.features(), sig.features(tt), tr.label(), sig.fsr(tt)


@pytest.mark.parametrize("storage", STORAGES)
def test_bag_imports_reordered_aligned_300hz(tmp_path: Path, storage: str) -> None:
    bag = write_bag(bag_path(tmp_path, storage), storage)
    result = import_rosbag(bag, tmp_path / "out", surface="steel", tool="soft")
    assert len(result.files) == 1
    got, want, label, want_label = truth_at(result.files[0])
    assert len(got) == pytest.approx(3.0 * 300, abs=6)
    # Joint order: the bag is alphabetical (elbow first); the trial is UR chain order.
    np.testing.assert_allclose(got[INNER, :6], want[INNER, :6], atol=2e-3)
    np.testing.assert_allclose(got[INNER], want[INNER], atol=0.02)
    assert np.abs(label - want_label)[INNER].max() <= 2.0
    meta = read_trial(result.files[0]).meta
    assert meta["rates_hz"]["/joint_states"] == pytest.approx(500, rel=0.01)
    assert any("receive time" in n for n in meta["notes"])  # the FSR has no header
    ds = Dataset(tmp_path / "out")
    assert [e.file for e in ds.select(surface="steel", tool="soft", split="support")] == [
        "steel__soft/trial_0000.parquet"]


def test_without_reordering_the_joints_would_be_wrong(tmp_path: Path) -> None:
    """The check above can fail: the alphabetical order differs from the chain order."""
    assert sorted(UR_JOINTS) != list(UR_JOINTS)
    bag = write_bag(tmp_path / "rec.bag", "ros1")
    got, want, _, _ = truth_at(import_rosbag(bag, tmp_path / "o", surface="steel",
                                             tool="soft").files[0])
    alpha = [UR_JOINTS.index(n) for n in sorted(UR_JOINTS)]
    assert np.abs(got[INNER, :6] - want[INNER][:, alpha]).max() > 0.5


def test_prefixed_joint_names_and_integer_fsr(tmp_path: Path) -> None:
    names = tuple(sorted(f"ur5e_{n}" for n in UR_JOINTS))
    bag = write_bag(tmp_path / "rec_mcap", "mcap",
                    BagSpec(joint_names=names, fsr_type="std_msgs/msg/UInt16"))
    got, want, label, want_label = truth_at(
        import_rosbag(bag, tmp_path / "o", surface="wood", tool="hard").files[0])
    np.testing.assert_allclose(got[INNER, :6], want[INNER, :6], atol=2e-3)
    assert np.abs(label - want_label)[INNER].max() <= 2.0


def test_resampling_keeps_a_sine_and_removes_what_would_alias() -> None:
    """500 Hz → 300 Hz: a 17 Hz sine survives; a 200 Hz tone (above the new 150 Hz Nyquist)
    is filtered out instead of folding to 100 Hz as plain interpolation would."""
    rng = np.random.default_rng(0)
    t = 100.0 + np.arange(0, 3, 1 / 500) + rng.uniform(-2e-5, 2e-5, 1500)
    x = np.column_stack([np.sin(2 * np.pi * 17 * t), 0.5 * np.sin(2 * np.pi * 200 * t)])
    seg = align([Series("s", t, x, ("a", "b"))], source="test").segments[0]
    tt = seg.t0 + np.arange(seg.n) / 300
    assert np.abs(seg.data["a"] - np.sin(2 * np.pi * 17 * tt))[INNER].max() < 5e-3
    naive = np.interp(tt, t, x[:, 1])
    assert np.abs(naive[INNER]).max() > 0.15  # what interpolation alone leaves
    assert np.abs(seg.data["b"][INNER]).max() < 0.05
    # Offsets pass exactly (q ≈ -1.57 rad, FSR ≈ 300 counts), edges included.
    const = align([Series("s", t, np.full((len(t), 1), -1.5707963), ("c",))],
                  source="test").segments[0]
    np.testing.assert_allclose(const.data["c"], -1.5707963, rtol=0, atol=1e-12)


def test_gap_splits_into_trials_and_is_reported(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "rec_sqlite3", "sqlite3",
                    BagSpec(duration=5.0, joint_gaps=[(2.0, 2.3)]))
    result = import_rosbag(bag, tmp_path / "o", surface="steel", tool="soft")
    assert len(result.files) == 2
    (gap,) = result.alignment.gaps
    assert gap.stream == "/joint_states"
    assert gap.start_s - result.alignment.origin == pytest.approx(2.0, abs=0.01)
    starts = [read_trial(f).meta["segment"]["start_s"] for f in result.files]
    assert starts[0] == pytest.approx(0.0, abs=0.01)
    assert starts[1] == pytest.approx(2.3, abs=0.01)
    for f in result.files:  # each piece is right, nothing bridged across the gap
        got, want, _, _ = truth_at(f)
        np.testing.assert_allclose(got[INNER], want[INNER], atol=0.02)
    with pytest.raises(GapError) as err:
        import_rosbag(bag, tmp_path / "o2", surface="steel", tool="soft", split_gaps=False)
    assert "/joint_states" in str(err.value)
    assert re.search(r"no sample for 0\.30\d s between t = 1\.99\d s and 2\.30\d s",
                     str(err.value)), err.value


def test_bag_errors_name_topic_and_time(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "a.bag", "ros1", BagSpec(topics=("joint", "wrench")))
    with pytest.raises(MissingTopicError, match=r"topic '/fsr'.*not in the bag.*/joint_states"):
        import_rosbag(bag, tmp_path / "o", surface="steel", tool="soft")
    # ...while --fsr '' imports unlabelled trials.
    result = import_rosbag(bag, tmp_path / "o", surface="steel", tool="soft", fsr=None)
    assert not read_trial(result.files[0]).has_label

    bag = write_bag(tmp_path / "b_mcap", "mcap",
                    BagSpec(joint_type="std_msgs/msg/Float64", topics=("joint", "wrench")))
    with pytest.raises(MessageTypeError, match=r"'/joint_states'.*Float64.*JointState"):
        import_rosbag(bag, tmp_path / "o", surface="steel", tool="soft", fsr=None)

    def backwards(t: np.ndarray) -> np.ndarray:
        t = t.copy()
        t[700] = t[650]
        return t

    bag = write_bag(tmp_path / "c_sqlite3", "sqlite3", BagSpec(joint_stamp_hook=backwards))
    with pytest.raises(StampError,
                       match=r"'/joint_states', t = 1\.30\d+ s: .*message 700 goes back"):
        import_rosbag(bag, tmp_path / "o", surface="steel", tool="soft")

    bag = write_bag(tmp_path / "d_sqlite3", "sqlite3", BagSpec(duration=0.5))
    with pytest.raises(TooShortError, match="continuous for 1 s"):
        import_rosbag(bag, tmp_path / "o", surface="steel", tool="soft")

    bag = write_bag(tmp_path / "e_sqlite3", "sqlite3",
                    BagSpec(joint_names=("a", "b", "c", "d", "e", "f")))
    with pytest.raises(RobotIOError, match="no joint named like 'shoulder_pan'"):
        import_rosbag(bag, tmp_path / "o", surface="steel", tool="soft")
    with pytest.raises(RobotIOError, match="no such bag"):
        import_rosbag(tmp_path / "nope.bag", tmp_path / "o", surface="steel", tool="soft")


def test_rtde_log_imports_at_300hz_with_rotated_wrench(tmp_path: Path) -> None:
    log = write_rtde_csv(tmp_path / "log.csv", rotvec=[0.3, -2.2, 0.4])
    result = import_rtde(log, tmp_path / "o", surface="composite", tool="hard")
    got, want, label, want_label = truth_at(result.files[0])
    assert len(got) == 900
    np.testing.assert_allclose(got[INNER], want[INNER], atol=0.02)
    assert np.abs(label - want_label)[INNER].max() <= 2.0
    meta = read_trial(result.files[0]).meta
    assert any("rotated" in n for n in meta["notes"])
    assert meta["rates_hz"] == {"rtde": 500.0}


def test_rtde_map_variants_and_errors(tmp_path: Path) -> None:
    log = write_rtde_csv(tmp_path / "v.csv", fsr="standard_analog_input0",
                         rename={"timestamp": "time", **{f"actual_q_{i}": f"q{i}"
                                                         for i in range(6)}})
    with pytest.raises(MissingColumnError, match="no time column"):
        import_rtde(log, tmp_path / "o", surface="steel", tool="soft")
    result = import_rtde(log, tmp_path / "o", surface="steel", tool="soft",
                         mapping={"timestamp": "time", "actual_q": "q"},
                         fsr_column="standard_analog_input0")
    got, want, _, _ = truth_at(result.files[0])
    np.testing.assert_allclose(got[INNER], want[INNER], atol=0.02)
    assert any("BASE frame" in n for n in read_trial(result.files[0]).meta["notes"])

    log = write_rtde_csv(tmp_path / "nofsr.csv", fsr=None)
    with pytest.raises(MissingColumnError, match=r"column 'fsr'.*--fsr-column"):
        import_rtde(log, tmp_path / "o", surface="steel", tool="soft")

    def swap(rows: np.ndarray) -> np.ndarray:
        rows = rows.copy()
        rows[[100, 101]] = rows[[101, 100]]
        return rows

    log = write_rtde_csv(tmp_path / "back.csv", rows_hook=swap)
    with pytest.raises(StampError, match=r"column 'timestamp'.*row 101.*line 103"):
        import_rtde(log, tmp_path / "o", surface="steel", tool="soft")

    log = write_rtde_csv(tmp_path / "gap.csv", duration=4.0, gaps=[(1.5, 1.6)])
    with pytest.raises(GapError,
                       match=r"column 'timestamp', t = 1\.49\d+ s: rtde: no sample for 0\.10\d s"):
        import_rtde(log, tmp_path / "o", surface="steel", tool="soft", split_gaps=False)
    result = import_rtde(log, tmp_path / "o", surface="steel", tool="soft")
    assert len(result.files) == 2
    text = (tmp_path / "bad.csv")
    lines = write_rtde_csv(tmp_path / "ok.csv").read_text().splitlines()
    lines[50] = lines[50].replace(lines[50].split(",")[3], "nan?", 1)
    text.write_text("\n".join(lines) + "\n")
    with pytest.raises(RobotIOError, match=r"column 'actual_q_2'.*'nan\?'.*line 51"):
        import_rtde(text, tmp_path / "o", surface="steel", tool="soft")


def test_cli_import_reports_gaps_and_appends(tmp_path: Path) -> None:
    app = typer.Typer()
    register(app)
    log = write_rtde_csv(tmp_path / "gap.csv", duration=4.0, gaps=[(1.5, 1.6)])
    out = tmp_path / "ds"
    r = CliRunner().invoke(app, ["import", "rtde", str(log), "--out", str(out),
                                 "--surface", "steel", "--tool", "soft"])
    assert r.exit_code == 0, r.output
    assert "gap rtde: no sample" in r.output
    bag = write_bag(tmp_path / "rec_mcap", "mcap")
    r = CliRunner().invoke(app, ["import", "rosbag", str(bag), "--out", str(out),
                                 "--surface", "steel", "--tool", "soft", "--format", "csv"])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "manifest.json").read_text())
    assert [t["file"] for t in doc["trials"]] == [
        "steel__soft/trial_0000.parquet", "steel__soft/trial_0001.parquet",
        "steel__soft/trial_0002.csv"]
    assert (out / "steel__soft/trial_0002.json").exists()  # the CSV's sidecar
    r = CliRunner().invoke(app, ["import", "rosbag", str(bag), "--out", str(out),
                                 "--surface", "steel", "--tool", "soft", "--fsr", "/nope"])
    assert r.exit_code == 2
    assert "topic '/nope'" in r.output
