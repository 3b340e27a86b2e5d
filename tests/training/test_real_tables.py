"""Tables I and IV on recorded data of any schema: the linear baseline's lags, ablation sets by
channel group, and a tiny end-to-end run of both tables on a synthetic non-swab dataset."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from robotio.mistool import mis_tool_schema
from signals.dataset import entry_for, file_digest, write_manifest
from signals.schema import Channel, SignalSchema
from signals.trial import Trial, write_trial
from training.data import Normalisation, Splits, TrialData
from training.tables.real_table1 import (
    RealTable1Config,
    ablation_sets,
    lagged,
    linear_baseline,
    run_real_table1,
)
from training.tables.real_table4 import RealTable4Config, run_real_table4
from training.trainer import TrainConfig

RATE = 50.0
N = 300
SCHEMA = SignalSchema(
    name="bench-rig",
    channels=(Channel("cmd", "1", "drive"), Channel("rate", "rad/s", "motion"),
              Channel("aux", "A", "sense")),
    label=Channel("force", "N"),
    sample_rate_hz=RATE,
    context_labels=("robot", "peg"),
    description="a synthetic rig for the tests",
)
BASE = {"robot": "ur5", "peg": "p1"}
#: Label gain per regime: the shift a context must absorb.
REGIMES: dict[tuple[str, str], float] = {("ur5", "p1"): 1.0, ("ur5", "p2"): 1.6,
                                         ("kuka", "p1"): 0.6}


def rig_trial(seed: int, gain: float, ctx: dict[str, str], grid: dict[str, int]) -> Trial:
    """Return a trial whose force is a first-order lag of cmd, scaled by the regime's gain."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) / RATE
    f = rng.uniform(0.2, 1.0, size=2)
    cmd = np.sin(2 * np.pi * f[0] * t + rng.uniform(0, 6)) + 0.5 * np.sin(2 * np.pi * f[1] * t)
    rate = np.gradient(cmd) * RATE
    aux = 0.1 * rng.normal(size=N)
    lag = np.zeros(N)
    for i in range(1, N):
        lag[i] = lag[i - 1] + (cmd[i] - lag[i - 1]) / 5.0
    force = gain * 10.0 * lag + 0.05 * rng.normal(size=N)
    frame = pd.DataFrame({"t": t, "cmd": cmd, "rate": rate, "aux": aux, "force": force})
    return Trial(frame, {"signal_schema": SCHEMA.to_dict(), "context": ctx, "grid": grid,
                         "seed": seed})


def write_rig_dataset(root: Path) -> Path:
    """6 train + 2 val of the base regime; 6 support trials of each other regime."""
    entries = []
    seed = 0
    for (robot, peg), gain in REGIMES.items():
        ctx = {"robot": robot, "peg": peg}
        splits = (["train"] * 6 + ["val"] * 2) if ctx == BASE else ["support"] * 6
        for k, split in enumerate(splits):
            rel = f"{robot}__{peg}/trial_{seed:04d}.parquet"
            trial = rig_trial(seed, gain, ctx, {"speed": k % 2, "load": k // 2})
            path = write_trial(trial, root / rel)
            entries.append(entry_for(file=rel, context=ctx, split=split, seed=seed,
                                     sha256=file_digest(path), schema=SCHEMA))
            seed += 1
    write_manifest(root, entries, {"kind": "recorded"}, schema=SCHEMA)
    return root


# -- the linear baseline --------------------------------------------------------------------

def test_lagged_exact() -> None:
    x = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0]])
    np.testing.assert_array_equal(lagged(x, 2), [
        [1, 10, 1, 10, 1],  # x_0, then x_{-1} edge-padded as x_0, then the constant
        [2, 20, 1, 10, 1],
        [3, 30, 2, 20, 1],
    ])
    np.testing.assert_array_equal(lagged(x[:, :1], 1), [[1, 1], [2, 1], [3, 1]])
    np.testing.assert_array_equal(lagged(x[:, :1], 3), [[1, 1, 1, 1], [2, 1, 1, 1],
                                                        [3, 2, 1, 1]])


