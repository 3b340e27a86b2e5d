"""Score each module's outcomes against the listed survivors and write docs/results/mutation.md."""

from __future__ import annotations

from dataclasses import dataclass, field

from tests.mutation.plan import Listed, Module
from tests.mutation.runner import Outcome

#: The score each module must reach (of the mutants that are not equivalent).
TARGET = 0.90


@dataclass
class Score:
    """One module's tally: which mutants were detected, equivalent, known or new survivors."""

    module: Module
    outcomes: list[Outcome]
    listed: dict[str, Listed]
    detected: list[Outcome] = field(default_factory=list)
    equivalent: list[tuple[Outcome, Listed]] = field(default_factory=list)
    known: list[tuple[Outcome, Listed]] = field(default_factory=list)
    new: list[Outcome] = field(default_factory=list)
    stale: list[tuple[Outcome, Listed]] = field(default_factory=list)
    unchecked: list[Outcome] = field(default_factory=list)

    def __post_init__(self) -> None:
        for o in self.outcomes:
            entry = self.listed.get(o.name)
            if o.detected:
                self.detected.append(o)
            elif o.status in ("not checked", "skipped", "check was interrupted by user"):
                self.unchecked.append(o)
            elif entry is None:
                self.new.append(o)
            elif entry.line != o.mutated_line:
                # The code under the entry changed: the reason read for it may no longer hold.
                self.stale.append((o, entry))
            elif entry.kind == "equivalent":
                self.equivalent.append((o, entry))
            else:
                self.known.append((o, entry))

    def orphans(self) -> list[Listed]:
        """Return listed entries of this module that name no mutant of this run (full runs)."""
        names = {o.name for o in self.outcomes}
        return [e for n, e in sorted(self.listed.items())
                if self.module.owns(n) and n not in names]

    @property
    def scored(self) -> int:
        """Return the mutants that count: all checked ones but the equivalent."""
        return len(self.outcomes) - len(self.unchecked) - len(self.equivalent)

    @property
    def score(self) -> float:
        """Return the share of counted mutants that some test detected."""
        return len(self.detected) / self.scored if self.scored else 1.0

    @property
    def surviving(self) -> list[Outcome]:
        """Return every survivor that counts against the score."""
        return [o for o, _ in self.known] + [o for o, _ in self.stale] + self.new


def suggestion(o: Outcome, module: Module) -> str:
    """Return an entry for tests/mutation/survivors/<module>.toml, to fill in once read."""
    line = o.mutated_line.replace("\\", "\\\\").replace('"', '\\"')
    return (f'[[mutant]]  # survivors/{module.name}.toml: {o.status}\n'
            f'name = "{o.name}"\nline = "{line}"\n'
            f'kind = "equivalent"  # or "survivor"\nreason = ""\n')


def markdown(scores: list[Score], *, command: str, header: str) -> str:
    """Render the per-module table, the equivalent mutants with reasons, and every survivor."""
    rows = ["| module | mutants | detected | equivalent | surviving | score | ≥ 90 % |",
            "|---|---:|---:|---:|---:|---:|:-:|"]
    for s in scores:
        ok = "yes" if s.score >= TARGET else "**no**"
        rows.append(f"| {s.module.title} | {len(s.outcomes) - len(s.unchecked)} | "
                    f"{len(s.detected)} | {len(s.equivalent)} | {len(s.surviving)} | "
                    f"{100 * s.score:.1f} % | {ok} |")
    parts = [header, "", f"Command: `{command}`", "", *rows, "",
             "*detected* counts mutants a test failed on (killed), that ran past mutmut's time "
             "limit, or that the type checker caught; a crash of the forked test process "
             "(segfault, suspicious) is rerun once and, if it persists, counts as surviving. "
             "The score is detected ÷ (mutants − equivalent).", ""]
    for s in scores:
        orphans = s.orphans()
        if not (s.equivalent or s.surviving or orphans):
            continue
        parts += [f"## {s.module.title}", ""]
        if orphans:
            parts += ["Listed in survivors/ but no longer a mutant (the code moved: read again):",
                      ""]
            parts += [f"- `{e.name}` — `{e.line}`" for e in orphans]
            parts.append("")
        if s.equivalent:
            parts += ["Equivalent (no test can tell them from the original):", ""]
            parts += [f"- `{o.name}` — `{e.line}` — {e.reason}" for o, e in s.equivalent]
            parts.append("")
        if s.surviving:
            parts += ["Surviving (a behaviour change no test catches yet):", ""]
            for o in s.surviving:
                entry = s.listed.get(o.name)
                why = f" — {entry.reason}" if entry and entry.kind == "survivor" else ""
                stale = " (listed, but its line changed: read it again)" if any(
                    o is x for x, _ in s.stale) else ""
                parts.append(f"- `{o.name}` — `{o.mutated_line}`{why}{stale}")
            parts.append("")
    return "\n".join(parts)
