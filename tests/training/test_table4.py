"""Table IV end to end on a tiny synthetic benchmark (numbers meaningless, plumbing real)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from runtime.adapt import AdaptConfig, encode_each
from runtime.context_select import auroc
from runtime.onnx_runtime import Runtime
from tests.training.film_fixtures import write_synthetic_dataset
from training.film_train import film_recipe
from training.tables.table4 import ForgettingError, Table4Config, _check_retained, run_table4
from training.trainer import TrainConfig


@pytest.fixture(scope="module")
def table(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path, Path]:  # type: ignore[type-arg]
    data = write_synthetic_dataset(tmp_path_factory.mktemp("ds"), n_train=3, n_val=2,
                                   n_support=3, n_test=2, n_oracle=3)
    out = tmp_path_factory.mktemp("t4")
    cfg = Table4Config(
        seeds=(0,), k=2, k_sweep=(1, 3), window=20, finetune_epochs=1,
        oracle_minutes=0.05, oracle_epochs=1, selection_seconds=0.2,
        pretrain=film_recipe(formulation="tbptt", max_epochs=2, patience=2, stream_batch=2,
                             chunk=120, burn_in=50, threads=1))
    return run_table4(data, out, cfg), out, data


def test_table4_writes_every_row(table: tuple[dict, Path, Path]) -> None:  # type: ignore[type-arg]
    doc, out, _ = table
    seed = doc["seeds"][0]
    assert seed["retained"]["bit_identical"] is True
    assert seed["retained"]["rmse"] == seed["baseline"]["rmse"]
    assert set(seed["regimes"]) == {"steel__hard", "composite__soft"}
    row = seed["regimes"]["steel__hard"]
    assert set(row["few_shot"]) == {"z", "z+readout"}
    assert set(row["sweep"]["z"]) == {"1", "3"}
    assert {"rmse", "wood_rmse"} <= set(row["finetune"])
    assert "rmse" in row["oracle"]
    gated = row["gated"]
    assert gated["decision"] in ("accepted", "rejected")
    assert gated["zero_shot_rmse"] == pytest.approx(row["zero_shot"]["rmse"])
    if gated["decision"] == "rejected":  # a rejected job serves z0
        assert gated["rmse"] == gated["zero_shot_rmse"]
    assert 0.0 <= row["few_shot"]["z"]["coverage"] <= 1.0
    assert set(seed["selection"]["ood_auroc"]) == {"wood__standard", "steel__hard",
                                                   "composite__soft"}
    assert json.loads((out / "table4.json").read_text())["seeds"][0]["seed"] == 0
    md = (out / "table4.md").read_text()
    assert "SIMULATED" in md
    assert "the validation gate" in md
    assert "served worse than zero-shot in" in md
    assert "26.9" in md
    assert (out / "table4.png").exists()
    assert (out / "table4_sweep.png").exists()


def test_changed_baseline_predictions_raise(table: tuple[dict, Path, Path]) -> None:  # type: ignore[type-arg]
    _, out, data = table
    from physics.dataset import Dataset

    ds = Dataset(data)
    val = ds.load(ds.select(surface="wood", tool="standard", split="val"))
    art = out / "work" / "artifacts_seed0"
    rt = Runtime(art)
    acfg = AdaptConfig()
    before = [rt.head.predict(p.features, rt.head.z0) for p in encode_each(rt, val, acfg)]
    _check_retained(rt, art, val, before, acfg)
    before[0] = before[0].copy()
    before[0][0] = np.nextafter(before[0][0], np.inf)  # one ulp is enough to fail
    with pytest.raises(ForgettingError, match="must never happen"):
        _check_retained(rt, art, val, before, acfg)


def test_auroc_extremes_and_ties() -> None:
    assert auroc(np.array([3.0, 4.0]), np.array([1.0, 2.0])) == 1.0
    assert auroc(np.array([1.0]), np.array([2.0])) == 0.0
    assert auroc(np.array([1.0, 1.0]), np.array([1.0])) == 0.5


def test_runs_over_disjoint_seeds_merge_into_one_report(
        table: tuple[dict, Path, Path], tmp_path: Path) -> None:  # type: ignore[type-arg]
    from training.tables.table4_cli import merge_table4

    doc, out, _ = table
    other = json.loads(json.dumps(doc, default=float))
    other["seeds"][0]["seed"] = 7
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "table4.json").write_text(json.dumps(other))
    md = merge_table4([out, tmp_path / "b"], tmp_path / "m", command="merged")
    merged = json.loads((tmp_path / "m" / "table4.json").read_text())
    assert [s["seed"] for s in merged["seeds"]] == [0, 7]
    assert "Seeds: 2 (0, 7)" in md.read_text()
    with pytest.raises(ValueError, match="share a seed"):
        merge_table4([out, out], tmp_path / "m2")


def test_seeds_in_parallel_processes_match_serial_ones(
        table: tuple[dict, Path, Path], tmp_path: Path) -> None:  # type: ignore[type-arg]
    doc, _, data = table
    cfg = Table4Config(**{**doc["config"], "pretrain": TrainConfig(**doc["config"]["pretrain"]),
                          "seeds": (0, 1), "jobs": 2, "finetune_epochs": 0, "oracle": False,
                          **{k: tuple(v) for k, v in doc["config"].items()
                             if k in ("k_sweep", "modes")}})
    par = run_table4(data, tmp_path, cfg)
    assert [s["seed"] for s in par["seeds"]] == [0, 1]  # by seed, not by finish order
    serial, again = doc["seeds"][0], par["seeds"][0]
    assert again["pretrain"]["best_val_rmse_adc"] == pytest.approx(
        serial["pretrain"]["best_val_rmse_adc"], rel=1e-6)
    assert again["baseline"]["rmse"] == pytest.approx(serial["baseline"]["rmse"], rel=1e-6)
    assert par["seeds"][1]["baseline"]["rmse"] != again["baseline"]["rmse"]


def test_a_finished_run_gets_its_gated_rows_from_its_artifacts(
        table: tuple[dict, Path, Path], tmp_path: Path) -> None:  # type: ignore[type-arg]
    from training.tables.table4_gate import add_gated_rows

    doc, out, data = table
    stripped = json.loads(json.dumps(doc, default=float))
    for row in stripped["seeds"][0]["regimes"].values():
        row.pop("gated", None)
    (tmp_path / "table4.json").write_text(json.dumps(stripped))
    again = add_gated_rows(data, tmp_path, [out / "work"])
    for name, row in again["seeds"][0]["regimes"].items():
        before = doc["seeds"][0]["regimes"][name]["gated"]
        assert row["gated"]["rmse"] == pytest.approx(before["rmse"])
    with pytest.raises(FileNotFoundError, match="artifacts_seed0"):
        add_gated_rows(data, tmp_path, [tmp_path])
