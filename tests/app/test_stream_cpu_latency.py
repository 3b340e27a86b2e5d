"""The opt-in PM QoS CPU latency request (app/streaming/cpu_latency.py), on the real device."""

from __future__ import annotations

import logging
import os
import struct
from pathlib import Path

import httpx
import pytest

from app.background import running
from app.main import create_app
from app.settings import Settings
from app.streaming.cpu_latency import DEVICE, CpuLatencyError, cpu_latency, current, idle_driver

needs_device = pytest.mark.skipif(not os.access(DEVICE, os.W_OK),
                                  reason=f"{DEVICE} is not writable here")


@needs_device
def test_the_request_holds_while_open_and_ends_with_it() -> None:
    before = current()
    with cpu_latency(7):
        assert current() == min(before, 7)
    assert current() == before


def test_unset_does_nothing_and_a_missing_device_is_a_clear_error(tmp_path: Path) -> None:
    with cpu_latency(None, tmp_path / "absent"):
        pass
    with (pytest.raises(CpuLatencyError, match="TIPFORCE_STREAM_CPU_LATENCY_US=0: cannot open"),
          cpu_latency(0, tmp_path / "absent")):
        pass


@needs_device
def test_the_server_holds_the_request_while_it_runs(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    before = current()
    monkeypatch.setenv("TIPFORCE_STREAM_CPU_LATENCY_US", "3")
    app = create_app(Settings(data_dir=tmp_path), start_jobs=False)
    with running(app) as url:
        assert httpx.get(f"{url}/v2/health/live").is_success
        assert current() == min(before, 3)
    assert current() == before


def test_without_a_cpuidle_driver_the_request_is_held_and_said_to_do_nothing(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """Only a cpuidle driver reads the request: without one, a warning says so."""
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    driver = tmp_path / "current_driver"
    driver.write_text("none\n")
    assert idle_driver(driver) == "none"
    with caplog.at_level(logging.WARNING), cpu_latency(0, device, driver):
        pass
    assert "has no effect here: no cpuidle driver" in caplog.text
    assert device.read_bytes() == struct.pack("i", 0)
    caplog.clear()
    driver.write_text("intel_idle\n")
    with caplog.at_level(logging.WARNING), cpu_latency(0, device, driver):
        pass
    assert "no effect" not in caplog.text
