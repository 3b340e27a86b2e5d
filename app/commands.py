"""`tipforce serve|worker|demo`: the service's commands (heavy imports inside the bodies)."""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

if TYPE_CHECKING:
    from app.settings import Settings

HOST_OPTION = typer.Option("127.0.0.1", "--host", help="Interface to listen on.")
PORT_OPTION = typer.Option(8000, "--port", help="TCP port.")
#: The one Settings of `serve --workers N`, as JSON, for the processes uvicorn spawns.
SETTINGS_ENV = "TIPFORCE_SERVE_SETTINGS_JSON"
GRPC_PORT_OPTION = typer.Option(8001, "--grpc-port", min=0, max=65535,
                                help="OIP gRPC port (0: no gRPC).")


def serve(
    host: str = HOST_OPTION,
    port: int = PORT_OPTION,
    migrate: bool = typer.Option(True, "--migrate/--no-migrate",
                                 help="Upgrade the database schema before serving."),
    log_level: str = typer.Option("info", "--log-level", help="uvicorn log level."),
    grpc_port: int = GRPC_PORT_OPTION,
    workers: int = typer.Option(1, "--workers", min=1, max=64,
                                help="Server processes on the one port; each batches its "
                                     "own streams (/metrics and the dashboard cover all)."),
) -> None:
    """Serve the HTTP API and OIP gRPC (settings from TIPFORCE_* environment variables)."""
    import uvicorn

    from app.background import server_options
    from app.main import create_app
    from app.settings import Settings

    # The command's flags are fields of the one Settings (the rest from TIPFORCE_*).
    settings = Settings(grpc_port=grpc_port, grpc_host=host)
    if migrate:
        _upgrade(settings.database_url)
    typer.echo(f"tipforce serving on http://{host}:{port} (docs at /docs, data in "
               f"{settings.data_dir}, jobs {settings.jobs})"
               + (f", OIP gRPC on {host}:{grpc_port}" if grpc_port else ""))
    # The options the demo and the benchmarks serve with too (app.background).
    if workers == 1:
        uvicorn.run(create_app(settings), host=host, port=port, **server_options(log_level))
        return
    with _multiprocess_environment(settings):
        uvicorn.run("app.commands:worker_app", factory=True, workers=workers, host=host,
                    port=port, **server_options(log_level))


_JOBS_LOCK: Any = None  # the open lock file of the process that runs in-process jobs


def worker_app() -> Any:
    """Build the app of one `serve --workers N` process (uvicorn's factory).

    Only the first process to take the data directory's jobs lock runs the in-process
    job executor: its start-up requeues jobs left running, which another process's
    running job must never see.
    """
    import fcntl
    import os

    from app.main import create_app
    from app.settings import Settings

    global _JOBS_LOCK
    settings = Settings.model_validate_json(os.environ[SETTINGS_ENV])
    lock = (Path(settings.data_dir) / ".serve-jobs.lock").open("a")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        _JOBS_LOCK = lock
    except OSError:
        lock.close()
    return create_app(settings, start_jobs=_JOBS_LOCK is not None)


@contextmanager
def _multiprocess_environment(settings: Settings) -> Iterator[None]:
    """Fresh shared directories for one multi-process start, removed after it.

    PROMETHEUS_MULTIPROC_DIR: prometheus_client's multiprocess mode (each process writes
    its metrics to files there; /metrics adds them up). TIPFORCE_STREAM_SHARED_DIR: the
    processes' live boards (app/streaming/shared.py). The worker processes inherit both,
    and the parent's one ``Settings`` as JSON (SETTINGS_ENV): a spawned process has no
    other channel, and so every process serves with the settings the command built.
    """
    import os
    import shutil
    import tempfile

    dirs = {"PROMETHEUS_MULTIPROC_DIR": tempfile.mkdtemp(prefix="tipforce-metrics-"),
            "TIPFORCE_STREAM_SHARED_DIR": tempfile.mkdtemp(prefix="tipforce-live-")}
    os.environ.update(dirs)
    shared = settings.stream.model_copy(update={"shared_dir": Path(dirs[
        "TIPFORCE_STREAM_SHARED_DIR"])})
    os.environ[SETTINGS_ENV] = settings.model_copy(update={"stream": shared}).model_dump_json()
    try:
        yield
    finally:
        os.environ.pop(SETTINGS_ENV, None)
        for name, path in dirs.items():
            os.environ.pop(name, None)
            shutil.rmtree(path, ignore_errors=True)


