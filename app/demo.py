"""`tipforce demo`: the main job, from nothing to a serving context bank in a few minutes.

Simulate the nine-regime benchmark (full baseline split: 56 training + 14 validation
trials; 5 support + held-out test trials per shifted regime), train the LSTM on the
baseline regime with the shared window recipe within a time budget (``--minutes``) and
graft FiLM on it as the identity at z₀ (``TrainConfig.init_from``), export it to ONNX,
register it, start the server, adapt the eight shifted regimes *through the HTTP API*
from their five support trials (each job's validation gate decides whether its context is
used), score z₀ against what is then served for each regime on the held-out test trials
(over HTTP too), print one table, then keep serving. Every figure it prints is measured
on **simulated** data.

The report (the table, the verdict and its JSON) is in ``app.demo_report``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from app.demo_report import RegimeRow, summary, table, write_json

__all__ = ["ALIAS", "MODEL", "DemoConfig", "RegimeRow", "adapt_and_score", "benchmark_dir",
           "calibration_coeffs", "register", "run_demo", "score_regime", "simulate", "summary",
           "table", "train_and_export", "write_json"]

log = logging.getLogger(__name__)
MODEL = "tipforce-lstm"
ALIAS = "production"


@dataclass
class DemoConfig:
    """Sizes and places of the demo (set-up within about 5 minutes on 2 cores)."""

    host: str = "127.0.0.1"
    port: int = 8000
    data_dir: Path | None = None
    minutes: float = 3.0  # the backbone's training budget (wall clock)
    serve: bool = True
    seed: int = 0
    train_trials: int = 56  # the benchmark's full baseline split
    val_trials: int = 14
    support_trials: int = 5
    test_trials: int = 14
    window: int = 150  # samples (0.5 s at 300 Hz) per inference window
    eval_stride: int = 40  # one test window every this many samples
    mode: str = "auto"  # the gate picks z or z + readout per regime
    max_epochs: int = 100  # the budget, not the epoch count, ends training
    json_path: Path | None = None  # also write the table as JSON
    grpc_port: int = 0  # OIP gRPC beside HTTP on host (`tipforce demo --grpc-port`); 0: off



def benchmark_dir(cfg: DemoConfig, work: Path) -> Path:
    """Return where this configuration's benchmark lives (one folder per size and seed)."""
    from physics.benchmark import DEFAULT_PROTOCOL

    return work / (f"benchmark-{DEFAULT_PROTOCOL}-{cfg.train_trials}-{cfg.val_trials}-"
                   f"{cfg.support_trials}-{cfg.test_trials}-s{cfg.seed}")


def simulate(cfg: DemoConfig, root: Path, console: Console) -> Path:
    """Write the nine-regime benchmark (reused when already there)."""
    from physics.benchmark import benchmark_jobs, calibrations, write_jobs
    from physics.simulate import simulator_version

    if (root / "manifest.json").exists():
        console.print(f"[dim]reusing the simulated benchmark in {root}[/dim]")
        return root
    jobs = benchmark_jobs(seed=cfg.seed,
                          baseline_splits=(("train", cfg.train_trials), ("val", cfg.val_trials)),
                          shifted_splits=(("support", cfg.support_trials),
                                          ("test", cfg.test_trials)))
    regimes = sorted({(j.surface, j.tool) for j in jobs})
    write_jobs(root, jobs, info={"simulator": simulator_version(), "seed": cfg.seed,
                                 "demo": True,
                                 "calibration": calibrations(regimes, seed=cfg.seed)},
               progress=True)
    return root


