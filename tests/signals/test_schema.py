"""SignalSchema: validation names the field at fault, (de)serialisation,
differences between schemas, channel checks, groups and the compatibility digest."""

from __future__ import annotations

import dataclasses
import json
import re
from typing import Any

import pytest

from signals.schema import (
    SCHEMA_FORMAT,
    Channel,
    SchemaError,
    SignalSchema,
)
from tests.signals.builders import RIG

U, V, W = RIG.channels
FORCE = RIG.label


def make(**changes: Any) -> SignalSchema:
    """Return RIG with the given fields replaced (validated again)."""
    return dataclasses.replace(RIG, **changes)


# -- validation -----------------------------------------------------------------------------

@pytest.mark.parametrize("bad", ["1u", "t", "gt_u", "u-v", "", "a" * 65, "u v"])
def test_invalid_channel_name_is_named(bad: str) -> None:
    with pytest.raises(SchemaError, match=r"^invalid channel name " + re.escape(repr(bad))
                       ) as err:
        make(channels=(U, Channel(bad, "V")))
    assert err.value.field == bad


def test_invalid_label_name_is_named() -> None:
    with pytest.raises(SchemaError, match=r"invalid channel name 'gt_force'") as err:
        make(label=Channel("gt_force", "N"))
    assert err.value.field == "gt_force"


def test_longest_channel_name_is_accepted() -> None:
    name = "a" * 64
    assert make(channels=(Channel(name, "V"),)).feature_names == (name,)


def test_duplicate_channel_is_named() -> None:
    with pytest.raises(SchemaError) as err:
        make(channels=(U, V, Channel("u", "A")))
    assert str(err.value) == "schema 'rig': channel(s) ['u'] declared twice"
    assert err.value.field == "u"


def test_label_clashing_with_a_channel_is_named() -> None:
    with pytest.raises(SchemaError) as err:
        make(label=Channel("v", "N"))
    assert str(err.value) == "schema 'rig': channel(s) ['v'] declared twice"
    assert err.value.field == "v"


def test_no_channels_refused() -> None:
    with pytest.raises(SchemaError, match=r"^schema 'rig' declares no input channels$"):
        make(channels=())


@pytest.mark.parametrize("rate", [0.0, -50.0, float("nan")])
def test_rate_must_be_positive(rate: float) -> None:
    with pytest.raises(SchemaError, match=r"^sample rate must be > 0 Hz, got "):
        make(sample_rate_hz=rate)


@pytest.mark.parametrize("label", ["t", "id", "context", "context_id", "strict",
                                   "binary_data_output", "Robot", "1robot", "ro bot",
                                   "a" * 33, ""])
def test_invalid_or_reserved_context_label_is_named(label: str) -> None:
    with pytest.raises(SchemaError, match=r"^invalid context label ") as err:
        make(context_labels=("robot", label))
    assert err.value.field == label
    assert "'binary_data_output', 'context', 'context_id', 'id', 'strict', 't'" in str(err.value)


def test_duplicate_context_label_refused() -> None:
    pattern = r"^schema 'rig': context label\(s\) \['robot'\] declared twice$"
    with pytest.raises(SchemaError, match=pattern) as err:
        make(context_labels=("robot", "robot"))
    assert err.value.field == "robot"


# -- channels -------------------------------------------------------------------------------

def test_columns_units_and_channel_lookup() -> None:
    assert RIG.feature_names == ("u", "v", "w")
    assert RIG.columns == ("t", "u", "v", "w", "force")
    assert RIG.units == {"t": "s", "u": "V", "v": "V", "w": "A", "force": "N"}
    assert RIG.channel("w") == W
    assert RIG.channel("force") == FORCE
    with pytest.raises(SchemaError) as err:
        RIG.channel("zz")
    assert str(err.value) == ("schema 'rig' has no channel 'zz'; its channels: u, v, w "
                              "(label force)")
    assert err.value.field == "zz"


def test_groups_in_declaration_order_without_ungrouped() -> None:
    schema = make(channels=(Channel("a", "V", "g2"), Channel("b", "V"), Channel("c", "V", "g1"),
                            Channel("d", "V", "g2")))
    groups = schema.groups()
    assert groups == {"g2": ("a", "d"), "g1": ("c",)}
    assert list(groups) == ["g2", "g1"]
    assert RIG.groups() == {"drive": ("u", "v"), "sense": ("w",)}


def test_check_channels_exact_passes() -> None:
    RIG.check_channels(["u", "v", "w"])
    RIG.check_channels(iter(("u", "v", "w")))


def test_check_channels_missing_and_extra() -> None:
    with pytest.raises(SchemaError) as err:
        RIG.check_channels(["u", "x", "w"], what="upload")
    assert str(err.value) == ("upload: missing channel(s) ['v']; extra channel(s) ['x']; "
                              "schema 'rig' expects ['u', 'v', 'w']")
    assert (err.value.field, err.value.missing, err.value.extra) == ("v", ["v"], ["x"])
    with pytest.raises(SchemaError) as err:
        RIG.check_channels(["u", "v", "w", "y"])
    assert str(err.value).startswith("the data: extra channel(s) ['y']; ")
    assert (err.value.field, err.value.missing, err.value.extra) == ("y", [], ["y"])


