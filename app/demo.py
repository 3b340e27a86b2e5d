"""`tipforce demo`: the main job, from nothing to a serving context bank in a few minutes.

Simulate a small benchmark, pretrain a FiLM LSTM on the baseline regime for a capped
time, export it to ONNX, register it, start the server, adapt the eight shifted regimes
*through the HTTP API* from their five support trials, score baseline against adapted
contexts on the held-out test trials (over HTTP too), then keep serving. Every figure it
prints is measured on **simulated** data.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

log = logging.getLogger(__name__)
MODEL = "tipforce-lstm"
ALIAS = "production"


@dataclass
class DemoConfig:
    """Sizes and places of the demo (small enough for 2 cores in ≤ 5 minutes)."""

    host: str = "127.0.0.1"
    port: int = 8000
    data_dir: Path | None = None
    train_minutes: float = 3.0
    serve: bool = True
    seed: int = 0
    train_trials: int = 12
    val_trials: int = 3
    support_trials: int = 5
    test_trials: int = 2
    window: int = 150  # samples (0.5 s at 300 Hz) per inference window
    eval_stride: int = 40  # one test window every this many samples
    mode: str = "z"  # adaptation mode of the eight regimes (the paper's: z only)
    epochs: int = 3  # a fixed count keeps the backbone reproducible (minutes only cap it)


def simulate(cfg: DemoConfig, root: Path, console: Console) -> Path:
    """Write the reduced nine-regime benchmark (reused when already there)."""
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


def train_and_export(cfg: DemoConfig, bench: Path, out: Path, console: Console) -> Any:
    """Pretrain the FiLM LSTM (time-capped) and export the ONNX artifact set."""
    try:
        from training.data import load_splits
        from training.export import export_artifacts
        from training.film_train import FiLMTrainConfig, pretrain_film
    except ModuleNotFoundError as exc:
        raise SystemExit(f"the demo trains a model and needs the train extra ({exc.name} is "
                         "missing): pip install -e '.[train]'") from exc
    splits = load_splits(bench)
    with console.status(f"training the FiLM LSTM on {len(splits.train)} baseline trials "
                        f"({cfg.epochs} epochs, ≤ {cfg.train_minutes:g} min)…"):
        model, history = pretrain_film(splits, FiLMTrainConfig(
            max_epochs=cfg.epochs, patience=4, max_minutes=cfg.train_minutes, seed=cfg.seed,
            threads=2, stream_batch=8, seg_len=1500, chunk=300, burn_in=150))
    best = min(history, key=lambda h: h["val_mse"])
    console.print(f"trained {len(history)} epochs; best validation RMSE "
                  f"{best['val_rmse_adc']:.1f} ADC (epoch {int(best['epoch'])}, simulated data)")
    with console.status("exporting the ONNX artifact set…"):
        export_artifacts(model, splits.norm, out, window=cfg.window,
                         feature_names=list(splits.features),
                         source={"arch": "lstm_film", "data_digest": splits.digest})
    return splits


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
             seed: int) -> tuple[str, str]:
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
                "extra": {"encoding": "window", "demo": True}})
        _, token = registry.create_api_key(name="demo admin", scopes=["admin"],
                                           created_by="tipforce demo")
    finally:
        db.dispose()
    return version.ref, token


def _windows(frame_x: np.ndarray, T: int, stride: int) -> tuple[np.ndarray, np.ndarray]:
    ends = np.arange(T, len(frame_x) + 1, stride)
    return np.stack([frame_x[e - T:e] for e in ends]), ends - 1


def adapt_and_score(cfg: DemoConfig, bench: Path, client: Any, ref: str,
                    console: Console) -> list[tuple[str, str, dict[str, Any], float, float]]:
    """Adapt every shifted regime through the API; score baseline vs adapted on test trials."""
    from rich.progress import Progress

    from physics.dataset import Dataset
    from physics.trial import BASELINE, SURFACES, TOOLS

    ds = Dataset(bench)
    regimes = [(s, t) for s in SURFACES for t in TOOLS if (s, t) != BASELINE]
    rows = []
    with Progress(console=console) as bar:
        task = bar.add_task("adapting the eight shifted regimes", total=len(regimes))
        for surface, tool in regimes:
            support = ds.select(surface=surface, tool=tool, split="support")
            job = client.adapt([bench / e.file for e in support], model=ref, surface=surface,
                               tool=tool, mode=cfg.mode, timeout_s=300)
            errs_base, errs_ctx = [], []
            for trial in ds.load(ds.select(surface=surface, tool=tool, split="test")):
                x, ends = _windows(trial.features(), cfg.window, cfg.eval_stride)
                y = trial.label()[ends]
                base = client.infer(MODEL, x, version=ALIAS)
                ctx = client.infer(MODEL, x, version=ALIAS, surface=surface, tool=tool)
                errs_base.append(base.adc - y)
                errs_ctx.append(ctx.adc - y)
            rmse = [float(np.sqrt(np.mean(np.concatenate(e) ** 2))) for e in (errs_base,
                                                                              errs_ctx)]
            rows.append((surface, tool, job, rmse[0], rmse[1]))
            bar.update(task, advance=1, description=f"adapted {surface}×{tool}")
    return rows


def report(rows: list[tuple[str, str, dict[str, Any], float, float]], console: Console) -> None:
    """Print the per-regime table (simulated data)."""
    table = Table(title="Adapted contexts (simulated data; RMSE in ADC counts)")
    for col in ("surface", "tool", "revision", "support before", "support after",
                "test baseline z₀", "test adapted", "job s"):
        table.add_column(col, justify="right" if col not in ("surface", "tool") else "left")
    for surface, tool, job, base, ctx in rows:
        secs = ""
        if job.get("started_at") and job.get("finished_at"):
            from datetime import datetime

            secs = (f"{(datetime.fromisoformat(job['finished_at']) - datetime.fromisoformat(job['started_at'])).total_seconds():.1f}")  # noqa: E501
        table.add_row(surface, tool, str(job["revision"]), f"{job['rmse_before']:.1f}",
                      f"{job['rmse_after']:.1f}", f"{base:.1f}", f"{ctx:.1f}", secs)
    console.print(table)


def run_demo(cfg: DemoConfig) -> None:
    """Run the whole demo; keep serving at the end when ``cfg.serve``."""
    from app.background import running, wait_forever
    from app.main import create_app
    from app.settings import Settings
    from client.http import Client

    console = Console()
    start = time.perf_counter()
    # One line per poll of a job would bury the progress bars.
    logging.getLogger("httpx").setLevel(logging.WARNING)
    settings = Settings(data_dir=cfg.data_dir) if cfg.data_dir else Settings()
    work = settings.data_dir / "demo"
    console.rule("tipforce demo (simulated data)")
    console.print(f"data directory {settings.data_dir}")
    bench = simulate(cfg, work / "benchmark", console)
    export_dir = work / f"export-{int(time.time())}"
    splits = train_and_export(cfg, bench, export_dir, console)
    ref, token = register(settings, export_dir, splits, bench, cfg.seed)
    console.print(f"registered {ref} as {MODEL}@{ALIAS}")
    app = create_app(settings)
    with running(app, host=cfg.host, port=cfg.port) as url, \
            Client(url, api_key=token, timeout=120) as client:
        rows = adapt_and_score(cfg, bench, client, f"{MODEL}@{ALIAS}", console)
        report(rows, console)
        console.print(f"set-up took {time.perf_counter() - start:.0f} s")
        console.rule("serving")
        console.print(f"URL      {url}   (OpenAPI docs: {url}/docs)")
        if settings.grpc_port:
            console.print(f"gRPC     {settings.grpc_host}:{settings.grpc_port}   (OIP)")
        if any(getattr(r, "path", "").startswith("/dashboard") for r in app.routes):
            console.print(f"board    {url}/dashboard")
        console.print(f"API key  {token}   (admin; shown once)")
        console.print(f"try      curl {url}/v2/models/{MODEL}")
        if cfg.serve:
            console.print("Ctrl-C stops the server.")
            wait_forever()
