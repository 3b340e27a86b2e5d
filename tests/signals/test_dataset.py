"""Dataset layout by schema: swab entries keep the old keys (and digests), non-swab manifests
carry their schema and contexts, select by (partial) context, regimes in label order."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from signals.dataset import (
    MANIFEST_SCHEMA,
    Dataset,
    TrialEntry,
    entry_for,
    file_digest,
    read_manifest,
    write_manifest,
)
from signals.schema import SchemaError
from signals.swab import SWAB
from signals.trial import write_trial
from tests.signals.builders import RIG, rig_trial

SWAB_KEYS = {"file", "surface", "tool", "split", "seed", "sha256"}


def test_swab_entry_has_no_context_key() -> None:
    e = entry_for(file="wood__standard/trial_0000.parquet",
                  context={"tool": "standard", "surface": "wood"}, split="train", seed=4,
                  sha256="ab" * 32)
    assert e == TrialEntry("wood__standard/trial_0000.parquet", "wood", "standard", "train", 4,
                           "ab" * 32)
    doc = e.to_dict()
    assert set(doc) == SWAB_KEYS
    assert doc == {"file": "wood__standard/trial_0000.parquet", "surface": "wood",
                   "tool": "standard", "split": "train", "seed": 4, "sha256": "ab" * 32}
    assert e.labels == {"surface": "wood", "tool": "standard"}
    assert e.regime == "wood__standard"
    assert TrialEntry.from_dict(doc) == e


def test_rig_entry_carries_its_context() -> None:
    e = entry_for(file="ur5__p1/a.parquet", context={"peg": "p1", "robot": "ur5"},
                  split="val", seed=1, sha256="cd" * 32, schema=RIG)
    assert (e.surface, e.tool) == ("", "")
    assert e.context == {"robot": "ur5", "peg": "p1"}
    doc = e.to_dict()
    assert set(doc) == SWAB_KEYS | {"context"}
    assert doc["context"] == {"robot": "ur5", "peg": "p1"}
    assert TrialEntry.from_dict(json.loads(json.dumps(doc))) == e
    assert e.regime == "ur5__p1"
    assert e.matches({"robot": "ur5"})
    assert e.matches({})
    assert not e.matches({"robot": "ur5", "peg": "p2"})


def test_entry_for_checks_the_context() -> None:
    with pytest.raises(SchemaError, match=r"missing label\(s\) \['peg'\]"):
        entry_for(file="a", context={"robot": "ur5"}, split="val", seed=0, sha256="", schema=RIG)
    with pytest.raises(SchemaError, match=r"undeclared label\(s\) \['robot'\]"):
        entry_for(file="a", context={"surface": "wood", "tool": "hard", "robot": "x"},
                  split="val", seed=0, sha256="")


def test_from_dict_of_an_old_swab_entry() -> None:
    e = TrialEntry.from_dict({"file": "f", "surface": "wood", "tool": "hard", "split": "test",
                              "sha256": "00"})
    assert (e.seed, e.context) == (0, {})


def write_swab_manifest(root: Path) -> Path:
    entries = [entry_for(file=f"wood__standard/trial_{i:04d}.parquet",
                         context={"surface": "wood", "tool": "standard"}, split=s, seed=i,
                         sha256=f"{i:064x}") for i, s in enumerate(["val", "train", "train"])]
    return write_manifest(root, entries, {"kind": "simulated"}, schema=SWAB)


def test_swab_manifest_and_digest_unchanged(tmp_path: Path) -> None:
    path = write_swab_manifest(tmp_path)
    doc = json.loads(path.read_text())
    assert set(doc) == {"schema", "kind", "trials"}  # no signal_schema for the swab
    assert all(set(t) == SWAB_KEYS for t in doc["trials"])
    assert [t["file"] for t in doc["trials"]] == [
        f"wood__standard/trial_{i:04d}.parquet" for i in range(3)]
    ds = Dataset(tmp_path)
    assert ds.schema == SWAB
    # The digest as computed before contexts existed: the six keys of each entry.
    old = [{"file": t["file"], "surface": t["surface"], "tool": t["tool"], "split": t["split"],
            "seed": t["seed"], "sha256": t["sha256"]} for t in doc["trials"]]
    assert ds.digest == hashlib.sha256(json.dumps(old, sort_keys=True).encode()).hexdigest()


@pytest.fixture
def rig_dataset(tmp_path: Path) -> Path:
    entries = []
    plan = [("ur5", "p1", "train"), ("ur5", "p1", "train"), ("ur5", "p1", "val"),
            ("ur5", "p2", "support"), ("kuka", "p1", "support"), ("kuka", "p1", "test")]
    for i, (robot, peg, split) in enumerate(plan):
        rel = f"{robot}__{peg}/trial_{i:04d}.parquet"
        path = write_trial(rig_trial(n=10, robot=robot, peg=peg, seed=i), tmp_path / rel)
        entries.append(entry_for(file=rel, context={"robot": robot, "peg": peg}, split=split,
                                 seed=i, sha256=file_digest(path), schema=RIG))
    write_manifest(tmp_path, entries, {"kind": "recorded"}, schema=RIG)
    return tmp_path


def test_rig_manifest_names_its_schema(rig_dataset: Path) -> None:
    doc = json.loads((rig_dataset / "manifest.json").read_text())
    assert doc["schema"] == MANIFEST_SCHEMA
    assert doc["signal_schema"] == RIG.to_dict()
    # JSON sorts keys: the manifest holds peg before robot.
    assert list(doc["trials"][0]["context"]) == ["peg", "robot"]
    ds = Dataset(rig_dataset)
    assert ds.schema == RIG
    assert list(ds.entries[0].context) == ["robot", "peg"]


def test_rig_regimes_and_contexts_in_label_order(rig_dataset: Path) -> None:
    ds = Dataset(rig_dataset)
    assert ds.regimes() == ["kuka__p1", "ur5__p1", "ur5__p2"]
    assert ds.contexts() == [{"robot": "kuka", "peg": "p1"}, {"robot": "ur5", "peg": "p1"},
                             {"robot": "ur5", "peg": "p2"}]
    assert [list(c) for c in ds.contexts()] == [["robot", "peg"]] * 3


def test_rig_select_full_and_partial_contexts(rig_dataset: Path) -> None:
    ds = Dataset(rig_dataset)

    def files(entries: list[TrialEntry]) -> list[str]:
        return [e.file.split("/")[1] for e in entries]

    assert files(ds.select(context={"robot": "ur5", "peg": "p1"}, split="train")) == [
        "trial_0000.parquet", "trial_0001.parquet"]
    assert files(ds.select(context={"robot": "ur5"})) == [
        "trial_0000.parquet", "trial_0001.parquet", "trial_0002.parquet", "trial_0003.parquet"]
    assert files(ds.select(context={"peg": "p1"}, split="support")) == ["trial_0004.parquet"]
    assert ds.select(context={"robot": "abb"}) == []
    assert ds.select(surface="wood") == []
    assert len(ds.select()) == 6
    with pytest.raises(ValueError, match=r"^unknown split 'dev'; expected one of train, val, "
                                         r"support, test, oracle$"):
        ds.select(split="dev")


def test_rig_load_reads_with_the_dataset_schema(rig_dataset: Path) -> None:
    ds = Dataset(rig_dataset)
    trials = ds.load(ds.select(context={"robot": "kuka"}))
    assert [t.context for t in trials] == [{"robot": "kuka", "peg": "p1"}] * 2
    assert all(t.schema == RIG for t in trials)


def test_read_manifest(rig_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> None:
    entries, info = read_manifest(rig_dataset)
    # Sorted by file: kuka__p1 first.
    assert [e.split for e in entries] == ["support", "test", "train", "train", "val", "support"]
    assert entries == [e for e in Dataset(rig_dataset).entries]
    assert info["kind"] == "recorded"
    assert info["signal_schema"] == RIG.to_dict()
    assert set(info) == {"kind", "signal_schema"}
    empty = tmp_path_factory.mktemp("empty")
    assert read_manifest(empty) == ([], {})
    (empty / "manifest.json").write_text(json.dumps({"schema": "x/0", "trials": []}))
    with pytest.raises(ValueError, match=r"schema 'x/0', expected 'tipforce.dataset/1'"):
        read_manifest(empty)


def test_dataset_bad_documents(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"manifest.json not found"):
        Dataset(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({
        "schema": MANIFEST_SCHEMA, "trials": [],
        "signal_schema": {**RIG.to_dict(), "context_labels": ["Bad"]}}))
    with pytest.raises(ValueError, match=r"its signal schema is malformed: invalid context "
                                         r"label 'Bad'"):
        Dataset(tmp_path)


def test_read_manifest_entries_name_their_folder(rig_dataset: Path) -> None:
    # The manifest's JSON sorts context keys (peg, robot); an entry's regime is its folder.
    entries, _ = read_manifest(rig_dataset)
    assert [e.file.split("/")[0] for e in entries] == [e.regime for e in entries]
    assert [list(e.context) for e in entries] == [["robot", "peg"]] * 6
