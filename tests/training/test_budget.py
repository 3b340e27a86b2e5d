"""Training caps: the CPU clock ignores time the process does not run; the wall clock counts it."""

from __future__ import annotations

import time

import pytest

from training.budget import Budget


def _burn(seconds: float) -> None:
    end = time.process_time() + seconds
    while time.process_time() < end:
        pass


def test_cpu_clock_does_not_count_sleep_and_wall_clock_does() -> None:
    cpu, wall = Budget(0.5 / 60, clock="cpu"), Budget(0.5 / 60, clock="wall")
    time.sleep(0.6)  # a paused or starved run
    assert not cpu.exceeded
    assert wall.exceeded
    _burn(0.6)
    assert cpu.exceeded


def test_excluded_bookkeeping_is_not_counted_and_no_cap_never_expires() -> None:
    b = Budget(0.2 / 60, clock="cpu")
    with b.excluded():
        _burn(0.3)
    assert not b.exceeded
    assert not Budget(None).exceeded


def test_cpu_time_is_shared_out_over_threads() -> None:
    one, two = Budget(None, threads=1), Budget(None, threads=2)
    _burn(0.2)
    assert two.spent == pytest.approx(one.spent / 2, rel=0.2)


def test_unknown_clock_is_refused() -> None:
    with pytest.raises(ValueError, match="expected one of"):
        Budget(1.0, clock="gpu")
