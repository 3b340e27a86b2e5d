"""What the mutation suite runs (modules.toml) and the survivors it knows of (survivors/*.toml)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


@dataclass(frozen=True)
class Module:
    """One module of the suite: the files mutated and the tests that may kill their mutants."""

    name: str
    title: str
    sources: tuple[str, ...]
    tests: tuple[str, ...]

    def present_tests(self, root: Path = ROOT) -> list[str]:
        """Return the listed test paths that exist (a module's new test file may not yet)."""
        return [t for t in self.tests if (root / t.split("::")[0]).exists()]

    def owns(self, mutant: str) -> bool:
        """Say whether a mutmut mutant name (`pkg.mod.x_func__mutmut_3`) lies in this module."""
        return any(mutant.startswith(dotted(source) + ".") for source in self.sources)


#: A listed survivor is either equivalent (no test can tell it apart: left out of the score)
#: or a known survivor not yet killed (counted against the score, but not news to CI).
KINDS = ("equivalent", "survivor")


@dataclass(frozen=True)
class Listed:
    """A surviving mutant someone has read: the line it writes, its kind, and why."""

    name: str
    line: str
    kind: str
    reason: str


def dotted(source: str) -> str:
    """Return the dotted path mutmut names mutants by (`a/b.py` → `a.b`)."""
    return source.removesuffix(".py").replace("/", ".")


def load_modules(path: Path = HERE / "modules.toml") -> dict[str, Module]:
    """Read the suite's modules, in file order."""
    raw = tomllib.loads(path.read_text())
    return {
        name: Module(name=name, title=entry["title"], sources=tuple(entry["sources"]),
                     tests=tuple(entry["tests"]))
        for name, entry in raw.items()
    }


def load_listed(folder: Path = HERE / "survivors") -> dict[str, Listed]:
    """Read the listed survivors (one file a module) by name; a name listed twice is an error."""
    out: dict[str, Listed] = {}
    for path in sorted(folder.glob("*.toml")):
        _read_listed(path, out)
    return out


def _read_listed(path: Path, out: dict[str, Listed]) -> None:
    for entry in tomllib.loads(path.read_text()).get("mutant", []):
        name = entry["name"]
        if name in out:
            raise ValueError(f"{path}: mutant {name} is listed twice")
        if not entry.get("reason", "").strip():
            raise ValueError(f"{path}: mutant {name} has no reason")
        kind = entry.get("kind", "equivalent")
        if kind not in KINDS:
            raise ValueError(f"{path}: mutant {name} has kind {kind!r}; expected one of {KINDS}")
        out[name] = Listed(name=name, line=entry["line"].strip(), kind=kind,
                           reason=entry["reason"].strip())