def test_check_channels_order() -> None:
    with pytest.raises(SchemaError) as err:
        RIG.check_channels(["u", "w", "v"])
    assert str(err.value) == ("the data: channel 2 is 'w', expected 'v' (schema 'rig' order: "
                              "['u', 'v', 'w'])")
    assert err.value.field == "w"


# -- contexts and keys ----------------------------------------------------------------------

# -- (de)serialisation ----------------------------------------------------------------------

def test_to_dict_exact() -> None:
    assert RIG.to_dict() == {
        "format": SCHEMA_FORMAT, "name": "rig",
        "channels": [{"name": "u", "unit": "V", "group": "drive"},
                     {"name": "v", "unit": "V", "group": "drive"},
                     {"name": "w", "unit": "A", "group": "sense"}],
        "label": {"name": "force", "unit": "N", "description": "the load cell"},
        "sample_rate_hz": 100.0, "context_labels": ["robot", "peg"],
        "description": "a test rig",
    }


def test_to_dict_from_dict_round_trip() -> None:
    schema = make(extra={"label_per_newton": 2.5})
    doc = json.loads(json.dumps(schema.to_dict()))
    back = SignalSchema.from_dict(doc)
    assert back == schema
    assert back.extra == {"label_per_newton": 2.5}
    assert back.description == "a test rig"
    assert back.to_dict() == schema.to_dict()


def test_from_dict_without_format_defaults() -> None:
    doc = RIG.to_dict()
    del doc["format"]
    assert SignalSchema.from_dict(doc) == RIG


def test_from_dict_bad_documents() -> None:
    with pytest.raises(SchemaError, match=r"^a signal schema is a JSON object, got list$"):
        SignalSchema.from_dict([1, 2])  # type: ignore[arg-type]
    with pytest.raises(SchemaError, match=r"^signal schema format 'other/2', expected "
                                          r"'tipforce.signals/1'$"):
        SignalSchema.from_dict({**RIG.to_dict(), "format": "other/2"})
    doc = RIG.to_dict()
    del doc["label"], doc["sample_rate_hz"]
    with pytest.raises(SchemaError) as err:
        SignalSchema.from_dict(doc)
    assert str(err.value) == "signal schema lacks ['label', 'sample_rate_hz']"
    assert (err.value.field, err.value.missing) == ("label", ["label", "sample_rate_hz"])
    with pytest.raises(SchemaError, match=r"^sample_rate_hz must be a number, got 'fast'$") as e2:
        SignalSchema.from_dict({**RIG.to_dict(), "sample_rate_hz": "fast"})
    assert e2.value.field == "sample_rate_hz"
    with pytest.raises(SchemaError, match=r"^a channel needs a name and a unit, got \{'name': "
                                          r"'u'\}$"):
        SignalSchema.from_dict({**RIG.to_dict(), "channels": [{"name": "u"}]})
    with pytest.raises(SchemaError, match=r"^invalid channel name '9'"):
        SignalSchema.from_dict({**RIG.to_dict(), "channels": [{"name": 9, "unit": "V"}]})


def test_channel_to_dict_leaves_empty_fields_out() -> None:
    assert Channel("a", "V").to_dict() == {"name": "a", "unit": "V"}
    assert Channel.from_dict({"name": "a", "unit": "V"}) == Channel("a", "V", "", "")


# -- differences and digest -----------------------------------------------------------------

def test_same_schema_has_no_differences() -> None:
    assert RIG.differences(make(description="other words", extra={"x": 1})) == []


def test_differences_channels_missing_extra() -> None:
    other = make(channels=(U, Channel("x", "V"), W))
    assert RIG.differences(other) == ["channels: missing ['v'], extra ['x']"]
    shorter = make(channels=(U, V))
    assert RIG.differences(shorter) == ["channels: missing ['w'], extra []"]


def test_differences_channel_order() -> None:
    assert RIG.differences(make(channels=(V, U, W))) == [
        "channel order ['v', 'u', 'w'] instead of ['u', 'v', 'w']"]


def test_differences_unit_label_rate_labels() -> None:
    other = make(channels=(U, Channel("v", "mV", "drive"), W), label=Channel("force", "kN"),
                 sample_rate_hz=50.0, context_labels=("robot",))
    assert RIG.differences(other) == [
        "channel 'v' in 'mV', expected 'V'",
        "label 'force' [kN], expected 'force' [N]",
        "sample rate 50 Hz, expected 100 Hz",
        "context labels ['robot'], expected ['robot', 'peg']",
    ]
    assert RIG.differences(make(label=Channel("tau", "N"))) == [
        "label 'tau' [N], expected 'force' [N]"]


def test_differences_ignore_label_description_and_group() -> None:
    other = make(label=Channel("force", "N", description="else"),
                 channels=(Channel("u", "V", "g"), V, W))
    assert RIG.differences(other) == []


def test_digest_follows_channels_not_description() -> None:
    d = RIG.digest()
    assert len(d) == 64
    assert int(d, 16) >= 0
    assert make(description="reworded", extra={"note": 1}).digest() == d
    assert make(channels=(U, V)).digest() != d
    assert make(channels=(U, Channel("v", "mV", "drive"), W)).digest() != d
    assert make(sample_rate_hz=50.0).digest() != d
    assert make(context_labels=("peg", "robot")).digest() != d
    assert make(label=Channel("force", "kN")).digest() != d
