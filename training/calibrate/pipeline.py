"""`tipforce calibrate`: from a few real swab recordings to a better estimator, measured.

1. Split the recordings: K support trials (a seeded draw), the rest held out. Only the
   support trials are used below; the held-out ones only score.
2. Calibrate the simulator on the support trials (``physics.discrepancy.calibrate``:
   physical parameters, then missing effects, each held against a nominal twin).
3. Simulate a benchmark of the recordings' regime with the calibrated simulator, under the
   same protocol as the served backbone's benchmark (``--protocol``, ``--bench-seed``).
4. Retrain: a FiLM LSTM on the calibrated benchmark (the served recipe, a fixed number of
   epochs, so that no row depends on how busy the machine was); and re-adapt: z + readout
   of the served backbone on the calibrated trials.
5. Score on the held-out real trials (docs/calibrate.md has the table):
   ``nominal_z0``, ``nominal_adapted`` (the served backbone, then the gated adaptation on
   the K real trials: what the service serves), ``calibrated_z0`` (the recipe on the
   calibrated benchmark, at z₀), ``calibrated_adapted`` (… then the gated adaptation on
   the same K real trials), ``real_only`` (the recipe on the K real trials alone); the
   cheap re-adaptation route, the served backbone's z + readout fitted on simulated trials:
   ``nominal_sim_z`` (the nominal simulator's trials of the regime), ``calibrated_z_z0``
   (the calibrated ones) and ``calibrated_z_adapted`` (the calibrated ones and the K real
   trials); and with ``nominal_mix`` the ablation ``nominal_sim_z0``/``nominal_sim_adapted``
   (the recipe on the nominal simulator's trials of the regime), so that what calibration
   itself buys is measured beside what any simulation of the regime buys.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from physics.trial import Trial
from training.calibrate.config import CalibrateConfig, Calibration, CalibrationError

Say = Callable[[str], None]
__all__ = ["CalibrateConfig", "Calibration", "CalibrationError", "read_recordings", "run",
           "simulate_benchmark", "split_support"]


def read_recordings(folder: Path) -> list[Trial]:
    """Read every trial file of a folder (CSV with sidecars, or Parquet), sorted by name."""
    from signals.trial import read_trial

    if not folder.is_dir():
        raise CalibrationError(f"{folder}: no such folder of recordings")
    files = sorted(p for p in folder.iterdir() if p.suffix in (".csv", ".parquet"))
    if not files:
        raise CalibrationError(f"{folder}: no .csv or .parquet trial files")
    trials = []
    for p in files:
        t = read_trial(p)
        t.meta.setdefault("trial_id", p.stem)
        trials.append(t)
    return trials


def split_support(trials: list[Trial], k: int, seed: int) -> tuple[list[Trial], list[Trial]]:
    """Draw k support trials (seeded); the rest are held out."""
    regimes = {(t.surface, t.tool) for t in trials}
    if len(regimes) != 1:
        raise CalibrationError(f"calibrate takes the recordings of one regime; got "
                               f"{sorted(' × '.join(r) for r in regimes)}")
    unlabelled = [str(t.meta["trial_id"]) for t in trials
                  if "fsr" not in t.frame.columns or not t.frame["fsr"].notna().any()]
    if unlabelled:
        raise CalibrationError(f"recordings without an FSR label: {unlabelled[:5]}")
    if k < 2:
        raise CalibrationError(f"--k must be at least 2 (the gate cross-validates); got {k}")
    if len(trials) < k + 1:
        raise CalibrationError(f"calibrate needs k={k} support trials and at least one "
                               f"held out; got {len(trials)} recordings")
    order = np.random.default_rng(seed).permutation(len(trials))
    return [trials[i] for i in sorted(order[:k])], [trials[i] for i in sorted(order[k:])]


def simulate_benchmark(cfg: CalibrateConfig, root: Path, regime: tuple[str, str],
                       overrides: dict[str, float], effects: dict[str, bool]) -> list[Trial]:
    """Write the calibrated simulator's train/val trials of the regime; return them."""
    from physics.benchmark import regime_jobs, write_jobs
    from physics.dataset import Dataset
    from physics.simulate import simulator_version

    jobs = regime_jobs(*regime, (("train", cfg.train_trials), ("val", cfg.val_trials)),
                       seed=cfg.bench_seed, fmt="parquet", overrides=overrides,
                       effects=effects, protocol=cfg.protocol)
    write_jobs(root, jobs, info={"simulator": simulator_version(), "seed": cfg.bench_seed,
                                 "calibrated": {"set": overrides, "effects": effects}},
               progress=True)
    ds = Dataset(root)
    return ds.load(ds.select())


