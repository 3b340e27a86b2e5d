"""Smoke runs of every reproduction table on the tiny synthetic benchmark (seconds each)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from training.tables.reproduce import ReproduceConfig, reproduce
from training.trainer import TrainConfig

TINY = TrainConfig(max_epochs=1, patience=1, T=40, stream_batch=4, seg_len=450, chunk=150,
                   burn_in=50, conv_chunk=128, windows_per_epoch=600, val_stride=8)


def tiny(**kw: object) -> ReproduceConfig:
    return ReproduceConfig(seeds=2, train=TINY, latency_reps=5, eval_stride=4, **kw)  # type: ignore[arg-type]


def test_table1_writes_tables_figures_and_statistics(tiny_bench: Path, tmp_path: Path) -> None:
    doc = reproduce("1", tiny_bench, tmp_path, tiny(archs=("cnn", "lstm")), command="x")
    assert set(doc["rows"]) == {"cnn", "lstm"}
    lstm = doc["rows"]["lstm"]
    assert lstm["params"] == 60_545
    assert lstm["rmse"]["std"] > 0  # two seeds really differ
    assert len(lstm["per_trial_rmse_mean"]) == 3
    assert doc["wilcoxon"]["best"] == doc["ranking"][0]
    assert "windows_rmse" in doc["stream_vs_windows"]
    for name in ("table1.md", "table1.json", "profiles.png", "residuals.png"):
        assert (tmp_path / name).stat().st_size > 0
    md = (tmp_path / "table1.md").read_text()
    assert "Simulated data" in md
    assert "26.99" in md  # the paper's number beside ours
    assert json.loads((tmp_path / "table1.json").read_text())["data_digest"]


def test_tables_2_3_and_window_sweep(tiny_bench: Path, tmp_path: Path) -> None:
    cfg = tiny(fractions=(0.25, 1.0), ablations=("full", "no_ft"), t_sweep=(20, 40))
    cfg.seeds = 1
    t2 = reproduce("2", tiny_bench, tmp_path, cfg)
    assert [r["trials"] for r in t2["rows"]] == [2, 8]
    t3 = reproduce("3", tiny_bench, tmp_path, cfg)
    assert [r["input_dim"] for r in t3["rows"]] == [24, 18]
    tw = reproduce("window", tiny_bench, tmp_path, cfg)
    assert [r["T"] for r in tw["rows"]] == [20, 40]
    assert (tmp_path / "window_T.png").exists()
    assert "No F/T sensor" in (tmp_path / "table3.md").read_text()


def test_unknown_table_is_refused(tiny_bench: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="expected one of 1, 2, 3, window"):
        reproduce("5", tiny_bench, tmp_path, tiny())


def test_parallel_runs_give_the_same_records_as_serial(tiny_bench: Path) -> None:
    from training.tables.reproduce import Task, run_tasks

    tasks = [Task(TrainConfig(**{**TINY.__dict__, "arch": "lstm", "seed": s})) for s in (0, 1)]
    serial = run_tasks(tiny_bench, tasks, tiny())
    parallel = run_tasks(tiny_bench, tasks, tiny(jobs=2))
    assert [d.rec["seed"] for d in parallel] == [0, 1]  # the order given, not finish order
    for a, b in zip(serial, parallel, strict=True):
        assert a.rec["rmse"] == b.rec["rmse"]
        assert a.rec["per_trial_rmse"] == b.rec["per_trial_rmse"]
    assert serial[0].rec["rmse"] != serial[1].rec["rmse"]


def test_served_backbone_is_compared_with_table1_on_the_same_trials(tiny_bench: Path,
                                                                    tmp_path: Path) -> None:
    from training.tables.served_backbone import markdown, run

    t1 = reproduce("1", tiny_bench, tmp_path, tiny(archs=("lstm",)))
    doc = run(tiny_bench, tmp_path / "table1.json", seeds=2, jobs=1, minutes=0.05,
              stage="joint")
    film = doc["film"]
    assert film["n_seeds"] == 2
    assert len(film["per_trial_rmse_mean"]) == len(t1["rows"]["lstm"]["per_trial_rmse_mean"])
    assert film["rmse"]["mean"] > 0
    assert 0 < doc["p"] <= 1
    assert doc["lstm"]["rmse"] == t1["rows"]["lstm"]["rmse"]
    warm = run(tiny_bench, tmp_path / "table1.json", seeds=1, jobs=1, minutes=0.05, warm=True,
               stage="joint")
    assert warm["warm_start"]
    assert warm["film"]["runs"][0]["lstm_rmse_same_seed"] > 0
    assert "Warm start" in markdown(warm, "x")
    split = run(tiny_bench, tmp_path / "table1.json", seeds=1, jobs=1, minutes=0.05, warm=True,
                lstm_minutes=0.02, stage="joint")
    assert split["film"]["runs"][0]["lstm_minutes"] == 0.02
    assert "0.02 CPU minutes" in markdown(split, "x")
    md = markdown(doc, "x")
    assert "Simulated data" in md
    assert ("**yes**" in md or "**no**" in md)
    graft = run(tiny_bench, tmp_path / "table1.json", seeds=1, jobs=1, minutes=0.05,
                stage="graft")
    # the served model under z₀ is its LSTM; a jointly trained one's z₀ is not the identity
    assert graft["film"]["runs"][0]["max_abs_vs_backbone_adc"] < 1e-3
    assert doc["film"]["runs"][0]["max_abs_vs_backbone_adc"] > 1e-3
    assert "**Graft:**" in markdown(graft, "x")


def test_served_backbone_scores_saved_checkpoints(tiny_bench: Path, tmp_path: Path) -> None:
    from training.data import load_splits
    from training.film_train import film_recipe, pretrain_film, save_film_checkpoint
    from training.tables.served_backbone import run

    reproduce("1", tiny_bench, tmp_path, tiny(archs=("lstm",)))
    splits = load_splits(tiny_bench)
    cfg = film_recipe(T=30, labels_per_window=20, windows_per_epoch=128, max_epochs=1,
                      init_from="graft")
    model, hist = pretrain_film(splits, cfg)
    save_film_checkpoint(tmp_path / "film_seed0.pt", model, splits, cfg, {"history": hist})
    doc = run(tiny_bench, tmp_path / "table1.json", seeds=1, jobs=1, minutes=None,
              checkpoints=str(tmp_path / "film_seed{seed}.pt"))
    assert doc["stage"] == "graft"  # read from the checkpoint's recipe
    assert doc["film"]["runs"][0]["epochs"] == 1
