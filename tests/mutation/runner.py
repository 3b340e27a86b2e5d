"""Run mutmut on one module of the suite in a copy of the tree, and read back each mutant's fate.

mutmut does the mutating, the test selection (the tests that executed each mutated function)
and the running; this file only keeps one working copy per module (so mutmut's own cache
makes a rerun after a new test cheap), chooses a sample, and reads mutmut's result files.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from mutmut.stats import status_by_exit_code

from tests.mutation.plan import ROOT, Module, dotted

#: Everything the tests import, copied beside the mutated files inside mutmut's `mutants/`.
ALSO_COPY = ("app", "bench", "client", "physics", "registry", "robotio", "runtime", "signals",
             "training", "migrations", "alembic.ini")
#: Counted as detected: a test failed, or the mutant hung past mutmut's time limit. A crash
#: of the forked test process ("segfault": SIGSEGV/SIGKILL; "suspicious": any other signal,
#: e.g. SIGABRT) is not: gRPC's threads crash forks whatever the mutant does, so such a
#: verdict says nothing. It is run once more, and counts against the score if it persists.
DETECTED = {"killed", "timeout", "caught by type check"}
CRASHED = {"segfault", "suspicious"}
#: Ignored binaries that the tree needs but git does not hold (the compiled stream lane).
COMPILED = ("app/streaming/*.so",)


@dataclass(frozen=True)
class Outcome:
    """One mutant's fate: mutmut's status and, for a survivor, its diff."""

    name: str
    status: str
    diff: str = ""

    @property
    def detected(self) -> bool:
        """Say whether some test noticed the mutant."""
        return self.status in DETECTED

    @property
    def mutated_line(self) -> str:
        """Return what the mutant wrote: its first added line, stripped, or for a mutant
        that only deletes, ``deleted: <the first deleted line>``."""
        lines = self.diff.splitlines()
        for line in lines:
            if line.startswith("+") and not line.startswith("+++"):
                return line[1:].strip()
        for line in lines:
            if line.startswith("-") and not line.startswith("---"):
                return "deleted: " + line[1:].strip()
        return ""


def workdir(module: Module) -> Path:
    """Return this module's working copy (kept between runs so mutmut's cache is reused).

    Under ``$TIPFORCE_MUTATION_DIR`` when set (CI gives a fresh folder: no cached verdicts).
    """
    root = os.environ.get("TIPFORCE_MUTATION_DIR")
    base = Path(root) if root else Path(tempfile.gettempdir()) / "tipforce-mutation"
    return base / module.name


def _tree_files() -> list[str]:
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT, check=True, capture_output=True, text=True,
    ).stdout.split("\n")
    compiled = [str(p.relative_to(ROOT)) for pattern in COMPILED for p in ROOT.glob(pattern)]
    return [f for f in listed + compiled if f and (ROOT / f).is_file()]


def sync_tree(module: Module) -> Path:
    """Copy the working tree into the module's working copy, rewriting only changed files."""
    dest = workdir(module)
    wanted = set(_tree_files())
    for rel in sorted(wanted):
        src, dst = ROOT / rel, dest / rel
        if dst.exists() and dst.read_bytes() == src.read_bytes():
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)
    # A test file deleted in the tree must not keep running from the copy.
    if (dest / "tests").exists():
        for stale in (dest / "tests").rglob("*.py"):
            if str(stale.relative_to(dest)) not in wanted:
                stale.unlink()
    _write_config(module, dest)
    return dest


def _write_config(module: Module, dest: Path) -> None:
    config = "\n".join([
        "",
        "[tool.mutmut]",
        f"source_paths = {json.dumps(list(module.sources))}",
        f"also_copy = {json.dumps(list(ALSO_COPY))}",
        f"pytest_add_cli_args_test_selection = {json.dumps(module.present_tests())}",
        'pytest_add_cli_args = ["-p", "no:cacheprovider"]',
        "",
    ])
    (dest / "pyproject.toml").write_text((ROOT / "pyproject.toml").read_text() + config)


