"""Whole numbers sent by clients, parsed strictly: ASCII digits only, within a range.

``str.isdigit`` is true for ``"²"`` (which ``int`` cannot convert: a 500) and ``"٣"``
(which ``int`` reads as 3): a wire number is ``[0-9]+`` and nothing else.
"""

from __future__ import annotations

import re

from registry.errors import InvalidError

__all__ = ["MAX_ID", "is_ascii_number", "parse_count", "parse_id"]

MAX_ID = 2**31 - 1  # database integer ids and version numbers; larger ones name nothing
_DIGITS = re.compile(r"[0-9]{1,19}")  # 19 digits: an int64's size, checked before int()


def is_ascii_number(text: str) -> bool:
    """Return whether ``text`` is 1 to 19 ASCII decimal digits (and nothing else)."""
    return _DIGITS.fullmatch(text) is not None


def parse_count(text: str, *, what: str, maximum: int) -> int:
    """Return ``text`` as a whole number from 0 to ``maximum``, or raise InvalidError."""
    value = text.strip()
    if not is_ascii_number(value) or int(value) > maximum:
        raise InvalidError(f"{what} must be a whole number of ASCII digits from 0 to "
                           f"{maximum}, got {text[:40]!r}")
    return int(value)


def parse_id(value: object, *, what: str) -> int:
    """Return a database id sent as a JSON/protobuf integer or a digit string (1 to MAX_ID)."""
    if isinstance(value, str) and is_ascii_number(value):
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise InvalidError(f"{what} must be an integer id (ASCII digits), got "
                           f"{str(value)[:40]!r}")
    if not 1 <= value <= MAX_ID:
        raise InvalidError(f"{what} {str(value)[:40]} is out of range (1 to {MAX_ID})")
    return value
