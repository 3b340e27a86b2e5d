"""The layers of docs/architecture.md hold: import-linter's contracts (pyproject.toml) are kept,
and no two modules import each other, directly or round a longer circle."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import grimp
import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("app", "client", "registry", "robotio", "runtime", "training", "physics", "signals")


def module_cycles(graph: grimp.ImportGraph, modules: list[str]) -> list[list[str]]:
    """Return the groups of modules that import one another round a circle (size > 1)."""
    index = {m: i for i, m in enumerate(modules)}
    rows, cols = [], []
    for m in modules:
        for dep in graph.find_modules_directly_imported_by(m):
            if dep in index:
                rows.append(index[m])
                cols.append(index[dep])
    n = len(modules)
    adj = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    count, labels = connected_components(adj, directed=True, connection="strong")
    groups = [[modules[i] for i in np.flatnonzero(labels == c)] for c in range(count)]
    return sorted(sorted(g) for g in groups if len(g) > 1)


def _leaf_modules(graph: grimp.ImportGraph) -> list[str]:
    # A package's __init__ re-exporting its children is not a circle between modules.
    packages = {m.rsplit(".", 1)[0] for m in graph.modules if "." in m}
    return sorted(m for m in graph.modules
                  if m.split(".")[0] in PACKAGES and m not in packages)


def test_no_module_imports_round_a_circle() -> None:
    # Imports under `if TYPE_CHECKING:` count too: a circle of annotations is still two
    # modules that each need the other to be read.
    graph = grimp.build_graph(*PACKAGES, exclude_type_checking_imports=False)
    assert module_cycles(graph, _leaf_modules(graph)) == []


def test_the_cycle_check_finds_a_planted_circle(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    pkg = tmp_path / "circ"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from circ import b\n")
    (pkg / "b.py").write_text("from circ import c\n")
    (pkg / "c.py").write_text("import circ.a\n")
    (pkg / "d.py").write_text("from circ import a\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    graph = grimp.build_graph("circ")
    mods = sorted(m for m in graph.modules if m != "circ")
    assert module_cycles(graph, mods) == [["circ.a", "circ.b", "circ.c"]]


def test_import_contracts_are_kept() -> None:
    exe = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")
    out = subprocess.run([exe, "--config", str(ROOT / "pyproject.toml")], cwd=ROOT,
                         capture_output=True, text=True, timeout=300, check=False)
    assert out.returncode == 0, out.stdout[-4000:]
