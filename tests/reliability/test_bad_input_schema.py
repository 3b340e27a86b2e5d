"""Bad input for a version of another signal schema (tests/app/rig.py): each case gets a 4xx
(or a stream error) naming the version's channels or labels, and changes nothing stored."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import numpy as np
import pandas as pd
import pytest
from websockets.sync.client import connect

from app.main import create_app
from client.wire import encode_binary
from registry.artifacts import LocalArtifactStore
from registry.db import Database
from tests.app.conftest import Env, _keys, make_settings, register_tiny
from tests.app.rig import KEY_SHIFTED, WINDOW, rig_trial
from tests.app.stream_helpers import serving
from tests.reliability.conftest import MAX_REQUEST_BYTES
from tests.reliability.state import snapshot

Edit = Callable[[pd.DataFrame], pd.DataFrame]


@pytest.fixture
def rigenv(database: Database, tmp_path: Path, backbone_dir: Path,
           rig_backbone_dir: Path) -> Iterator[Env]:
    """Yield a served app (streams too) with the tiny and the rig models, a 1 MB limit."""
    settings = make_settings(tmp_path, database, max_request_bytes=MAX_REQUEST_BYTES)
    store = LocalArtifactStore(settings.registry.artifacts_dir)
    register_tiny(database, store, backbone_dir)
    register_tiny(database, store, rig_backbone_dir, name="rig")  # over the upload limit
    keys = _keys(database)
    app = create_app(settings, db=database)
    with serving(app) as url, httpx.Client(base_url=url, timeout=60) as client:
        yield Env(app=app, client=client, url=url, db=database, settings=settings,
                  admin=keys["admin"], writer=keys["write"], reader=keys["read"])


def csv_of(frame: pd.DataFrame) -> bytes:
    return frame.to_csv(index=False, float_format="%.9g", lineterminator="\n").encode()


def _cell(col: str, row: int, value: float) -> Edit:
    def edit(f: pd.DataFrame) -> pd.DataFrame:
        f.loc[row, col] = value
        return f
    return edit


FILE_CASES: list[tuple[str, Edit, tuple[str, ...]]] = [
    ("missing channel", lambda f: f.drop(columns=["cable_tension"]),
     ("cable_tension", "missing")),
    ("a swab column", lambda f: f.assign(fz=1.0), ("fz", "unexpected")),
    ("misordered", lambda f: f[["t", "motor_current", "jaw_angle", *f.columns[3:]]],
     ("motor_current", "jaw_angle")),
    ("no label", lambda f: f.drop(columns=["grip_torque"]), ("grip_torque", "label")),
    ("unlabelled", lambda f: f.assign(grip_torque=np.nan), ("grip_torque", "no labelled")),
    ("NaN input", _cell("motor_current", 17, np.nan), ("motor_current", "row 17", "NaN")),
    ("swab rate", lambda f: f.assign(t=np.arange(len(f)) / 300.0), ("300.0 Hz", "100 Hz")),
    ("shorter than T", lambda f: f.iloc[: WINDOW - 1], (f"T={WINDOW}",)),
]


@pytest.mark.parametrize(("edit", "fragments"), [c[1:] for c in FILE_CASES],
                         ids=[c[0] for c in FILE_CASES])
def test_bad_trial_files_are_refused_and_nothing_is_stored(
        rigenv: Env, edit: Edit, fragments: tuple[str, ...]) -> None:
    before = snapshot(rigenv.db, rigenv.settings.data_dir)
    good = rig_trial(11).frame
    r = rigenv.client.post(
        "/adaptations", headers=rigenv.writer, data={"model": "rig@1", "context": KEY_SHIFTED},
        files=[("trials", ("ok.csv", csv_of(good.copy()), "text/csv")),
               ("trials", ("bad.csv", csv_of(edit(good.copy())), "text/csv"))])
    assert r.status_code == 422, r.text
    message = r.json()["error"]["message"]
    for fragment in ("bad.csv", *fragments):
        assert fragment in message, message
    assert snapshot(rigenv.db, rigenv.settings.data_dir) == before


@pytest.mark.parametrize(("parameters", "fragments"), [
    ({"surface": "wood", "tool": "soft"}, ("unknown request parameter", "instrument")),
    ({"condition": "Pitch_2"}, ("instrument",)),
    ({"instrument": "../x", "condition": "Pitch_2"}, ("instrument",)),
    ({"instrument": 3, "condition": "Pitch_2"}, ("must be a string",)),
], ids=["swab labels", "missing label", "bad value", "not a string"])
def test_bad_context_parameters_at_inference(rigenv: Env, parameters: dict[str, object],
                                             fragments: tuple[str, ...]) -> None:
    before = snapshot(rigenv.db, rigenv.settings.data_dir)
    x = rig_trial(13).features()[None, :WINDOW]
    r = rigenv.client.post("/v2/models/rig/infer", json={"parameters": parameters, "inputs": [
        {"name": "window", "shape": list(x.shape), "datatype": "FP32",
         "data": x.ravel().tolist()}]})
    assert r.status_code == 400, r.text
    for fragment in fragments:
        assert fragment in r.json()["error"], r.json()
    assert snapshot(rigenv.db, rigenv.settings.data_dir)["rows"] == before["rows"]


def test_frames_of_the_swab_width_are_refused_and_the_stream_goes_on(rigenv: Env) -> None:
    before = snapshot(rigenv.db, rigenv.settings.data_dir)
    x = rig_trial(14).features()[:10].astype(np.float32)
    with connect(rigenv.url.replace("http", "ws") + "/v2/models/rig/stream") as ws:
        ws.send(json.dumps({"type": "open", "strict": True,
                            "context": {"instrument": "Tool_A", "condition": "Base"}}))
        opened = json.loads(ws.recv(timeout=10))
        assert opened["type"] == "error"  # no such context yet: the socket stays open
        assert "instrument=Tool_A,condition=Base" in opened["message"]
        ws.send(json.dumps({"type": "open"}))
        assert json.loads(ws.recv(timeout=10))["n_features"] == 3
        for bad in (encode_binary(1, np.zeros((10, 24), np.float32)),
                    json.dumps({"type": "frame", "seq": 1, "samples": [[0.0] * 24]})):
            ws.send(bad)
            err = json.loads(ws.recv(timeout=10))
            assert err["code"] == "bad_width", err
            assert "expected 3" in err["message"], err
        ws.send(encode_binary(2, x))
        assert isinstance(ws.recv(timeout=10), bytes)
    assert snapshot(rigenv.db, rigenv.settings.data_dir)["rows"] == before["rows"]
