"""`tipforce import mis-tool` on files written here in the published layout (known offsets and
gains), and on a few of the published recordings in ../shared when they are there."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from robotio.errors import RobotIOError
from robotio.mistool import (
    ANGLE_CHANNELS,
    RATE_CHANNELS,
    mis_tool_schema,
)
from robotio.mistool_import import grid_cells, import_mis_tool, offsets_table
from signals.dataset import Dataset
from signals.trial import read_trial
from tests.robotio.mistool_rig import (
    PITCH,
    README,
    RIG,
    load_command,
    want_gain,
    want_offset,
    write_base,
    write_folder,
)

# -- the import -----------------------------------------------------------------------------

def trial_of(out: Path, regime: str, stem: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    tr = read_trial(out / regime / f"{stem}.parquet")
    return {c: tr.frame[c].to_numpy() for c in tr.frame.columns}, tr.meta


PITCH_REGIME = "Tool_9_Maryland__R__Pitch_7"


def test_import_labels_pose_grid_and_offsets(pitch: Path, tmp_path: Path) -> None:
    res = import_mis_tool(pitch.parent, tmp_path / "out")
    assert res.schema == mis_tool_schema()
    assert [p.relative_to(tmp_path / "out").as_posix() for p in res.files] == [
        f"{PITCH_REGIME}/{s}.parquet" for s in ("000", "001", "012", "013")]
    (rep,) = res.folders
    assert (rep.folder, rep.trials, rep.splits) == (PITCH, 4, {"support": 4})
    assert rep.context == {"instrument": "Tool_9_Maryland", "jaw": "R", "condition": "Pitch_7"}
    assert rep.pose == {"roll_deg": 0.0, "pitch_deg": 30.0}
    cols, meta = trial_of(tmp_path / "out", PITCH_REGIME, "013")
    assert list(cols) == ["t", "omega_in", "omega_motor", "tau_in", "current", "command",
                          "tau_jaw", "gt_theta_jaw", "gt_load_command"]
    assert meta["context"] == rep.context
    assert meta["signal_schema"] == mis_tool_schema().to_dict()
    assert meta["split"] == "support"
    assert meta["trial_id"] == "013"
    assert meta["kind"] == "recorded"
    assert meta["pose"] == {"roll_deg": 0.0, "pitch_deg": 30.0}
    assert meta["grid"] == {"stop": 0, "speed": 1, "load": 3}
    assert meta["nominal"] == {"freq_hz": 0.3, "amplitude_deg": 30.0, "load_pct": 20.0}
    src = meta["source"]
    assert src["file"] == f"{PITCH}/013.TXT.xz"
    assert src["rows"] == 2000
    assert src["readme"] == README.strip()
    offsets = meta["offsets"]
    for name in ("tau_in", "current", "tau_jaw"):
        assert offsets["subtracted"][name] == pytest.approx(want_offset(name), rel=1e-6)
    # The offsets are subtracted: the trial means are the load's share alone.
    load = load_command(3)
    assert cols["gt_load_command"] == pytest.approx(np.full(100, load))
    for name in ("tau_in", "current", "tau_jaw"):
        assert cols[name].mean() == pytest.approx(want_gain(name) * load, rel=2e-3)
    ds = Dataset(tmp_path / "out")
    assert ds.schema == mis_tool_schema()
    assert ds.contexts() == [rep.context]
    assert grid_cells(ds.load(ds.entries)) == [(0, 0), (0, 1), (1, 2), (1, 3)]
    assert offsets_table(res.folders) == [{
        "folder": PITCH, "tau_in": round(want_offset("tau_in"), 3),
        "current": round(want_offset("current"), 3),
        "tau_jaw": round(want_offset("tau_jaw"), 3), "trials": 4, "n_support": 4}]


def test_offsets_none_keeps_raw_values(pitch: Path, tmp_path: Path) -> None:
    res = import_mis_tool(pitch, tmp_path / "out", offsets="none")
    assert res.folders[0].offsets.values == {}
    cols, meta = trial_of(tmp_path / "out", PITCH_REGIME, "012")
    assert meta["offsets"] == {"method": "none: raw readings", "subtracted": {},
                               "per_load_command": {}}
    load = load_command(2)
    for name in ("tau_in", "current", "tau_jaw"):
        assert cols[name].mean() == pytest.approx(want_offset(name) + want_gain(name) * load,
                                                  rel=2e-3)


def test_single_load_folder_left_unzeroed(tmp_path: Path) -> None:
    folder = write_folder(tmp_path / "src", "Tool_9_Maryland_R_Roll_2", ["000.TXT", "010.TXT"])
    res = import_mis_tool(folder, tmp_path / "out")
    offs = res.folders[0].offsets
    assert offs.values == {}
    assert offs.method == ("none: the folder has a single load level, so a sensor offset "
                           "cannot be told from the load")
    cols, meta = trial_of(tmp_path / "out", "Tool_9_Maryland__R__Roll_2", "010")
    assert meta["offsets"]["method"] == offs.method
    assert cols["tau_in"].mean() == pytest.approx(
        want_offset("tau_in") + want_gain("tau_in") * load_command(0), rel=2e-3)


def test_resampled_to_50_hz_rates_are_the_angle_derivative(pitch: Path, tmp_path: Path) -> None:
    import_mis_tool(pitch, tmp_path / "all", channels="all")
    import_mis_tool(pitch, tmp_path / "default")
    cols, _ = trial_of(tmp_path / "all", PITCH_REGIME, "001")
    default, _ = trial_of(tmp_path / "default", PITCH_REGIME, "001")
    n = 100  # 2 s at 1 kHz (t 0 … 1.999) → 100 samples at 50 Hz
    assert len(cols["t"]) == n
    np.testing.assert_array_equal(cols["t"], np.arange(n) / 50.0)
    t = cols["t"]
    inner = slice(5, -5)  # away from the resampler's edges
    want_theta = RIG.theta_amp * 2 * np.pi / 8192 * np.sin(2 * np.pi * t) + 1000 * 2 * np.pi / 8192
    np.testing.assert_allclose(cols["theta_in"][inner], want_theta[inner], atol=2e-3)
    np.testing.assert_allclose(cols["target"][inner], want_theta[inner], atol=2e-3)
    np.testing.assert_allclose(cols["theta_motor"][inner],
                               RIG.motor_amp * np.sin(2 * np.pi * t)[inner], atol=1e-2)
    for angle, rate in (("theta_in", "omega_in"), ("theta_motor", "omega_motor")):
        d = np.diff(cols[angle]) * 50.0
        np.testing.assert_allclose(cols[rate], np.concatenate([d[:1], d]), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(default[rate], cols[rate], rtol=1e-9, atol=1e-12)
    # The backward difference is the derivative half a sample back.
    amp = RIG.theta_amp * 2 * np.pi / 8192 * 2 * np.pi
    np.testing.assert_allclose(cols["omega_in"][inner],
                               amp * np.cos(2 * np.pi * (t - 0.01))[inner], atol=0.02 * amp)
    for name in ("tau_in", "current", "command", "tau_jaw"):
        np.testing.assert_allclose(default[name], cols[name], rtol=1e-9, atol=1e-12)


def test_channels_all_adds_the_angles(pitch: Path, tmp_path: Path) -> None:
    res = import_mis_tool(pitch, tmp_path / "out", channels="all")
    assert res.schema.name == "mis-tool-all"
    assert res.schema.feature_names == (
        "omega_in", "omega_motor", "tau_in", "current", "command", "theta_in", "theta_motor",
        "target")
    assert res.schema.channels == RATE_CHANNELS + ANGLE_CHANNELS
    assert mis_tool_schema().feature_names == tuple(c.name for c in RATE_CHANNELS)
    assert mis_tool_schema().groups() == {"velocity": ("omega_in", "omega_motor"),
                                          "torque": ("tau_in",),
                                          "current": ("current", "command")}
    cols, _ = trial_of(tmp_path / "out", PITCH_REGIME, "000")
    assert list(cols)[:9] == ["t", *res.schema.feature_names]
    with pytest.raises(ValueError, match=r"^channels 'some': expected default or all$"):
        mis_tool_schema(channels="some")  # type: ignore[arg-type]


def test_base_split_is_stratified(pitch: Path, tmp_path: Path) -> None:
    write_base(pitch.parent)
    res = import_mis_tool(pitch.parent, tmp_path / "out", base="4", val_fraction=0.2, seed=3)
    by = {r.folder: r for r in res.folders}
    assert by["Tool_9_Maryland_R_4"].splits == {"train": 8, "val": 2}
    assert by["Tool_9_Maryland_R_4"].pose == {}
    assert by[PITCH].splits == {"support": 4}
    ds = Dataset(tmp_path / "out")
    val = ds.load(ds.select(split="val"))
    cells = sorted((t.meta["grid"]["speed"], t.meta["grid"]["load"]) for t in val)
    assert [c[0] for c in cells] == [0, 1]  # one per speed
    assert cells[0][1] != cells[1][1]  # at two load levels
    assert all(t.context["condition"] == "4" for t in val)
    import_mis_tool(pitch.parent, tmp_path / "again", base="Tool_9_Maryland_R_4", seed=3)
    assert [e.split for e in Dataset(tmp_path / "again").entries] == [
        e.split for e in ds.entries]


def test_base_must_name_a_folder(pitch: Path, tmp_path: Path) -> None:
    with pytest.raises(RobotIOError) as err:
        import_mis_tool(pitch.parent, tmp_path / "out", base="Pitch_9")
    assert str(err.value) == (f"{pitch.parent}: --base 'Pitch_9' names no condition "
                              f"folder(s) here ({PITCH}); give the folder's full name")
    assert not (tmp_path / "out").exists()


def test_ambiguous_base_needs_the_folder_name(tmp_path: Path) -> None:
    src = tmp_path / "src"
    for name in ("Tool_9_Maryland_L_4", "Tool_9_Maryland_R_4"):
        write_folder(src, name, ["00.TXT", "01.TXT", "10.TXT", "11.TXT"], readme=None)
    with pytest.raises(RobotIOError) as err:
        import_mis_tool(src, tmp_path / "out", base="4")
    assert str(err.value) == (f"{src}: --base '4' names 2 condition folder(s) here "
                              "(Tool_9_Maryland_L_4, Tool_9_Maryland_R_4); give the folder's "
                              "full name")
    res = import_mis_tool(src, tmp_path / "out", base="Tool_9_Maryland_R_4")
    assert {r.folder: r.splits for r in res.folders} == {
        "Tool_9_Maryland_L_4": {"support": 4}, "Tool_9_Maryland_R_4": {"train": 3, "val": 1}}
    doc = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert doc["imports"][0]["source"]["base"] == "Tool_9_Maryland_R_4"


def test_reimport_is_idempotent(pitch: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    first = import_mis_tool(pitch, out)
    doc1 = json.loads((out / "manifest.json").read_text())
    bytes1 = {p.name: p.read_bytes() for p in first.files}
    second = import_mis_tool(pitch, out)
    doc2 = json.loads((out / "manifest.json").read_text())
    assert second.files == first.files
    assert doc2["trials"] == doc1["trials"]
    assert len(doc2["trials"]) == 4
    assert {p.name: p.read_bytes() for p in second.files} == bytes1
    assert len(doc2["imports"]) == 2


def test_import_into_another_schema_refused(pitch: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    import_mis_tool(pitch, out)
    # The manifest's trials lack the angles the new import would add.
    with pytest.raises(ValueError, match=r"manifest.json holds trials of another schema "
                                         r"\(channels: missing \['theta_in', 'theta_motor', "
                                         r"'target'\], extra \[\]\); import into a new --out "
                                         r"folder$"):
        import_mis_tool(pitch, out, channels="all")


def test_folder_not_matching_needs_context(tmp_path: Path) -> None:
    folder = write_folder(tmp_path / "src", "Session_A", ["00.TXT", "01.TXT"])
    with pytest.raises(RobotIOError, match=r"Session_A: folder name is not Tool_<n>_<type>"):
        import_mis_tool(folder, tmp_path / "out")
    with pytest.raises(RobotIOError, match=r"folder name is not"):
        import_mis_tool(folder, tmp_path / "out", context={"jaw": "L"})
    res = import_mis_tool(folder, tmp_path / "out",
                          context={"instrument": "Tool_2_Maryland", "jaw": "L",
                                   "condition": "bench"})
    assert res.folders[0].context == {"instrument": "Tool_2_Maryland", "jaw": "L",
                                      "condition": "bench"}
    assert res.files[0].parent.name == "Tool_2_Maryland__L__bench"


def test_context_overrides_folder_labels(pitch: Path, tmp_path: Path) -> None:
    res = import_mis_tool(pitch, tmp_path / "out", context={"jaw": "L"})
    assert res.folders[0].context == {"instrument": "Tool_9_Maryland", "jaw": "L",
                                      "condition": "Pitch_7"}
    with pytest.raises(Exception, match=r"folder Tool_9_Maryland_R_Pitch_7: undeclared "
                                        r"label\(s\) \['tool'\]"):
        import_mis_tool(pitch, tmp_path / "o2", context={"tool": "x"})


def test_progress_counts_every_file(pitch: Path, tmp_path: Path) -> None:
    seen: list[tuple[str, int, int]] = []
    import_mis_tool(pitch, tmp_path / "out", progress=lambda f, d, t: seen.append((f, d, t)))
    assert seen == [(PITCH, k, 4) for k in range(1, 5)]
