"""Fixtures of the adaptation tests: a fresh stand-in runtime and a clock that stands still."""

from __future__ import annotations

import time

import pytest

from tests.runtime.adapt.builders import Clock, FakeRuntime


@pytest.fixture
def rt() -> FakeRuntime:
    """Return a stand-in runtime over the tiny head (its encoder records every call)."""
    return FakeRuntime()


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch, rt: FakeRuntime) -> Clock:
    """Freeze ``time.perf_counter``; the stand-in encoder moves it on by ENCODE_SECONDS."""
    fake = Clock()
    monkeypatch.setattr(time, "perf_counter", fake)
    rt.clock = fake
    return fake
