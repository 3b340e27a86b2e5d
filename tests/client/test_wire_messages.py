"""The JSON client messages: each kind parses to its model, and a field out of its documented
range is refused at that field (the stream answers ``bad_<type>`` naming it)."""

from __future__ import annotations

import json

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from client.wire import (
    CLIENT_MESSAGE,
    CloseMsg,
    ContextMsg,
    FrameMsg,
    OpenMsg,
    ResetMsg,
)
from tests.client.wire_cases import WIRE

ID_MAX = 2**31 - 1


def _refused_at(message: dict[str, object]) -> tuple[object, ...]:
    with pytest.raises(ValidationError) as err:
        CLIENT_MESSAGE.validate_json(json.dumps(message))
    return tuple(err.value.errors()[0]["loc"])


@pytest.mark.parametrize(("message", "model"), [
    ({"type": "open", "surface": "steel", "tool": "hard", "label": "robot-7"}, OpenMsg),
    ({"type": "frame", "seq": 1, "samples": [[1.0, 2.0]], "fsr": [3.0]}, FrameMsg),
    ({"type": "context", "context": {"instrument": "Tool_4", "jaw": "L"}}, ContextMsg),
    ({"type": "reset"}, ResetMsg),
    ({"type": "close"}, CloseMsg),
])
def test_each_message_kind_parses_to_its_model_with_its_fields(
        message: dict[str, object], model: type) -> None:
    parsed = CLIENT_MESSAGE.validate_json(json.dumps(message))
    assert type(parsed) is model
    assert parsed.model_dump(exclude_unset=True) == message


@WIRE
@given(context_id=st.integers(1, ID_MAX), kind=st.sampled_from(["open", "context"]))
def test_a_context_id_in_range_is_kept(context_id: int, kind: str) -> None:
    parsed = CLIENT_MESSAGE.validate_json(json.dumps({"type": kind, "context_id": context_id}))
    assert isinstance(parsed, OpenMsg | ContextMsg)
    assert parsed.context_id == context_id


@WIRE
@given(context_id=st.integers(max_value=0) | st.integers(min_value=ID_MAX + 1),
       kind=st.sampled_from(["open", "context"]))
def test_a_context_id_out_of_range_is_refused_at_that_field(context_id: int, kind: str) -> None:
    assert _refused_at({"type": kind, "context_id": context_id}) == (kind, "context_id")


@pytest.mark.parametrize(("message", "field"), [
    ({"type": "frame", "seq": -1, "samples": [[1.0]]}, "seq"),
    ({"type": "open", "window_t": 0}, "window_t"),
    ({"type": "open", "window_t": 10_001}, "window_t"),
    ({"type": "open", "label": "x" * 65}, "label"),
    ({"type": "open", "mode": "batch"}, "mode"),
    ({"type": "open", "context": {str(i): "v" for i in range(33)}}, "context"),
    ({"type": "reset", "seq": 1}, "seq"),
])
def test_a_field_out_of_its_range_is_refused_at_that_field(
        message: dict[str, object], field: str) -> None:
    assert _refused_at(message) == (message["type"], field)