def run(cfg: CalibrateConfig, say: Say = print) -> Calibration:
    """Run the whole calibration and write ``report.json`` and ``report.md`` under cfg.out."""
    from physics.discrepancy.calibrate import calibrate_simulator
    from runtime.onnx_runtime import Runtime
    from training.calibrate import estimators as est
    from training.calibrate.report import write_report

    clock: dict[str, float] = {}
    t_all = time.perf_counter()
    trials = read_recordings(cfg.real_dir)
    support, test = split_support(trials, cfg.k, cfg.seed)
    regime = (support[0].surface, support[0].tool)
    say(f"{len(trials)} recordings of {' × '.join(regime)}: {len(support)} support, "
        f"{len(test)} held out")
    served = Runtime(cfg.model)
    cfg.out.mkdir(parents=True, exist_ok=True)

    t = time.perf_counter()
    simcal = calibrate_simulator(support, protocol=cfg.protocol, bench_seed=cfg.bench_seed,
                                 twin=cfg.twin, say=say)
    clock["calibrate_simulator"] = time.perf_counter() - t
    say(f"calibrated simulator: set {simcal.overrides or '{}'}, effects "
        f"{simcal.switches or '{}'}; named {[e['effect'] for e in simcal.effects] or 'none'}")

    t = time.perf_counter()
    bench = simulate_benchmark(cfg, cfg.out / "benchmark", regime, simcal.overrides,
                               simcal.switches)
    clock["simulate_benchmark"] = time.perf_counter() - t
    sim_train = [b for b in bench if b.meta.get("split") == "train"]
    sim_val = [b for b in bench if b.meta.get("split") == "val"]

    rows: list[est.Scored] = []
    t = time.perf_counter()
    rows.append(est.score("nominal_z0", served, est.z0(served), test, started=t))
    t = time.perf_counter()
    rows.append(est.score("nominal_adapted", served,
                          est.gated(served, support, "served backbone"), test, started=t))
    say("re-adapting the served backbone's z on nominal and on calibrated trials…")
    t = t_readapt = time.perf_counter()
    nominal_sim = simulate_benchmark(cfg, cfg.out / "nominal_benchmark", regime, {}, {})
    rows.append(est.score("nominal_sim_z", served, est.fitted_on(
        served, [b for b in nominal_sim if b.meta.get("split") == "train"], what="nominal"),
        test, started=t))
    t = time.perf_counter()
    rows.append(est.score("calibrated_z_z0", served, est.fitted_on(served, sim_train), test,
                          started=t))
    t = time.perf_counter()
    rows.append(est.score("calibrated_z_adapted", served,
                          est.fitted_on(served, sim_train, support), test, started=t))
    clock["readapt"] = time.perf_counter() - t_readapt
    nominal_train = [b for b in nominal_sim if b.meta.get("split") == "train"]

    training: dict[str, Any] = {}

    def backbone(name: str, train: list[Trial], val: list[Trial], what: str) -> None:
        say(f"training the FiLM LSTM on {what} ({cfg.epochs} epochs)…")
        t = time.perf_counter()
        fit = est.train_backbone(train, val, cfg.out / f"{name}_backbone", epochs=cfg.epochs,
                                 seed=cfg.seed, window=cfg.window)
        training[name] = fit.info
        clock[f"train_{name}"] = time.perf_counter() - t
        rows.append(est.score(f"{name}_z0", fit.runtime, est.z0(fit.runtime, f"{what}, z₀"),
                              test, started=t))
        t = time.perf_counter()
        rows.append(est.score(f"{name}_adapted", fit.runtime,
                              est.gated(fit.runtime, support, what), test, started=t))

    backbone("calibrated", sim_train, sim_val, "the calibrated benchmark")
    if cfg.nominal_mix:  # the ablation: the same recipe on the nominal simulator's trials
        backbone("nominal_sim", nominal_train,
                 [b for b in nominal_sim if b.meta.get("split") == "val"],
                 "the nominal benchmark of the regime (calibrated_* without the calibration)")
    if cfg.real_only:
        say(f"training the FiLM LSTM on the {len(support)} real support trials alone…")
        t = time.perf_counter()
        real = est.train_backbone(support[:-1], support[-1:], cfg.out / "real_only_backbone",
                                  epochs=cfg.epochs, seed=cfg.seed, window=cfg.window,
                                  names=("support", "support_val"))
        training["real_only"] = real.info
        clock["train_real_only"] = time.perf_counter() - t
        rows.append(est.score("real_only", real.runtime, est.z0(
            real.runtime, f"trained on {len(support) - 1} real support trials "
            "(1 for early stopping), z₀"), test, started=t))
    clock["total"] = time.perf_counter() - t_all
    result = Calibration(config=cfg, simulator=simcal, rows=rows,
                         support=[str(s.meta["trial_id"]) for s in support],
                         test=[str(s.meta["trial_id"]) for s in test], seconds=clock,
                         training=training)
    write_report(result, test)
    return result

