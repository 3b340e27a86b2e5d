"""The app talks to the registry through its service API: ``registry.services`` (and errors).

``registry.services.Registry`` owns the transactions; its module re-exports the entities,
constants and configuration the app needs. ``PENDING`` lists app files allowed to reach
registry modules directly while they are being moved; it is empty now and may only shrink,
so a new direct import fails here.
"""

from __future__ import annotations

import ast
from pathlib import Path

APP = Path(__file__).resolve().parents[2] / "app"
API = {"registry.services", "registry.errors", "registry.plugins"}
PENDING: dict[str, set[str]] = {}


def registry_imports(path: Path) -> set[str]:
    """Return the registry modules a file imports (at module level or inside functions)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "registry":
                found |= {f"registry.{a.name}" for a in node.names}
            elif node.module.startswith("registry."):
                found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "registry"}
    return found


def test_app_imports_only_the_registry_service_api() -> None:
    outside = {}
    for path in sorted(APP.rglob("*.py")):
        rel = path.relative_to(APP).as_posix()
        extra = registry_imports(path) - API - PENDING.get(rel, set())
        if extra:
            outside[rel] = sorted(extra)
    assert outside == {}, ("import these from registry.services (add a Registry method or a "
                           f"re-export there): {outside}")


def test_the_check_sees_direct_imports(tmp_path: Path) -> None:
    sample = tmp_path / "sample.py"
    sample.write_text("from registry.db import Database\nfrom registry import migrate\n"
                      "def f():\n    import registry.models.service\n"
                      "from registry.services import Registry\n")
    assert registry_imports(sample) - API == {"registry.db", "registry.migrate",
                                              "registry.models.service"}


def test_no_route_or_serving_module_opens_a_transaction() -> None:
    # Sessions belong to the service layer: routes and the serving code call Registry methods.
    offenders = []
    for folder in ("routes", "serving", "dashboard"):
        for path in sorted((APP / folder).rglob("*.py")):
            rel = path.relative_to(APP).as_posix()
            if rel in PENDING:
                continue
            text = path.read_text()
            if any(s in text for s in (".write()", ".read()", "WriteSession", "ReadSession")):
                offenders.append(rel)
    assert offenders == []
