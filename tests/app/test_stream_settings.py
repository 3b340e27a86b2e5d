"""Ticks leave the event loop only when the process may run on more than one core."""

from __future__ import annotations

import pytest

from app.streaming import settings
from app.streaming.settings import StreamSettings, offload_ticks


@pytest.mark.parametrize(("cores", "expected"), [({0}, False), ({0, 1}, True)])
def test_unset_offload_follows_the_cores_this_process_may_use(
        monkeypatch: pytest.MonkeyPatch, cores: set[int], expected: bool) -> None:
    monkeypatch.setattr(settings.os, "sched_getaffinity", lambda pid: cores)
    assert offload_ticks(None) is expected
    assert offload_ticks(True) is True  # an explicit setting wins
    assert offload_ticks(False) is False


def test_offload_is_read_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("TIPFORCE_STREAM_OFFLOAD", raising=False)
    assert StreamSettings().offload is None
    monkeypatch.setenv("TIPFORCE_STREAM_OFFLOAD", "false")
    assert StreamSettings().offload is False
