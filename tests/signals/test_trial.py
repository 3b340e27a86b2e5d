"""The trial format by schema: a non-swab trial round trips (Parquet and CSV + sidecar), a file
of another schema is refused naming the difference, a file with no schema is a swab one."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from signals.schema import Channel
from signals.swab import COLUMNS, FEATURES, SWAB
from signals.trial import (
    Trial,
    TrialFormatError,
    check_columns,
    decode_trial,
    read_trial,
    write_trial,
)
from tests.signals.builders import RIG, rig_trial


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_rig_trial_round_trips(tmp_path: Path, suffix: str) -> None:
    trial = rig_trial()
    path = write_trial(trial, tmp_path / f"ur5__p1/trial_0000{suffix}")
    if suffix == ".csv":
        side = json.loads(path.with_suffix(".json").read_text())
        assert side["signal_schema"] == RIG.to_dict()
        assert side["context"] == {"robot": "ur5", "peg": "p1"}
        assert path.read_text().splitlines()[0] == "t,u,v,w,force,gt_truth"
    back = read_trial(path)
    assert back.meta["signal_schema"] == RIG.to_dict()
    assert back.meta["context"] == {"robot": "ur5", "peg": "p1"}
    assert back.schema == RIG
    assert back.context == {"robot": "ur5", "peg": "p1"}
    assert list(back.frame.columns) == ["t", "u", "v", "w", "force", "gt_truth"]
    pd.testing.assert_frame_equal(back.frame, trial.frame, check_dtype=False)


def test_rig_trial_accessors() -> None:
    trial = rig_trial(n=5)
    assert trial.label_name == "force"
    assert trial.has_label
    feats = trial.features()
    assert feats.shape == (5, 3)
    assert feats.dtype == np.float32
    np.testing.assert_array_equal(feats[3], [3.0, 6.0, -3.0])
    np.testing.assert_allclose(trial.label(), np.arange(5) / 10, rtol=1e-6)
    assert trial.label().dtype == np.float32
    assert list(trial.ground_truth().columns) == ["gt_truth"]
    assert trial.surface == ""
    assert trial.tool == ""


def test_rig_trial_without_label() -> None:
    trial = rig_trial(n=4, label=False)
    assert not trial.has_label
    with pytest.raises(TrialFormatError, match=r"^column 'force': trial has no label "
                                               r"\('force'\)$"):
        trial.label()
    trial.frame["force"] = np.nan
    assert not trial.has_label


def test_columns_written_in_schema_order(tmp_path: Path) -> None:
    trial = rig_trial(n=3)
    trial.frame = trial.frame[["gt_truth", "force", "w", "t", "v", "u"]]
    back = read_trial(write_trial(trial, tmp_path / "a.parquet"))
    assert list(back.frame.columns) == ["t", "u", "v", "w", "force", "gt_truth"]


def test_read_with_another_schema_names_the_difference(tmp_path: Path) -> None:
    path = write_trial(rig_trial(), tmp_path / "a.parquet")
    other = dataclasses.replace(RIG, name="rig2", sample_rate_hz=50.0,
                                channels=(*RIG.channels[:2], Channel("w", "mA", "sense")))
    with pytest.raises(TrialFormatError) as err:
        read_trial(path, schema=other)
    assert str(err.value) == ("file 'a.parquet': signal schema 'rig' does not match 'rig2': "
                              "channel 'w' in 'A', expected 'mA'; sample rate 100 Hz, "
                              "expected 50 Hz")
    assert err.value.file == "a.parquet"
    with pytest.raises(TrialFormatError, match=r"does not match 'ur5e-swab': channels: missing "):
        read_trial(path, schema=SWAB)
    assert read_trial(path, schema=RIG).schema == RIG


def test_read_a_swab_model_rejects_rig_but_same_schema_passes(tmp_path: Path) -> None:
    path = write_trial(rig_trial(), tmp_path / "a.csv")
    same = dataclasses.replace(RIG, description="reworded")
    assert read_trial(path, schema=same).meta["signal_schema"] == RIG.to_dict()


def swab_frame(n: int = 4) -> pd.DataFrame:
    data = {c: np.arange(n, dtype=np.float64) + k for k, c in enumerate(COLUMNS)}
    return pd.DataFrame(data, columns=list(COLUMNS))


def test_file_declaring_no_schema_is_swab(tmp_path: Path) -> None:
    meta = {"surface": "steel", "tool": "soft", "seed": 3}
    path = write_trial(Trial(swab_frame(), meta), tmp_path / "s.parquet")
    back = read_trial(path)
    assert back.meta == meta
    assert "signal_schema" not in back.meta
    assert back.schema == SWAB
    assert back.context == {"surface": "steel", "tool": "soft"}
    assert back.label_name == "fsr"
    assert back.features().shape == (4, len(FEATURES))
    np.testing.assert_array_equal(back.features()[0], np.arange(1, 25, dtype=np.float32))
    assert read_trial(path, schema=SWAB).meta == meta


def test_swab_context_leaves_out_missing_labels() -> None:
    assert Trial(swab_frame(), {"surface": "wood", "tool": ""}).context == {"surface": "wood"}


def test_file_without_schema_read_with_a_given_schema(tmp_path: Path) -> None:
    trial = rig_trial(n=3)
    del trial.meta["signal_schema"]
    path = write_trial(Trial(trial.frame, {"context": {"robot": "a", "peg": "b"}}),
                       tmp_path / "x.csv")
    with pytest.raises(TrialFormatError, match=r"column 'q1': missing column\(s\) \['q1'"):
        read_trial(path)  # no schema given or declared: swab columns expected
    back = read_trial(path, schema=RIG)
    assert back.meta["signal_schema"] == RIG.to_dict()
    assert back.schema == RIG


def test_malformed_declared_schema(tmp_path: Path) -> None:
    path = write_trial(rig_trial(n=3), tmp_path / "bad.csv")
    side = path.with_suffix(".json")
    meta = json.loads(side.read_text())
    meta["signal_schema"]["sample_rate_hz"] = -1
    side.write_text(json.dumps(meta))
    with pytest.raises(TrialFormatError, match=r"^file 'bad.csv': its signal schema is "
                                               r"malformed: sample rate must be > 0 Hz"):
        read_trial(path)


def test_check_columns_with_a_schema_names_the_missing_channel() -> None:
    frame = rig_trial(n=3).frame.drop(columns=["v"])
    with pytest.raises(TrialFormatError) as err:
        check_columns(frame, name="f.csv", schema=RIG)
    assert str(err.value) == ("file 'f.csv', column 'v': missing column(s) ['v']; expected "
                              "leading columns ['t', 'u', 'v', 'w']")
    assert err.value.column == "v"


def test_check_columns_with_a_schema_order_label_and_extras() -> None:
    frame = rig_trial(n=3).frame
    check_columns(frame, schema=RIG, require_label=True)
    with pytest.raises(TrialFormatError, match=r"column 2 is 'v', expected 'u'"):
        check_columns(frame[["t", "v", "u", "w", "force"]], schema=RIG)
    with pytest.raises(TrialFormatError, match=r"^column 'force': missing label column$"):
        check_columns(frame[["t", "u", "v", "w"]], schema=RIG, require_label=True)
    odd = frame.assign(extra=1.0)
    with pytest.raises(TrialFormatError, match=r"column 'extra': unexpected column\(s\) "
                                               r"\['extra'\]; extra columns must start with "
                                               r"'gt_'"):
        check_columns(odd, schema=RIG)


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_bytes_and_files_go_through_the_one_reader(tmp_path: Path, suffix: str) -> None:
    trial = rig_trial()
    path = write_trial(trial, tmp_path / f"trial_0000{suffix}")
    meta = json.loads(path.with_suffix(".json").read_text()) if suffix == ".csv" else None
    decoded = decode_trial(path.read_bytes(), path.name, schema=RIG, meta=meta,
                           require_label=True)
    from_file = read_trial(path, schema=RIG)
    assert decoded.meta == from_file.meta
    pd.testing.assert_frame_equal(decoded.frame, from_file.frame)


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_size_is_checked_before_decoding(tmp_path: Path, suffix: str) -> None:
    path = write_trial(rig_trial(n=20), tmp_path / f"trial_0000{suffix}")
    seen: list[tuple[int, int, bool]] = []

    class TooLarge(Exception):
        pass

    def check_size(rows: int, columns: int, *, about: bool) -> None:
        seen.append((rows, columns, about))
        raise TooLarge

    with pytest.raises(TooLarge):
        decode_trial(path.read_bytes(), path.name, schema=RIG, check_size=check_size)
    assert seen == [(20, 6, suffix == ".csv")]


@pytest.mark.parametrize(("name", "data", "message"), [
    ("x.parquet", b"PAR1 not really", "not a readable Parquet file"),
    ("x.csv", b"\xff\xfe,t", "not UTF-8 text"),
    ("x.csv", b"", "file is empty"),
    ("x.xlsx", b"x", "unsupported extension"),
])
def test_unreadable_bytes_name_the_file(name: str, data: bytes, message: str) -> None:
    with pytest.raises(TrialFormatError, match=message) as info:
        decode_trial(data, name)
    assert info.value.file == name