def train_and_export(cfg: DemoConfig, bench: Path, out: Path, console: Console
                     ) -> tuple[Any, float]:
    """Train the FiLM LSTM within the budget, export it; return splits, val RMSE [ADC]."""
    try:
        from training.data import load_splits
        from training.export import export_artifacts
        from training.film_train import film_recipe, pretrain_film, val_mse
    except ModuleNotFoundError as exc:
        raise SystemExit(f"the demo trains a model and needs the train extra ({exc.name} is "
                         "missing): pip install -e '.[train]'") from exc
    splits = load_splits(bench)
    with console.status(f"training the FiLM LSTM on {len(splits.train)} baseline trials "
                        f"(window recipe, ≤ {cfg.minutes:g} min)…"):
        model, history = pretrain_film(splits, film_recipe(
            max_epochs=cfg.max_epochs, max_minutes=cfg.minutes, seed=cfg.seed, threads=2,
            budget_clock="wall"))
        val_rmse = float(np.sqrt(val_mse(model, splits.val)) * splits.norm.y_std)
    best = min(history, key=lambda h: h["val_mse"])
    console.print(f"trained {len(history)} epochs in {history[-1]['seconds']:.0f} s; "
                  f"validation RMSE {val_rmse:.1f} ADC on {len(splits.val)} held-out trials "
                  f"(early stopping on an inner split: {best['val_rmse_adc']:.1f}; simulated)")
    with console.status("exporting the ONNX artifact set…"):
        export_artifacts(model, splits.norm, out, window=cfg.window,
                         feature_names=list(splits.features),
                         source={"arch": "lstm_film", "data_digest": splits.digest})
    return splits, val_rmse


def calibration_coeffs(bench: Path, seed: int) -> tuple[float, ...]:
    """Return the baseline's ADC → N polynomial: the manifest's, or fitted for an older one."""
    from physics.benchmark import calibrations
    from physics.dataset import Dataset
    from physics.trial import BASELINE, regime_name

    name = regime_name(*BASELINE)
    cal = Dataset(bench).doc.get("calibration", {}).get(name)
    if cal is None:  # a benchmark reused from before manifests carried the calibration
        cal = calibrations([BASELINE], seed=seed)[name]
    return tuple(float(c) for c in cal["coeffs"])


def register(settings: Any, export_dir: Path, splits: Any, bench: Path,
             seed: int, metrics: dict[str, float] | None = None) -> tuple[str, str]:
    """Migrate the bank, register the export as the next version, alias it; return ref, key."""
    from registry.services import (
        Bundle,
        Database,
        LocalArtifactStore,
        Registry,
        upgrade_database,
    )

    upgrade_database(settings.database_url)
    db = Database.from_url(settings.database_url)
    registry = Registry(db, LocalArtifactStore(settings.registry.artifacts_dir))
    try:
        # The same registration as `tipforce models register` and the upload route.
        # Contexts fitted on fresh windows: the demo scores held-out trials on the window route.
        version = registry.register_version(
            name=MODEL, bundle=Bundle.from_dir(export_dir), created_by="tipforce demo",
            alias=ALIAS, alias_note="demo", metadata={
                "data_digest": splits.digest, "fsr_coeffs": calibration_coeffs(bench, seed),
                "description": "tipforce demo backbone (simulated data)",
                "metrics": metrics or {},
                "extra": {"encoding": "window", "demo": True}})
        _, token = registry.create_api_key(name="demo admin", scopes=["admin"],
                                           created_by="tipforce demo")
    finally:
        db.dispose()
    return version.ref, token


def _windows(frame_x: np.ndarray, T: int, stride: int) -> tuple[np.ndarray, np.ndarray]:
    ends = np.arange(T, len(frame_x) + 1, stride)
    return np.stack([frame_x[e - T:e] for e in ends]), ends - 1


def _rmse(errors: list[np.ndarray]) -> float:
    return float(np.sqrt(np.mean(np.concatenate(errors) ** 2)))


def score_regime(cfg: DemoConfig, bench: Path, client: Any, surface: str, tool: str,
                 contextual: bool) -> tuple[float, float]:
    """Return the held-out test RMSE [ADC] of z₀ and of what is served for the regime.

    ``contextual``: whether the regime's job was accepted (kept for the callers; the
    served figure is the server's answer either way).
    """
    from physics.dataset import Dataset

    ds = Dataset(bench)
    errs_base, errs_served = [], []
    for trial in ds.load(ds.select(surface=surface, tool=tool, split="test")):
        x, ends = _windows(trial.features(), cfg.window, cfg.eval_stride)
        y = trial.label()[ends]
        base = client.infer(MODEL, x, version=ALIAS).adc - y
        errs_base.append(base)
        # What the server answers for the regime: its context, or z₀ when the gate
        # rejected the job (the answer's baseline_reason says "rejected").
        served = client.infer(MODEL, x, version=ALIAS, surface=surface, tool=tool)
        errs_served.append(served.adc - y)
    return _rmse(errs_base), _rmse(errs_served)