def worker(
    concurrency: int = typer.Option(1, "--concurrency", min=1, max=16,
                                    help="Jobs run at once by this worker."),
) -> None:
    """Run adaptation jobs from the procrastinate queue (TIPFORCE_JOBS=procrastinate)."""
    from app.jobs.executor import worker_name
    from app.jobs.queue import QUEUE, WorkerContext, apply_schema, make_app, set_context
    from app.serving.models import ModelCache
    from app.settings import Settings
    from registry.services import Database, LocalArtifactStore, Registry

    settings = Settings()
    if not settings.database_url.startswith("postgresql"):
        typer.secho("`tipforce worker` needs TIPFORCE_DATABASE_URL=postgresql://… (the "
                    "in-process executor of `tipforce serve` handles SQLite)", fg="red",
                    err=True)
        raise typer.Exit(2)
    db = Database.from_url(settings.database_url)
    store = LocalArtifactStore(settings.registry.artifacts_dir)
    set_context(WorkerContext(registry=Registry(db, store), name=worker_name("worker"),
                              models=ModelCache(store, settings.model_cache_dir,
                                                threads=settings.onnx_threads)))
    queue_app = make_app(settings.database_url)
    with queue_app.open():
        if apply_schema(queue_app):
            typer.echo("created procrastinate's tables")
    typer.echo(f"worker taking jobs from queue {QUEUE!r} (concurrency {concurrency})")
    queue_app.run_worker(queues=[QUEUE], concurrency=concurrency, install_signal_handlers=True)


def demo(
    host: str = HOST_OPTION,
    port: int = PORT_OPTION,
    data_dir: Path | None = typer.Option(None, "--data-dir",
                                         help="Where to keep everything (default: "
                                              "TIPFORCE_DATA_DIR or the user data dir)."),
    epochs: int = typer.Option(100, "--epochs", min=1,
                               help="At most this many epochs (the budget usually ends it)."),
    minutes: float = typer.Option(3.0, "--minutes", "--train-minutes", min=0.1,
                                  help="Training budget of the backbone (wall clock)."),
    serve_after: bool = typer.Option(True, "--serve/--no-serve",
                                     help="Keep serving after the setup (Ctrl-C stops)."),
    json_path: Path | None = typer.Option(None, "--json", dir_okay=False,
                                          help="Also write the per-regime table as JSON."),
    grpc_port: int = GRPC_PORT_OPTION,
) -> None:
    """Simulate, train, export, register, adapt the eight shifted regimes, then serve."""
    from app.background import port_in_use
    from app.demo import DemoConfig, run_demo

    # Checked before minutes of set-up, not found when the server starts at the end.
    for option, number in (("--port", port), ("--grpc-port", grpc_port)):
        if number and port_in_use(host, number):
            raise typer.BadParameter(
                f"port {number} on {host} is in use (another tipforce serve or demo?); "
                f"stop it or pass another {option}", param_hint=option)
    run_demo(DemoConfig(host=host, port=port, data_dir=data_dir, minutes=minutes,
                        max_epochs=epochs, serve=serve_after, json_path=json_path,
                        grpc_port=grpc_port))


def _upgrade(url: str) -> None:
    from registry.services import upgrade_database

    upgrade_database(url)


def register(app: typer.Typer) -> None:
    """Add the service's commands to the root `tipforce` app."""
    app.command("serve")(serve)
    app.command("worker")(worker)
    app.command("demo")(demo)
    # The streaming issue's commands (`tipforce stream ...`) live beside the streaming code.
    try:
        streaming_cli = importlib.import_module("app.streaming.cli")
    except ModuleNotFoundError as exc:
        if exc.name != "app.streaming.cli" and exc.name != "app.streaming":
            raise
        return
    streaming_cli.register(app)
