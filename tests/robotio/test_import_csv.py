"""`tipforce import csv`: a user's logs of any signal set, through a mapping file, into trials."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from robotio.cli import register
from robotio.csv_import import import_csv
from robotio.csv_mapping import read_mapping
from robotio.errors import DatasetMismatchError
from signals.dataset import Dataset
from signals.trial import read_trial
from tests.robotio.csv_builders import (
    JOINTS,
    arm_columns,
    arm_log,
    arm_mapping,
    force_true,
    q_true,
    tau_true,
    write_log,
)

INNER = slice(20, -20)  # 0.1 s at 200 Hz: away from the resampler's edges
Q = [f"q{j + 1}" for j in range(JOINTS)]
TAU = [f"tau{j + 1}" for j in range(JOINTS)]


def cli() -> typer.Typer:
    app = typer.Typer()
    register(app)
    return app


def test_seven_joints_at_1khz_resampled_to_200hz_match_the_signals(tmp_path: Path) -> None:
    t = np.arange(4000) / 1000.0
    # Semicolons and decimal commas, as a spreadsheet in many locales writes them; a 150 Hz
    # tone on every joint lies above the 100 Hz Nyquist frequency of the 200 Hz model rate.
    log = write_log(tmp_path / "run 1.csv", arm_columns(t, alias_hz=150.0), delimiter=";",
                    decimal=",")
    mapping = tmp_path / "franka.toml"
    mapping.write_text(arm_mapping(delimiter=";", decimal=","))
    result = import_csv([log], mapping, tmp_path / "ds", context={"peg": "round"})

    ds = Dataset(tmp_path / "ds")
    assert ds.schema == read_mapping(mapping).schema
    assert ds.schema.name == "franka-peg"
    assert ds.schema.sample_rate_hz == 200.0
    assert ds.schema.groups() == {"position": tuple(Q), "torque": tuple(TAU)}
    assert ds.schema.label.name == "force"
    assert ds.schema.label.unit == "N"
    assert [e.file for e in ds.entries] == ["panda__round/run_1.parquet"]
    assert ds.entries[0].context == {"robot": "panda", "peg": "round"}
    assert ds.entries[0].split == "support"
    [trial] = ds.load(ds.select(context={"peg": "round"}))
    assert list(trial.frame.columns) == ["t", *Q, *TAU, "force", "gt_contact"]
    assert trial.context == {"robot": "panda", "peg": "round"}
    assert len(trial.frame) == 800  # stamps 0 … 3.999 s: samples at 0 … 3.995 s
    assert np.allclose(np.diff(trial.frame["t"]), 1 / 200)
    assert result.logs[0].rate_hz == pytest.approx(1000.0)
    tt = trial.meta["segment"]["start_s"] + trial.frame["t"].to_numpy()
    q = trial.frame[Q].to_numpy()
    # Anti-aliased: the 0.05 rad tone is gone (plain decimation would fold it to 50 Hz).
    assert np.abs(q - q_true(tt))[INNER].max() < 2e-4
    assert np.abs(trial.frame[TAU].to_numpy() - tau_true(tt))[INNER].max() < 2e-3
    assert np.abs(trial.label() - force_true(tt))[INNER].max() < 1e-3  # scale -1: sign flipped
    assert trial.features().shape == (800, 2 * JOINTS)
    assert trial.meta["source"]["columns"]["q1"]["column"] == "joint_pos_0"


def test_tab_comments_and_unlabelled_logs_share_the_labelled_schema(tmp_path: Path) -> None:
    labelled = tmp_path / "labelled.toml"
    labelled.write_text(arm_mapping(delimiter="\t", comment="#"))
    # Unlabelled: [label] declares name and unit but no column, so the schema is the same.
    unlabelled = tmp_path / "unlabelled.toml"
    unlabelled.write_text(arm_mapping(delimiter="\t", comment="#").replace(
        'column = "ft_z"\n', ""))
    preamble = ["# logged by my_logger 2.1", "# operator: someone"]
    a = arm_log(tmp_path / "a.tsv", 2.0, delimiter="\t", preamble=preamble)
    b = arm_log(tmp_path / "b.tsv", 2.0, delimiter="\t", preamble=preamble)
    out = tmp_path / "ds"
    import_csv([a], labelled, out, context={"peg": "square"})
    result = import_csv([b], unlabelled, out, context={"peg": "square"}, split="test")
    assert not result.labelled
    ds = Dataset(out)
    by_split = {e.split: ds.load([e])[0] for e in ds.entries}
    assert by_split["support"].has_label
    assert not by_split["test"].has_label
    assert "force" not in by_split["test"].frame.columns
    assert "gt_contact" in by_split["test"].frame.columns


def test_stamps_at_a_steady_rate_need_no_time_column(tmp_path: Path) -> None:
    text = arm_mapping().replace('time = { column = "stamp_ms", scale = 0.001 }',
                                 "time = { rate_hz = 1000 }")
    (tmp_path / "m.toml").write_text(text)
    cols = arm_columns(np.arange(1500) / 1000.0)
    del cols["stamp_ms"]
    log = write_log(tmp_path / "x.csv", cols)
    import_csv([log], tmp_path / "m.toml", tmp_path / "ds", context={"peg": "round"})
    [trial] = Dataset(tmp_path / "ds").load(Dataset(tmp_path / "ds").entries)
    assert len(trial.frame) == 300


def test_gaps_split_and_reimport_replaces_the_same_file_names(tmp_path: Path) -> None:
    mapping = tmp_path / "m.toml"
    mapping.write_text(arm_mapping())
    t = np.arange(5000) / 1000.0
    keep = (t < 2.0) | (t > 2.5)
    cols = {k: v[keep] for k, v in arm_columns(t).items()}
    log = write_log(tmp_path / "run.csv", cols)
    other = arm_log(tmp_path / "other.csv", 2.0)
    out = tmp_path / "ds"
    first = import_csv([log, other], mapping, out, context={"peg": "round"})
    assert first.logs[0].trials == ["run_part1", "run_part2"]
    assert len(first.logs[0].alignment.gaps) == 1
    files = sorted(e.file for e in Dataset(out).entries)
    assert files == ["panda__round/other.parquet", "panda__round/run_part1.parquet",
                     "panda__round/run_part2.parquet"]
    # The log re-exported without the gap: its trials replace the two pieces.
    arm_log(tmp_path / "run.csv", 5.0)
    import_csv([log], mapping, out, context={"peg": "round"}, split="test", fmt="csv")
    ds = Dataset(out)
    assert sorted((e.file, e.split) for e in ds.entries) == [
        ("panda__round/other.parquet", "support"), ("panda__round/run.csv", "test")]
    assert not (out / "panda__round/run_part1.parquet").exists()
    assert read_trial(out / "panda__round/run.csv").context["peg"] == "round"
    assert len(json.loads((out / "manifest.json").read_text())["imports"]) == 2


@pytest.mark.parametrize(("change", "says"), [
    (('name = "franka-peg"', 'name = "ur10-peg"'), "name 'ur10-peg', expected 'franka-peg'"),
    (("sample_rate_hz = 200.0", "sample_rate_hz = 250.0"), "sample rate 250 Hz, expected 200"),
    (('name = "tau7"', 'name = "tau_7"'), "missing ['tau7'], extra ['tau_7']"),
])
def test_another_schema_in_the_same_folder_is_refused(tmp_path: Path,
                                                      change: tuple[str, str],
                                                      says: str) -> None:
    (tmp_path / "a.toml").write_text(arm_mapping())
    (tmp_path / "b.toml").write_text(arm_mapping().replace(*change))
    log = arm_log(tmp_path / "run.csv", 1.5)
    out = tmp_path / "ds"
    import_csv([log], tmp_path / "a.toml", out, context={"peg": "round"})
    before = (out / "manifest.json").read_text()
    with pytest.raises(DatasetMismatchError) as err:
        import_csv([log], tmp_path / "b.toml", out, context={"peg": "round"})
    assert str(out / "manifest.json") in str(err.value)
    assert "holds trials of schema 'franka-peg'" in str(err.value)
    assert says in str(err.value)
    assert (out / "manifest.json").read_text() == before


def test_cli_imports_and_fails_with_exit_2(tmp_path: Path) -> None:
    (tmp_path / "m.toml").write_text(arm_mapping())
    log = arm_log(tmp_path / "run.csv", 1.5)
    out = tmp_path / "ds"
    r = CliRunner().invoke(cli(), ["import", "csv", str(log), "--map", str(tmp_path / "m.toml"),
                                   "--out", str(out), "--context", "peg=round",
                                   "--format", "csv"])
    assert r.exit_code == 0, r.output
    assert "schema franka-peg: 14 input(s), label force [N], 200 Hz" in r.output
    assert "1500 rows at 1000.0 Hz" in r.output
    assert (out / "panda__round/run.csv").exists()
    assert (out / "panda__round/run.json").exists()
    r = CliRunner().invoke(cli(), ["import", "csv", str(log), "--map", str(tmp_path / "m.toml"),
                                   "--out", str(out), "--context", "gripper=soft"])
    assert r.exit_code == 2
    assert "undeclared label(s) ['gripper']" in r.output
    r = CliRunner().invoke(cli(), ["import", "csv", str(log), "--map", str(tmp_path / "m.toml"),
                                   "--out", str(out)])
    assert r.exit_code == 2
    assert "give them in [context] of" in r.output  # printed as text, not as rich markup


def test_the_imported_dataset_trains(tmp_path: Path) -> None:
    pytest.importorskip("torch")
    from training.data import load_splits

    (tmp_path / "m.toml").write_text(arm_mapping())
    out = tmp_path / "ds"
    for split, names in (("train", ["a", "b", "c"]), ("val", ["d"])):
        logs = [str(arm_log(tmp_path / f"{n}.csv", 1.5)) for n in names]
        r = CliRunner().invoke(cli(), ["import", "csv", *logs, "--map",
                                       str(tmp_path / "m.toml"), "--out", str(out),
                                       "--context", "peg=round", "--split", split])
        assert r.exit_code == 0, r.output
    splits = load_splits(out)
    assert splits.schema.name == "franka-peg"
    assert splits.context == {"robot": "panda", "peg": "round"}
    assert splits.features == [*Q, *TAU]
    assert [len(s) for s in splits.train] == [300, 300, 300]
    assert len(splits.val) == 1
    assert splits.train[0].x.shape == (300, 2 * JOINTS)
