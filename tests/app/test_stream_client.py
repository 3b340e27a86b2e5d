"""The stream client (sync and async) and `tipforce stream replay` against a real server."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from app.stream_cli import register
from client.stream import (
    StreamClosed,
    StreamError,
    open_async_stream,
    open_stream,
    stream_url,
)
from physics.trial import write_trial
from registry.db import Database
from runtime.onnx_runtime import context_params
from tests.app.builders import trial
from tests.app.stream_helpers import StreamEnv, build, raw_samples, serving


@pytest.fixture
def served(database: Database, tmp_path: Path, backbone_dir: Path
           ) -> Iterator[tuple[StreamEnv, str]]:
    senv = build(database, tmp_path, backbone_dir)
    with serving(senv.app) as url:
        yield senv, url


def test_stream_url() -> None:
    assert stream_url("http://h:8000", "m") == "ws://h:8000/v2/models/m/stream"
    assert stream_url("https://h/api/", "m") == "wss://h/api/v2/models/m/stream"


@pytest.mark.parametrize("binary", [True, False])
def test_sync_client_streams_and_recovers_from_errors(served: tuple[StreamEnv, str],
                                                      binary: bool) -> None:
    senv, url = served
    rt = senv.runtime
    x = raw_samples(rt, 30, seed=2)
    with open_stream(url, "tiny", surface="composite", tool="soft", binary=binary) as s:
        assert s.info["context"]["surface"] == "composite"
        got = [s.send(x[i:i + 10]).adc for i in range(0, 30, 10)]
        with pytest.raises(StreamError) as err:
            s.send(x[:3, :10])
        assert err.value.code == "bad_width"
        s.reset()
        again = s.send(x[:10]).adc
    ctx = context_params(rt.head, senv.zs[("composite", "soft")])
    want, _ = rt.step(x[None], rt.zero_state(1), ctx)
    np.testing.assert_allclose(np.concatenate(got), want[0], atol=2e-3)
    np.testing.assert_allclose(again, want[0, :10], atol=2e-3)


def test_async_clients_are_batched_together(served: tuple[StreamEnv, str]) -> None:
    senv, url = served
    x = raw_samples(senv.runtime, 40, seed=3)

    async def robot(tool: str) -> np.ndarray:
        async with open_async_stream(url, "tiny", surface="wood", tool=tool) as s:
            return np.concatenate([(await s.send(x[i:i + 10])).adc for i in range(0, 40, 10)])

    async def main() -> list[np.ndarray]:
        return list(await asyncio.gather(*(robot(t) for t in ("standard", "hard", "soft"))))

    outs = asyncio.run(main())
    rt = senv.runtime
    for tool, got in zip(("standard", "hard", "soft"), outs, strict=True):
        want, _ = rt.step(x[None], rt.zero_state(1),
                          context_params(rt.head, senv.zs[("wood", tool)]))
        np.testing.assert_allclose(got, want[0], atol=2e-3)


def test_unknown_model_fails_the_open(served: tuple[StreamEnv, str]) -> None:
    _, url = served
    with pytest.raises(StreamError) as err, open_stream(url, "nope"):
        pass
    assert err.value.code == "not_found"


def test_protocol_violation_raises_stream_closed(served: tuple[StreamEnv, str]) -> None:
    _, url = served
    with open_stream(url, "tiny") as s:
        s.ws.send(b"garbage")
        with pytest.raises(StreamClosed) as closed:
            s.send(np.zeros((1, 24)))
    assert closed.value.code == 1002


def test_replay_cli_runs_robots_against_the_fsr(served: tuple[StreamEnv, str],
                                                tmp_path: Path) -> None:
    _, url = served
    files = [write_trial(trial(40 + i, "steel", "hard"), tmp_path / f"t{i}.parquet")
             for i in range(2)]
    root = typer.Typer()
    register(root)
    result = CliRunner().invoke(root, [
        "stream", "replay", *map(str, files), "--url", url, "--model", "tiny", "--robots", "3",
        "--rate", "6000"], env={"COLUMNS": "220"})
    assert result.exit_code == 0, result.output
    assert "robot-3" in result.output
    assert "steel×hard" in result.output
    assert "done" in result.output


def test_replay_loop_goes_round_a_trial_whose_length_is_no_multiple_of_the_frame(
        served: tuple[StreamEnv, str], tmp_path: Path) -> None:
    import io

    from rich.console import Console

    from app.streaming.replay import ReplayConfig, _table, run_replay

    _, url = served
    t = trial(44, "steel", "hard", n=155)  # 15 frames of 10 and one of 5 per pass
    path = write_trial(t, tmp_path / "odd.parquet")
    out = io.StringIO()
    cfg = ReplayConfig(files=[path], url=url, model="tiny", frame=10, rate=3000.0,
                       loop=True, duration=2.0)
    (st,) = asyncio.run(run_replay(cfg, Console(file=out, width=80)))
    assert st.passes >= 2, st
    assert st.samples > 2 * 155
    assert st.errors == 0
    assert st.state == "done"
    # The live table fits 80 columns with every header whole.
    wide = io.StringIO()
    Console(file=wide, width=80).print(_table([st] * 3, 2.0))
    lines = wide.getvalue().splitlines()
    assert max(len(line) for line in lines) <= 80
    header = next(line for line in lines if "robot" in line and "context" in line)
    for name in ("samples", "RMSE", "p99", "late/err", "state"):
        assert name in header, header
