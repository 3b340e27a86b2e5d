"""The mutation score counts what it says: equivalents out, stale and unread survivors in."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.mutation.plan import Listed, Module, load_listed, load_modules
from tests.mutation.report import Score, markdown
from tests.mutation.runner import Outcome, sample

MODULE = Module(name="keys", title="API keys", sources=("registry/keys/service.py",),
                tests=("tests/registry/test_keys.py",))
DIFF = ("--- a\n+++ b\n@@ -1 +1 @@\n-    return sorted(set(out))\n"
        "+    return sorted(set(out), key=None)")


def outcome(n: int, status: str) -> Outcome:
    return Outcome(name=f"registry.keys.service.x_f__mutmut_{n}", status=status,
                   diff="" if status == "killed" else DIFF)


def listed(n: int, kind: str = "equivalent", line: str = "return sorted(set(out), key=None)"
           ) -> dict[str, Listed]:
    name = f"registry.keys.service.x_f__mutmut_{n}"
    why = "sorted() of str: key=None is the default"
    return {name: Listed(name=name, line=line, kind=kind, reason=why)}


def test_equivalents_leave_the_score_and_unread_survivors_count_against_it() -> None:
    outcomes = [outcome(i, "killed") for i in range(1, 9)] + [outcome(9, "survived"),
                                                               outcome(10, "survived")]
    s = Score(module=MODULE, outcomes=outcomes, listed=listed(9))
    assert [o.name[-1:] for o, _ in s.equivalent] == ["9"]
    assert [o.name for o in s.new] == ["registry.keys.service.x_f__mutmut_10"]
    assert s.scored == 9
    assert s.score == pytest.approx(8 / 9)


def test_a_known_survivor_counts_against_the_score_but_is_not_news() -> None:
    s = Score(module=MODULE, outcomes=[outcome(1, "killed"), outcome(2, "survived")],
              listed=listed(2, kind="survivor"))
    assert s.new == []
    assert len(s.known) == 1
    assert s.score == pytest.approx(0.5)


def test_an_entry_whose_line_changed_is_stale_and_counts() -> None:
    s = Score(module=MODULE, outcomes=[outcome(1, "killed"), outcome(2, "survived")],
              listed=listed(2, line="return sorted(out)"))
    assert len(s.stale) == 1
    assert s.equivalent == []
    assert s.score == pytest.approx(0.5)
    assert "its line changed" in markdown([s], command="c", header="h")


def test_timeouts_are_detected_and_uncovered_mutants_survive() -> None:
    s = Score(module=MODULE, outcomes=[outcome(1, "timeout"), outcome(2, "no tests"),
                                       outcome(3, "not checked")], listed={})
    assert [o.status for o in s.detected] == ["timeout"]
    assert [o.status for o in s.new] == ["no tests"]
    assert [o.status for o in s.unchecked] == ["not checked"]
    assert s.score == pytest.approx(0.5)


def test_an_entry_naming_no_mutant_of_a_full_run_is_an_orphan() -> None:
    gone = listed(7)
    s = Score(module=MODULE, outcomes=[outcome(1, "killed")],
              listed={**gone, "physics.other.x_g__mutmut_1": next(iter(gone.values()))})
    assert [e.name for e in s.orphans()] == ["registry.keys.service.x_f__mutmut_7"]
    assert "no longer a mutant" in markdown([s], command="c", header="h")


def test_a_crashed_test_process_is_not_a_kill() -> None:
    s = Score(module=MODULE, outcomes=[outcome(1, "killed"), outcome(2, "segfault"),
                                       outcome(3, "suspicious")], listed={})
    assert [o.status for o in s.detected] == ["killed"]
    assert [o.status for o in s.new] == ["segfault", "suspicious"]
    assert s.score == pytest.approx(1 / 3)


def test_the_mutated_line_is_the_first_added_line_or_the_deleted_one() -> None:
    assert outcome(1, "survived").mutated_line == "return sorted(set(out), key=None)"
    deleting = Outcome(name="m", status="survived",
                       diff="--- a\n+++ b\n@@ -1,2 +1 @@\n x = 1\n-    session.flush()")
    assert deleting.mutated_line == "deleted: session.flush()"


def test_a_sample_is_the_same_for_the_same_seed_and_differs_for_another() -> None:
    names = [f"m{i}" for i in range(100)]
    assert sample(names, 10, "abc") == sample(list(reversed(names)), 10, "abc")
    assert sample(names, 10, "abc") != sample(names, 10, "abd")
    assert sample(names, 500, "abc") == sorted(names)


def test_a_survivor_listed_twice_or_without_a_reason_is_refused(tmp_path: Path) -> None:
    entry = '[[mutant]]\nname = "a.x_f__mutmut_1"\nline = "x"\nreason = "r"\n'
    (tmp_path / "a.toml").write_text(entry)
    (tmp_path / "b.toml").write_text(entry)
    with pytest.raises(ValueError, match="listed twice"):
        load_listed(tmp_path)
    (tmp_path / "b.toml").write_text(entry.replace("a.x", "b.x").replace('"r"', '""'))
    with pytest.raises(ValueError, match="no reason"):
        load_listed(tmp_path)


def test_every_module_names_sources_that_exist_and_owns_its_mutants() -> None:
    root = Path(__file__).resolve().parents[2]
    for m in load_modules().values():
        assert all((root / s).is_file() for s in m.sources), m.name
        assert m.present_tests(root), f"{m.name}: none of its tests exist"
    assert MODULE.owns("registry.keys.service.x_f__mutmut_1")
    assert not MODULE.owns("registry.keys.service_extra.x_f__mutmut_1")