def linear_trial(name: str, rng: np.random.Generator, n: int = 120) -> TrialData:
    x = rng.normal(size=(n, 2)).astype(np.float32)
    prev = np.concatenate([x[:1], x[:-1]])
    y = (0.5 * x[:, 0] - 2.0 * prev[:, 1] + 0.3 * prev[:, 0] + 0.25).astype(np.float32)
    return TrialData(name, x, y, y * 4.0 + 10.0)


def test_linear_baseline_recovers_an_exact_linear_relation() -> None:
    rng = np.random.default_rng(0)
    norm = Normalisation(np.zeros(2, np.float32), np.ones(2, np.float32), 10.0, 4.0)
    schema = SignalSchema("lin", (Channel("a", "V"), Channel("b", "V")), Channel("y", "N"),
                          20.0, ("robot",))
    splits = Splits(train=[linear_trial(f"tr{i}", rng) for i in range(3)],
                    val=[linear_trial(f"va{i}", rng) for i in range(2)], norm=norm,
                    features=["a", "b"], digest="", schema=schema)
    rec, preds = linear_baseline(splits, lags=2, ridge=1e-12)
    assert rec["lags"] == 2
    assert rec["history_s"] == pytest.approx(0.1)
    assert rec["params"] == 5
    assert rec["rmse"] < 1e-4
    assert rec["r2"] == pytest.approx(1.0, abs=1e-8)
    assert len(rec["per_trial_rmse"]) == 2
    assert [p.name for p in preds] == ["va0", "va1"]
    np.testing.assert_allclose(preds[0].p_adc, splits.val[0].y_adc, atol=1e-4)
    one, _ = linear_baseline(splits, lags=1, ridge=1e-12)  # without the lag: cannot fit it
    assert one["rmse"] > 1.0


def test_ablation_sets_of_the_mis_tool_schema() -> None:
    splits = Splits([], [], Normalisation(np.zeros(5, np.float32), np.ones(5, np.float32),
                                          0.0, 1.0), [], "", schema=mis_tool_schema())
    assert ablation_sets(splits) == [
        ("without velocity", ("velocity",)), ("without torque", ("torque",)),
        ("without current", ("current",)),
        ("velocity only", ("torque", "current")), ("torque only", ("velocity", "current")),
        ("current only", ("velocity", "torque")),
    ]


def test_ablation_sets_of_two_groups_have_no_only_rows() -> None:
    schema = SignalSchema("two", (Channel("a", "V", "g"), Channel("b", "V", "h")),
                          Channel("y", "N"), 20.0, ("robot",))
    splits = Splits([], [], Normalisation(np.zeros(2, np.float32), np.ones(2, np.float32),
                                          0.0, 1.0), [], "", schema=schema)
    assert ablation_sets(splits) == [("without g", ("g",)), ("without h", ("h",))]


# -- end to end -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def rig_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_rig_dataset(tmp_path_factory.mktemp("rig"))


def finite(values: list[Any]) -> bool:
    return all(isinstance(v, float | int) and math.isfinite(v) for v in values)


