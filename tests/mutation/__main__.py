"""`python -m tests.mutation run`: the mutation score of the modules that carry the promises.

    python -m tests.mutation run                      # every module and mutant; writes the report
    python -m tests.mutation run -m gate -m keys      # some modules
    python -m tests.mutation run --sample 12 --check  # CI: 12 mutants a module, none may be news
"""

from __future__ import annotations

import datetime as dt
import platform
import subprocess
import time
from importlib.metadata import version
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from tests.mutation.plan import ROOT, load_listed, load_modules
from tests.mutation.report import TARGET, Score, markdown, suggestion
from tests.mutation.runner import mutant_names, run_module, sample, sync_tree

cli = typer.Typer(add_completion=False, no_args_is_help=True)
console = Console(stderr=True)
REPORT = ROOT / "docs" / "results" / "mutation.md"


@cli.callback()
def main() -> None:
    """Plant mutmut's mutants in the core modules and score the tests that catch them."""


@cli.command()
def run(
    module: Annotated[list[str] | None, typer.Option(
        "--module", "-m", help="Names from tests/mutation/modules.toml; default all.")] = None,
    sample_size: Annotated[int, typer.Option(
        "--sample", help="Mutants per module, chosen by --seed; 0 runs all.")] = 0,
    seed: Annotated[str, typer.Option(help="Seed of the sample (CI passes the commit).")] = "0",
    jobs: Annotated[int, typer.Option(help="mutmut's --max-children.")] = 2,
    report: Annotated[Path | None, typer.Option(
        help="Markdown report; default docs/results/mutation.md for a full run.")] = None,
    check: Annotated[bool, typer.Option(
        help="Exit 1 on any unlisted survivor, or (full run) a module under 90 %.")] = False,
    fresh: Annotated[bool, typer.Option(help="Drop mutmut's cached verdicts first.")] = False,
) -> None:
    """Run the suite and print each module's score; list every survivor no one has read."""
    modules = load_modules()
    chosen = module or list(modules)
    unknown = sorted(set(chosen) - set(modules))
    if unknown:
        raise typer.BadParameter(f"unknown module(s) {unknown}; expected some of {list(modules)}",
                                 param_hint="--module")
    listed = load_listed()
    scores: list[Score] = []
    started = time.monotonic()
    for name in chosen:
        m = modules[name]
        names = None
        if sample_size:
            names = sample(mutant_names(m, sync_tree(m)), sample_size, f"{seed}:{name}")
        console.rule(f"{m.title}: {'all mutants' if names is None else f'{len(names)} sampled'}")
        scores.append(Score(module=m, outcomes=run_module(m, jobs=jobs, names=names, fresh=fresh),
                            listed=listed))
    took = time.monotonic() - started

    table = Table("module", "mutants", "detected", "equivalent", "surviving", "score", "new")
    for s in scores:
        table.add_row(s.module.name, str(len(s.outcomes) - len(s.unchecked)), str(len(s.detected)),
                      str(len(s.equivalent)), str(len(s.surviving)), f"{100 * s.score:.1f} %",
                      str(len(s.new) + len(s.stale)))
    console.print(table)
    console.print(f"{took / 60:.1f} min on {jobs} worker(s)")
    orphans = [] if sample_size else [(s, e) for s in scores for e in s.orphans()]
    for s, e in orphans:
        console.print(f"[bold]listed but no longer a mutant[/] ({s.module.name}): {e.name}",
                      highlight=False)
    news = [(s, o) for s in scores for o in s.new + [o for o, _ in s.stale]]
    if news:
        console.print(f"[bold]{len(news)} survivor(s) not in tests/mutation/survivors/[/]: "
                      "kill each with a test, or read it and list it:")
        for s, o in news:
            console.print(o.diff, markup=False, highlight=False, soft_wrap=True)
            console.print(suggestion(o, s.module), markup=False, highlight=False, soft_wrap=True)

    if report is None and not sample_size and module is None:
        report = REPORT
    if report is not None:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True, check=False).stdout.strip()
        header = (f"# Mutation score of the core modules\n\n"
                  f"mutmut {version('mutmut')}, {dt.date.today():%Y-%m-%d}, commit `{commit}` "
                  f"(plus the working tree), {platform.machine()} with {jobs} worker(s): "
                  f"{took / 60:.1f} min. Modules and their tests: `tests/mutation/modules.toml`; "
                  f"read survivors: `tests/mutation/survivors/`.")
        flags = " ".join(f"-m {n}" for n in module or [])
        command = f"python -m tests.mutation run {flags}".strip()
        report.write_text(markdown(scores, command=command, header=header) + "\n")
        console.print(f"wrote {report}")
    if check and (news or orphans
                  or (not sample_size and any(s.score < TARGET for s in scores))):
        raise typer.Exit(1)


if __name__ == "__main__":
    cli()