def adapt_and_score(cfg: DemoConfig, bench: Path, client: Any, ref: str,
                    console: Console) -> list[RegimeRow]:
    """Adapt every shifted regime through the API; score z₀ vs what is served on test trials."""
    from rich.progress import Progress

    from physics.dataset import Dataset
    from physics.trial import BASELINE, SURFACES, TOOLS

    ds = Dataset(bench)
    regimes = [(s, t) for s in SURFACES for t in TOOLS if (s, t) != BASELINE]
    rows = []
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task("adapting the eight shifted regimes", total=len(regimes))
        for surface, tool in regimes:
            support = ds.select(surface=surface, tool=tool, split="support")
            job = client.adapt([bench / e.file for e in support], model=ref, surface=surface,
                               tool=tool, mode=cfg.mode, timeout_s=300)
            accepted = job.get("decision") == "accepted"
            z0, served = score_regime(cfg, bench, client, surface, tool, accepted)
            val = job.get("validation") or {}
            mode = str(job.get("fit_mode") or cfg.mode)
            rows.append(RegimeRow(surface=surface, tool=tool,
                                  decision="accepted" if accepted else "rejected",
                                  test_rmse_z0=z0, test_rmse_adapted=served, mode=mode,
                                  cv_z0=val.get("z0"), cv_fit=val.get(mode)))
            bar.update(task, advance=1, description=f"adapted {surface}×{tool}")
    return rows



def run_demo(cfg: DemoConfig) -> list[RegimeRow]:
    """Run the whole demo; keep serving at the end when ``cfg.serve``; return the table."""
    from app.background import running, wait_forever
    from app.main import create_app
    from app.settings import Settings
    from client.http import Client

    console = Console()
    start = time.perf_counter()
    # One line per poll of a job (or per job's decision: the table shows them) would bury
    # the progress bars.
    for noisy in ("httpx", "runtime.adapt", "app.jobs.flows", "registry.contexts.service"):
        logging.getLogger(noisy).setLevel(logging.WARNING)
    if cfg.data_dir:
        settings = Settings(data_dir=cfg.data_dir, grpc_port=cfg.grpc_port, grpc_host=cfg.host)
    else:
        settings = Settings(grpc_port=cfg.grpc_port, grpc_host=cfg.host)
    work = settings.data_dir / "demo"
    console.rule("tipforce demo (simulated data)")
    console.print(f"data directory {settings.data_dir}")
    t0 = time.perf_counter()
    bench = simulate(cfg, benchmark_dir(cfg, work), console)
    t_sim = time.perf_counter() - t0
    export_dir = work / f"export-{int(time.time())}"
    t0 = time.perf_counter()
    splits, val_rmse = train_and_export(cfg, bench, export_dir, console)
    t_train = time.perf_counter() - t0
    ref, token = register(settings, export_dir, splits, bench, cfg.seed,
                          metrics={"val_rmse_adc": val_rmse})
    console.print(f"registered {ref} as {MODEL}@{ALIAS}")
    app = create_app(settings)
    with running(app, host=cfg.host, port=cfg.port) as url, \
            Client(url, api_key=token, timeout=120) as client:
        t0 = time.perf_counter()
        rows = adapt_and_score(cfg, bench, client, f"{MODEL}@{ALIAS}", console)
        t_adapt = time.perf_counter() - t0
        console.print(table(rows))
        console.print(summary(rows))
        if cfg.json_path is not None:
            write_json(rows, cfg.json_path)
            console.print(f"table written to {cfg.json_path}")
        console.print(f"set-up took {time.perf_counter() - start:.0f} s (simulation "
                      f"{t_sim:.0f} s, training and export {t_train:.0f} s, adaptation and "
                      f"scoring {t_adapt:.0f} s)")
        console.rule("serving")
        console.print(f"URL        {url}   (OpenAPI docs: {url}/docs)")
        if settings.grpc_port:
            console.print(f"gRPC       {settings.grpc_host}:{settings.grpc_port}   (OIP)")
        console.print(f"dashboard  {url}/dashboard")
        console.print(f"API key    {token}   (admin; shown once)")
        console.print(f"try        curl {url}/v2/models/{MODEL}")
        if cfg.serve:
            console.print("Ctrl-C stops the server.")
            wait_forever()
    return rows
