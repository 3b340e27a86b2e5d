"""`tipforce robot stream`: the online resampler, and the bridge through a real server."""

from __future__ import annotations

import os
import sys
import types
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import typer
from typer.testing import CliRunner

from physics.trial import read_trial
from registry.db import Database
from robotio.bridge import BridgeConfig, OnlineResampler, RawBatch, RtdeSource, run_bridge
from robotio.cli import register
from robotio.errors import SourceUnavailableError
from runtime.onnx_runtime import context_params
from tests.app.stream_helpers import StreamEnv, build, serving
from tests.robotio.builders import sines, write_rtde_csv

ROBOT_ENV = "TIPFORCE_TEST_UR_ROBOT_IP"


@pytest.fixture
def served(database: Database, tmp_path: Path, backbone_dir: Path
           ) -> Iterator[tuple[StreamEnv, str]]:
    senv = build(database, tmp_path, backbone_dir)
    with serving(senv.app) as url:
        yield senv, url


def _chunks(t: np.ndarray, x: np.ndarray, seed: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    i = 0
    while i < len(t):
        j = i + int(rng.integers(1, 12))
        yield t[i:j], x[i:j]
        i = j


def test_online_resampler_keeps_a_sine_and_filters_what_would_alias() -> None:
    t = 50.0 + np.arange(0, 2, 1 / 500)
    x = np.column_stack([np.sin(2 * np.pi * 13 * t), 0.5 * np.sin(2 * np.pi * 210 * t)])
    rs = OnlineResampler(500.0, 2)
    parts = [rs.push(tc, xc) for tc, xc in _chunks(t, x, seed=1)]
    tg = np.concatenate([p[0] for p in parts])
    y = np.vstack([p[1] for p in parts])
    assert np.allclose(np.diff(tg), 1 / 300)  # one 300 Hz grid across the batches
    assert len(tg) == pytest.approx(2 * 300, abs=2)
    assert tg[0] == pytest.approx(t[0] - 0.02)  # stamps moved back by the FIR's 20 ms delay
    body = slice(15, None)  # after the filter has seen its taps
    # The delay is taken off the stamps: the output is the sine at its own time stamps.
    assert np.abs(y[body, 0] - np.sin(2 * np.pi * 13 * tg[body])).max() < 0.02
    assert np.abs(y[body, 1]).max() < 0.05  # 210 Hz would fold to 90 Hz at 300 Hz
    assert np.abs(np.interp(tg, t, x[:, 1])[body]).max() > 0.15
    # Batching does not change the result (the filter state is carried).
    one_shot = OnlineResampler(500.0, 2).push(t, x)
    np.testing.assert_allclose(one_shot[1], y, atol=1e-12)


def test_bridge_streams_an_rtde_log_through_a_server(served: tuple[StreamEnv, str],
                                                     tmp_path: Path) -> None:
    senv, url = served
    log = write_rtde_csv(tmp_path / "robot.csv", duration=1.5)
    trial_log = tmp_path / "streamed.parquet"
    app = typer.Typer()
    register(app)
    r = CliRunner().invoke(app, [
        "robot", "stream", "--replay", str(log), "--url", url, "--model", "tiny",
        "--surface", "composite", "--tool", "soft", "--log", str(trial_log), "--quiet"])
    assert r.exit_code == 0, r.output
    assert "log robot.csv (500 Hz)" in r.output
    streamed = read_trial(trial_log)
    n = len(streamed.frame)
    assert n == pytest.approx(1.5 * 300, abs=3)
    est = pd.read_csv(tmp_path / "streamed.estimates.csv")
    assert len(est) == n
    # What the server answered is the model on exactly the samples the bridge sent, with
    # the context asked for, in order, with the recurrent state carried across frames.
    rt = senv.runtime
    ctx = context_params(rt.head, senv.zs[("composite", "soft")])
    want, _ = rt.step(streamed.features()[None], rt.zero_state(1), ctx)
    np.testing.assert_allclose(est["force_adc"].to_numpy(), want[0], atol=2e-3)
    # And the samples are the robot's signals at 300 Hz on their own time stamps.
    # Sample k is the robot's state at k / 300 s less the filter's 20 ms delay (which the
    # bridge takes off the stamps rather than leaving the stream 20 ms late).
    tt = streamed.frame["t"].to_numpy() - 0.02
    truth = sines().features(tt)
    body = slice(15, -5)
    np.testing.assert_allclose(streamed.features()[body, :6], truth[body, :6], atol=5e-3)
    assert streamed.has_label
    assert streamed.meta["context"]["surface"] == "composite"
    # The live view (rich) shows the estimate and the FSR; faster than real time here.
    r = CliRunner().invoke(app, ["robot", "stream", "--replay", str(log), "--url", url,
                                 "--model", "tiny", "--speed", "5"])
    assert r.exit_code == 0, r.output
    assert "tipforce robot stream" in r.output
    assert "FSR" in r.output
    assert "baseline z₀" in r.output  # no context asked for


def test_bridge_refuses_a_missing_model_clearly(served: tuple[StreamEnv, str],
                                                tmp_path: Path) -> None:
    from client.stream import StreamClosed, StreamError

    _, url = served
    from robotio.bridge import LogSource

    log = write_rtde_csv(tmp_path / "robot.csv", duration=1.2)
    with pytest.raises((StreamError, StreamClosed)):
        run_bridge(LogSource(log, speed=50.0), BridgeConfig(url=url, model="nope", live=False))
    app = typer.Typer()
    register(app)
    r = CliRunner().invoke(app, ["robot", "stream", "--replay", str(log), "--url", url,
                                 "--model", "nope", "--speed", "50", "--quiet"])
    assert r.exit_code == 2, r.output
    assert "the server refused the stream" in r.output
    assert "nope" in r.output
    r = CliRunner().invoke(app, ["robot", "stream", "--url", url])
    assert r.exit_code == 2
    assert "give exactly one source" in r.output


def test_live_source_without_ur_rtde_says_how_to_get_it(monkeypatch: pytest.MonkeyPatch
                                                        ) -> None:
    monkeypatch.setitem(sys.modules, "rtde_receive", None)  # import fails as if absent
    with pytest.raises(SourceUnavailableError, match=r"pip install 'tipforce\[robot\]'"):
        RtdeSource("192.0.2.1")


class FakeReceive:
    """Stands in for ur_rtde's RTDEReceiveInterface (its method names): packages every 2 ms,
    some read twice, one never."""

    used = ("getTimestamp", "getActualQ", "getActualQd", "getTargetMoment", "getFtRawWrench",
            "getActualTCPForce", "isConnected", "initPeriod", "waitPeriod", "disconnect")

    def __init__(self, ip: str, frequency: float) -> None:
        self.reads, self.k = 0, 0
        self.f = sines().features(np.arange(0, 1, 1 / 500))

    def isConnected(self) -> bool:
        return self.reads < 560

    def initPeriod(self) -> float:
        return 0.0

    def waitPeriod(self, start: float) -> None:
        self.reads += 1
        # Every 7th read finds the same package again; package 300 is never seen.
        if self.reads % 7:
            self.k += 2 if self.k == 299 else 1

    def getTimestamp(self) -> float:
        return 1000.0 + self.k / 500

    def getActualQ(self) -> list[float]:
        return list(self.f[self.k, 0:6])

    def getActualQd(self) -> list[float]:
        return list(self.f[self.k, 6:12])

    def getTargetMoment(self) -> list[float]:
        return list(self.f[self.k, 12:18])

    def getFtRawWrench(self) -> list[float]:
        return list(self.f[self.k, 18:24])

    def getActualTCPForce(self) -> list[float]:
        return [0.0] * 6

    def disconnect(self) -> None:
        pass


def test_live_source_reads_ur_rtde_packages_once_each(monkeypatch: pytest.MonkeyPatch) -> None:
    """The live source's loop, with ur_rtde's interface faked (no robot here)."""
    real = pytest.importorskip("rtde_receive")  # the wheel: the fake uses its method names
    missing = [m for m in FakeReceive.used if not hasattr(real.RTDEReceiveInterface, m)]
    assert not missing, missing
    fake = types.SimpleNamespace(RTDEReceiveInterface=FakeReceive)
    monkeypatch.setitem(sys.modules, "rtde_receive", fake)
    source = RtdeSource("192.0.2.1", frequency=500.0)
    batches: list[RawBatch] = []
    with pytest.raises(SourceUnavailableError, match="connection closed"):
        batches.extend(source.batches())
    t = np.concatenate([b.t for b in batches])
    x = np.vstack([b.x for b in batches])
    assert np.all(np.diff(t) > 0)  # repeats dropped
    assert source.missed == 1
    k = np.round((t - 1000.0) * 500).astype(int)
    np.testing.assert_allclose(x, sines().features(np.arange(0, 1, 1 / 500))[k])


@pytest.mark.skipif(not os.environ.get(ROBOT_ENV),
                    reason=f"live RTDE source: set {ROBOT_ENV} to a UR controller or URSim "
                           "address to run it (no robot here)")
def test_live_rtde_source_streams_from_a_robot(served: tuple[StreamEnv, str],
                                               tmp_path: Path) -> None:
    _, url = served
    source = RtdeSource(os.environ[ROBOT_ENV], frequency=500.0)
    summary = run_bridge(source, BridgeConfig(url=url, model="tiny", duration=2.0, live=False,
                                              log=tmp_path / "live.parquet"))
    assert summary.samples > 300
    assert len(read_trial(tmp_path / "live.parquet").frame) == summary.samples
