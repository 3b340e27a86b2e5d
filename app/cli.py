"""The `tipforce` console command.

Each package owns its subcommands: it exposes ``register(app: typer.Typer)`` in its
``cli`` module, and this root only wires them together. Package CLI modules import
heavy dependencies (torch, onnxruntime, SQLAlchemy) inside the command bodies, so
``tipforce --help`` stays fast and the serving image works without torch.
"""

from __future__ import annotations

import importlib
import logging
from typing import TYPE_CHECKING

import typer

from registry.plugins import Lent

if TYPE_CHECKING:
    from registry.services import Adapter

# Packages whose `cli` module contributes subcommands, in help order.
COMMAND_OWNERS = (
    "physics.cli",  # simulate, plot
    "physics.discrepancy.cli",  # diagnose
    "training.cli",  # train, reproduce, export
    "training.calibrate.cli",  # calibrate
    "registry.cli",  # models, contexts, db
    "app.commands",  # serve, demo, worker, keys, stream
    "robotio.cli",  # import rosbag|rtde, robot stream
)

app = typer.Typer(
    name="tipforce",
    help="Tip-force estimation for deformable swab tools: simulate, train, adapt, serve.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain click help, inherited by every subcommand: rich's option tables gave the help
    # text a column of ~25 characters at 80 columns; click's gives it ~50 (and renders
    # faster). tests/test_cli_width.py renders every help page at COLUMNS=80.
    rich_markup_mode=None,
)


def _gated_adapter() -> Adapter:
    from app.jobs.adapter import cli_readapt_adapter

    return cli_readapt_adapter()


@app.callback()
def _root(
    ctx: typer.Context,
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Log at DEBUG level."),
) -> None:
    # `tipforce contexts readapt` and `models alias --readapt` re-adapt with the project's
    # gated adapter (app.jobs.adapter), lent to the registry's commands (registry.plugins).
    ctx.obj = Lent(adapter_factory=_gated_adapter)
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )


def build() -> typer.Typer:
    """Attach every package's subcommands to the root app and return it."""
    for module_name in COMMAND_OWNERS:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            # Only tolerate the owner module itself being absent (a package still being
            # built); a missing third-party dependency inside it is a real error.
            if exc.name is None or not module_name.startswith(exc.name):
                raise
            continue
        module.register(app)
    return app


def main() -> None:
    """Entry point of the `tipforce` console script."""
    build()()