def _mutmut(dest: Path, *args: str, quiet: bool = False) -> subprocess.CompletedProcess[str]:
    # `mutmut run`, not `python -m mutmut`: mutmut forks and must stay the __main__ it expects.
    exe = Path(sys.executable).with_name("mutmut")
    return subprocess.run([str(exe), *args], cwd=dest, text=True,
                          capture_output=quiet, check=False)


def mutant_names(module: Module, dest: Path) -> list[str]:
    """List every mutant mutmut makes of the module's sources (without running any)."""
    # In a child process in the working copy: mutmut reads its configuration from the
    # current folder's pyproject.toml at import, and the tree's own has no [tool.mutmut].
    code = (
        "import json, sys\n"
        "from mutmut.mutation.file_mutation import mutate_file_contents\n"
        "out = []\n"
        "for src in sys.argv[1:]:\n"
        "    names = mutate_file_contents(src, open(src).read()).mutant_names\n"
        "    mod = src.removesuffix('.py').replace('/', '.')\n"
        "    out += [f'{mod}.{n}' for n in names]\n"
        "print(json.dumps(out))\n"
    )
    done = subprocess.run([sys.executable, "-W", "ignore", "-c", code, *module.sources],
                          cwd=dest, check=True, capture_output=True, text=True)
    names: list[str] = json.loads(done.stdout.strip().splitlines()[-1])
    return names


def sample(names: list[str], size: int, seed: str) -> list[str]:
    """Choose `size` mutants, the same ones for the same seed (CI seeds with the commit)."""
    if size >= len(names):
        return sorted(names)
    return sorted(random.Random(seed).sample(sorted(names), size))


def run_module(module: Module, *, jobs: int, names: list[str] | None = None,
               fresh: bool = False) -> list[Outcome]:
    """Run mutmut on the module (or only on `names`) and return each mutant's outcome."""
    if fresh:
        shutil.rmtree(workdir(module), ignore_errors=True)
    dest = sync_tree(module)
    if not module.present_tests(dest):
        raise SystemExit(f"module {module.name}: none of its tests exist: {list(module.tests)}")
    _run_mutmut(module, dest, jobs, names or [])
    outcomes = read_outcomes(module, dest, names)
    again = [o.name for o in outcomes if o.status in CRASHED]
    if again:
        _run_mutmut(module, dest, jobs, again)
        redone = {o.name: o for o in read_outcomes(module, dest, again)}
        outcomes = [redone.get(o.name, o) for o in outcomes]
    return outcomes


def _run_mutmut(module: Module, dest: Path, jobs: int, names: list[str]) -> None:
    done = _mutmut(dest, "run", "--max-children", str(jobs), *names)
    if done.returncode != 0:
        raise SystemExit(f"module {module.name}: mutmut run failed (exit {done.returncode}); "
                         f"its output is above, its working copy is {dest}")


def read_outcomes(module: Module, dest: Path, names: list[str] | None = None) -> list[Outcome]:
    """Read mutmut's verdicts for the module from its `.meta` files; fetch survivors' diffs."""
    wanted = set(names) if names else None
    out: list[Outcome] = []
    for source in module.sources:
        meta = dest / "mutants" / (source + ".meta")
        if not meta.exists():
            continue
        exit_codes: dict[str, int | None] = json.loads(meta.read_text())["exit_code_by_key"]
        for name, code in sorted(exit_codes.items()):
            if wanted is not None and name not in wanted:
                continue
            status = status_by_exit_code[code]
            diff = "" if status in DETECTED else _diff(dest, name)
            out.append(Outcome(name=name, status=status, diff=diff))
    missing = (wanted or set()) - {o.name for o in out}
    if missing:
        raise SystemExit(f"module {module.name}: mutmut reported nothing for {sorted(missing)}")
    return out


def _diff(dest: Path, name: str) -> str:
    shown = _mutmut(dest, "show", name, quiet=True)
    return "\n".join(line for line in shown.stdout.splitlines() if not line.startswith("# "))


__all__ = ["Outcome", "dotted", "mutant_names", "read_outcomes", "run_module", "sample",
           "sync_tree", "workdir"]
