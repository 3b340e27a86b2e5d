"""Streams of a version of another signal schema (tests/app/rig.py), on both socket paths.

The open message names the context by the version's labels (``"context": {...}``),
frames carry the version's three channels (binary frames take the compiled fast path,
whose width comes from the version), and estimates come back in the label's unit.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from app.main import create_app
from app.stream_cli import register
from app.streaming.fastws import STREAM_WS
from app.streaming.hub import StreamHub
from app.streaming.settings import StreamSettings
from client.stream import StreamError, open_async_stream, open_stream
from registry.artifacts import LocalArtifactStore
from registry.contexts.entities import NewRevision
from registry.contexts.service import add_revision
from registry.db import Database
from registry.services import Bundle, Registry
from runtime.onnx_runtime import Runtime, context_params
from signals import write_trial
from tests.app.conftest import make_settings, register_tiny
from tests.app.rig import SHIFTED, rig_trial
from tests.app.stream_helpers import STACKS, serving


def _served(database: Database, tmp_path: Path, backbone: Path, rig: Path
            ) -> tuple[object, np.ndarray]:
    settings = make_settings(tmp_path, database)
    store = LocalArtifactStore(settings.registry.artifacts_dir)
    register_tiny(database, store, backbone)
    version = Registry(database, store).register_version(
        name="rig", bundle=Bundle.from_dir(rig), alias="production", created_by="tests")
    z = np.linspace(-0.8, 0.8, version.d_z)
    with database.write() as session:
        add_revision(session=session, model_version_id=version.id, labels=SHIFTED,
                     new=NewRevision(z=tuple(z)), created_by="tests")
    app = create_app(settings, db=database, start_jobs=False)
    app.state.streams = StreamHub(app.state.services, StreamSettings())
    return app, z


@pytest.fixture(params=STACKS)
def served(request: pytest.FixtureRequest, database: Database, tmp_path: Path,
           backbone_dir: Path, rig_backbone_dir: Path) -> Iterator[tuple[str, np.ndarray]]:
    app, z = _served(database, tmp_path, backbone_dir, rig_backbone_dir)
    request.node.stack, request.node.app = request.param, app
    with serving(app, request.param) as url:  # type: ignore[arg-type]
        yield url, z


def _expected(rig: Path, z: np.ndarray | None, x: np.ndarray) -> np.ndarray:
    rt = Runtime(rig)
    ctx = rt.baseline() if z is None else context_params(rt.head, z)
    force, _ = rt.step(x[None].astype(np.float32), rt.zero_state(1), ctx)
    out: np.ndarray = force[0]
    return out


@pytest.mark.parametrize("binary", [True, False])
def test_stream_by_labels_answers_in_the_labels_unit(
        served: tuple[str, np.ndarray], rig_backbone_dir: Path, binary: bool,
        request: pytest.FixtureRequest) -> None:
    url, z = served
    x = rig_trial(70).features()[:40]
    with open_stream(url, "rig", context=SHIFTED, binary=binary, label="rig-1") as s:
        info = s.info
        assert info["n_features"] == 3
        assert info["features"] == ["jaw_angle", "motor_current", "cable_tension"]
        assert info["label"] == {"name": "grip_torque", "unit": "mN·m"}
        assert info["estimate_unit"] == "mN·m"
        assert info["signal_schema"] == "test-rig"
        assert info["context_labels"] == ["instrument", "condition"]
        assert info["fsr_coeffs"] == [1.0, 0.0]
        assert info["context"]["labels"] == SHIFTED
        assert info["context"]["context_key"] == "instrument=Tool_A,condition=Pitch_2"
        assert "surface" not in info["context"]
        got = [s.send(x[i:i + 10]) for i in range(0, 40, 10)]
        with pytest.raises(StreamError) as err:  # a swab-width frame: refused, stream goes on
            s.send(np.zeros((5, 24), np.float32))
        assert err.value.code == "bad_width"
        assert "expected 3" in err.value.message
        assert "jaw_angle, motor_current, cable_tension" in err.value.message
        after = s.send(x[:10])
    adc = np.concatenate([e.adc for e in got])
    np.testing.assert_allclose(adc, _expected(rig_backbone_dir, z, x), rtol=1e-4, atol=1e-3)
    # The served value is the model's output itself (JSON rounds adc to 3 decimals).
    np.testing.assert_allclose(np.concatenate([e.value for e in got]), adc, atol=1e-3)
    assert len(after.adc) == 10
    if binary and request.node.stack == STREAM_WS:  # the compiled path stepped the frames
        engines = request.node.app.state.streams.engines()
        assert sum(e.stats.tick_cpu_s for e in engines) > 0


def test_context_switch_and_refusals_name_the_labels(served: tuple[str, np.ndarray]) -> None:
    url, _ = served
    x = rig_trial(71).features()[:10]
    with open_stream(url, "rig") as s:
        assert s.info["context"] is None  # the baseline
        s.send(x)
        reply = s.set_context(context=SHIFTED)
        assert reply["context"]["labels"] == SHIFTED
        with pytest.raises(StreamError) as err:
            s.set_context(surface="wood", tool="soft")
        assert "unknown context label" in err.value.message
        assert "instrument, condition, context_id" in err.value.message
        assert "keeps its context" in err.value.message
        with pytest.raises(StreamError) as err:  # strict: the error (issue 31)
            s.set_context(context={"instrument": "Tool_A", "condition": "Roll_9"}, strict=True)
        assert err.value.code == "not_found"
        assert len(s.send(x).adc) == 10
        reply = s.set_context(context={"instrument": "Tool_A", "condition": "Roll_9"})
        assert reply["context"] is None  # without strict: z₀, and why
        assert reply["parameters"]["baseline_reason"] == "none"
    with pytest.raises(StreamError) as err, open_stream(url, "rig",
                                                       context={"condition": "Pitch_2"}):
        pass
    assert "instrument" in err.value.message


def test_async_client_and_window_mode(served: tuple[str, np.ndarray]) -> None:
    url, _ = served
    x = rig_trial(72).features()[:40].astype(np.float32)

    async def run() -> tuple[int, int]:
        async with open_async_stream(url, "rig", context=SHIFTED, mode="window",
                                     window_t=20) as s:
            est = await s.send(x)  # two windows of 20 samples
            return len(est.adc), int(s.info["window_t"])

    assert asyncio.run(run()) == (2, 20)


def test_replay_cli_streams_with_the_trials_labels_or_context_options(
        served: tuple[str, np.ndarray], tmp_path: Path) -> None:
    url, _ = served
    files = [str(write_trial(rig_trial(80 + i), tmp_path / f"r{i}.parquet")) for i in range(2)]
    root = typer.Typer()
    register(root)
    args = ["stream", "replay", *files, "--url", url, "--model", "rig", "--rate", "4000"]
    result = CliRunner().invoke(root, args, env={"COLUMNS": "220"})
    assert result.exit_code == 0, result.output
    assert "Tool_A×Pitch_2 r1" in result.output  # the context the trials' metadata names
    assert "mN·m" in result.output
    assert "done" in result.output
    result = CliRunner().invoke(root, [*args, "--context", "instrument=Tool_A",
                                       "--context", "condition=Roll_9", "--strict"],
                                env={"COLUMNS": "220"})
    assert result.exit_code == 0, result.output
    assert "not_found" in result.output
    result = CliRunner().invoke(root, [*args, "--context", "instrument=Tool_A",
                                       "--context", "condition=Roll_9"], env={"COLUMNS": "220"})
    assert result.exit_code == 0, result.output
    assert "z₀ (none)" in result.output
    result = CliRunner().invoke(root, [*args, "--context", "instrument"])
    assert result.exit_code != 0
    assert "LABEL=VALUE" in result.output