def test_run_real_table1_end_to_end(rig_data: Path, tmp_path: Path) -> None:
    cfg = RealTable1Config(seeds=1, archs=("lstm", "mlp"), lags=(1, 3), latency_reps=2,
                           train=TrainConfig(T=20, labels_per_window=20, max_epochs=1,
                                             windows_per_epoch=64))
    out = tmp_path / "t1"
    doc = run_real_table1(rig_data, out, cfg, command="tipforce reproduce --table 1")
    for name in ("table1.json", "table1.md", "val_trial.png"):
        assert (out / name).stat().st_size > 0, name
    disk = json.loads((out / "table1.json").read_text())
    assert set(disk) == {
        "kind", "schema", "context", "unit", "n_train", "n_val", "rows", "ranking", "linear",
        "ablations", "wilcoxon", "published", "training_seconds_total", "table", "command",
        "data", "data_digest", "config", "wall_seconds"}
    assert disk["kind"] == "real"
    assert disk["schema"] == SCHEMA.to_dict()
    assert disk["context"] == BASE
    assert (disk["unit"], disk["n_train"], disk["n_val"]) == ("N", 6, 2)
    assert disk["published"] is None
    assert set(disk["rows"]) == {"lstm", "mlp"}
    assert sorted(disk["ranking"]) == ["lstm", "mlp"]
    assert [lin["lags"] for lin in disk["linear"]] == [1, 3]
    assert [a["config"] for a in disk["ablations"]] == [
        "without drive", "without motion", "without sense", "drive only", "motion only",
        "sense only"]
    assert disk["ablations"][0]["channels"] == ["rate", "aux"]
    assert disk["ablations"][3]["channels"] == ["cmd"]
    rmses = [r["rmse"]["mean"] for r in disk["rows"].values()]
    rmses += [lin["rmse"] for lin in disk["linear"]]
    rmses += [a["rmse"]["mean"] for a in disk["ablations"]]
    rmses += [v for r in disk["rows"].values() for v in r["per_trial_rmse_mean"]]
    assert finite(rmses)
    assert doc["data_digest"] == disk["data_digest"]
    md = (out / "table1.md").read_text()
    assert md.startswith("# Table I on real recordings")
    assert "Real recordings" in md
    assert "Base condition: robot = ur5, peg = p1 — 6 training trials, 2 held-out" in md
    assert "Linear least squares, 3 lag(s)" in md


def test_run_real_table4_end_to_end(rig_data: Path, tmp_path: Path) -> None:
    from training.film_train import film_recipe

    cfg = RealTable4Config(seeds=(0,), ks=(1, 2), k=2, draws=1, window=20, max_rows=400,
                           finetune_epochs=1, finetune_windows=16,
                           pretrain=film_recipe(T=20, labels_per_window=20, max_epochs=1,
                                                windows_per_epoch=64))
    out, work = tmp_path / "t4", tmp_path / "work"
    doc = run_real_table4(rig_data, out, cfg, command="tipforce reproduce --table 4",
                          work=work)
    for name in ("table4.json", "table4.md", "conditions.png", "k_sweep.png"):
        assert (out / name).stat().st_size > 0, name
    assert (work / "film_seed0.pt").exists()
    assert (work / "artifacts_seed0" / "artifacts.json").exists()
    disk = json.loads((out / "table4.json").read_text())
    assert set(disk) == {"table", "kind", "command", "data", "data_digest", "schema", "config",
                         "seeds", "wall_seconds"}
    assert (disk["table"], disk["kind"]) == ("4", "real")
    assert disk["schema"] == SCHEMA.to_dict()
    (seed,) = disk["seeds"]
    assert set(seed) == {"seed", "pretrain_seconds", "pretrain", "base", "conditions",
                         "retained"}
    assert seed["retained"] == {"bit_identical": True}
    assert doc["seeds"][0]["retained"]["bit_identical"] is True
    assert seed["base"]["n_trials"] == 2
    assert set(seed["conditions"]) == {"robot=kuka,peg=p1", "robot=ur5,peg=p2"}
    rmses = [seed["base"]["rmse"]]
    for row in seed["conditions"].values():
        assert row["n_trials"] == 6
        assert len(row["test"]) == 3  # ⌈0.4 · 6⌉
        assert set(row["by_k"]) == {"1", "2"}
        assert set(row) >= {"context", "ceiling", "zero_shot", "by_k", "finetune"}
        rmses += [row["zero_shot"], row["ceiling"]["rmse"], row["finetune"]["rmse"],
                  row["finetune"]["base_rmse_after"]]
        for k, draws in row["by_k"].items():
            (draw,) = draws
            assert len(draw["support"]) == int(k)
            assert not set(draw["support"]) & set(row["test"])
            rmses += [draw[m] for m in ("zero_shot", "affine", "z", "z+readout", "served")]
    assert finite(rmses)
    md = (out / "table4.md").read_text()
    assert md.startswith("# Table IV on real recordings")
    assert "Real recordings" in md
    assert "bit-identical" in md
