"""Context labels of a signal schema: checked in label order, values named when refused, keys."""

from __future__ import annotations

import pytest

from signals.schema import SchemaError, format_key, parse_key
from tests.signals.builders import RIG


def test_context_in_schema_label_order() -> None:
    ctx = RIG.context({"peg": "p1", "robot": "ur5"})
    assert ctx == {"robot": "ur5", "peg": "p1"}
    assert list(ctx) == ["robot", "peg"]
    assert RIG.context({"peg": 7, "robot": "ur5"}) == {"robot": "ur5", "peg": "7"}


def test_context_missing_label() -> None:
    with pytest.raises(SchemaError) as err:
        RIG.context({"robot": "ur5"}, what="trial 3")
    assert str(err.value) == ("trial 3: missing label(s) ['peg']; schema 'rig' names a regime "
                              "by ['robot', 'peg']")
    assert (err.value.field, err.value.missing, err.value.extra) == ("peg", ["peg"], [])


def test_context_undeclared_label() -> None:
    with pytest.raises(SchemaError) as err:
        RIG.context({"robot": "ur5", "peg": "p1", "surface": "wood"})
    assert str(err.value) == ("context: undeclared label(s) ['surface']; schema 'rig' names a "
                              "regime by ['robot', 'peg']")
    assert (err.value.field, err.value.missing, err.value.extra) == ("surface", [], ["surface"])


def test_context_missing_and_undeclared() -> None:
    with pytest.raises(SchemaError) as err:
        RIG.context({"robot": "ur5", "tool": "x"})
    assert str(err.value).startswith("context: missing label(s) ['peg']; undeclared label(s) "
                                     "['tool']; ")
    assert (err.value.field, err.value.missing, err.value.extra) == ("peg", ["peg"], ["tool"])


@pytest.mark.parametrize("value", ["a b", "", "x" * 65, "-a", "a,b", "a=b", "é"])
def test_context_invalid_value(value: str) -> None:
    with pytest.raises(SchemaError) as err:
        RIG.context({"robot": value, "peg": "p1"})
    assert str(err.value) == (f"invalid value {value!r} for context label 'robot': use 1-64 "
                              "letters, digits, '_', '.', '+' or '-', starting with a letter "
                              "or digit")
    assert err.value.field == "robot"


@pytest.mark.parametrize("value", [True, False, 1.5, None, ["a"]])
def test_context_value_not_a_string(value: object) -> None:
    with pytest.raises(SchemaError) as err:
        RIG.context({"robot": "ur5", "peg": value})
    assert str(err.value) == f"context label 'peg' must be a string, got {value!r}"
    assert err.value.field == "peg"


def test_context_value_edge_accepted() -> None:
    value = "x" * 64
    assert RIG.context({"robot": value, "peg": "Pitch_2.5+-"})["robot"] == value


def test_context_key_and_regime_name() -> None:
    labels = {"peg": "p1", "robot": "ur5"}
    assert RIG.context_key(labels) == "robot=ur5,peg=p1"
    assert RIG.regime_name(labels) == "ur5__p1"


def test_format_and_parse_key_round_trip() -> None:
    ctx = RIG.context({"robot": "Tool_4", "peg": "Pitch_2"})
    key = format_key(ctx)
    assert key == "robot=Tool_4,peg=Pitch_2"
    back = parse_key(key)
    assert back == ctx
    assert list(back) == ["robot", "peg"]
    assert RIG.context_key(back) == key
    assert parse_key("") == {}
    assert format_key({}) == ""


def test_parse_key_refuses_a_part_without_equals() -> None:
    with pytest.raises(SchemaError, match=r"^context key part 'peg' is not label=value$"):
        parse_key("robot=ur5,peg")
