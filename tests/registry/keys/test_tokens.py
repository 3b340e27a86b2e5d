"""A token reads tfk_<id>_<secret> (12 hex digits, 256-bit secret); every other shape is refused."""

from __future__ import annotations

import base64
import re

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from registry.errors import AuthenticationError
from registry.keys.service import parse_token
from tests.registry.keys.builders import NewKey

#: The documented shape: the prefix, a hex id without "_", then a non-empty secret (which
#: may itself hold "_" and "-", URL-safe base64).
_SHAPE = re.compile(r"tfk_([0-9a-f]+)_(.+)", re.DOTALL)

_TOKENISH = st.text(alphabet="tfkTFK_0123456789abcdefABCDEF-xyz \n", max_size=24)


def test_a_created_token_has_a_12_digit_hex_id_and_a_256_bit_secret(new_key: NewKey) -> None:
    key, token = new_key("read")
    parts = parse_token(token)
    assert token == f"tfk_{key.id}_{parts.secret}"
    assert re.fullmatch(r"[0-9a-f]{12}", key.id)
    assert len(parts.secret) == 43
    assert len(base64.urlsafe_b64decode(parts.secret + "=")) == 32


@given(token=st.one_of(_TOKENISH, st.text(max_size=24),
                       _TOKENISH.map(lambda t: "tfk_" + t)))
@example(token="tfk")
@example(token="tfk_")
@example(token="tfk_abc")
@example(token="tfk_abc_")
@example(token="tfk__secret")
@example(token="TFK_abc_secret")
@example(token="tfkx_abc_secret")
@example(token="tfk_abc_secret")
@example(token="tfk_abc__")
@example(token="tfk_0a_ secret\n")
def test_a_token_parses_exactly_when_it_has_the_documented_shape(token: str) -> None:
    match = _SHAPE.fullmatch(token)
    if match is None:
        with pytest.raises(AuthenticationError) as err:
            parse_token(token)
        assert err.value.code == "unauthorized"
        assert err.value.message.startswith("malformed API key")
        assert "tfk_<id>_<secret>" in err.value.message
    else:
        assert parse_token(token) == (match[1], match[2])


@given(key_id=st.text(alphabet="0123456789abcdef", min_size=1, max_size=16),
       bad_id=st.text(min_size=1, max_size=8).filter(
           lambda s: "_" not in s and re.fullmatch(r"[0-9a-f]+", s) is None))
def test_an_id_that_is_not_lowercase_hex_is_refused_wherever_it_is_spoiled(
        key_id: str, bad_id: str) -> None:
    for spoiled in (bad_id, key_id + bad_id, bad_id + key_id):
        with pytest.raises(AuthenticationError, match="malformed API key"):
            parse_token(f"tfk_{spoiled}_secret")
