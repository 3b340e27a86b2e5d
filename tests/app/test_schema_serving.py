"""REST and gRPC inference of a version of another signal schema (tests/app/rig.py).

The window has the version's channel count, the context is named by its context labels
(one request parameter each), the answer is one output named after its label, and every
error names what this version reads. The swab's own requests are tested in test_oip.py
and test_tritonclient.py; here they are checked to answer the new metadata too.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
import tritonclient.grpc as grpcclient
import tritonclient.http as httpclient
from tritonclient.utils import InferenceServerException

from app.background import free_port, running
from app.main import create_app
from app.serving.infer import ContextChoice
from registry.artifacts import LocalArtifactStore
from registry.contexts.entities import NewRevision
from registry.contexts.service import add_revision
from registry.db import Database
from registry.models.service import resolve_model
from tests.app.conftest import BACKENDS, _keys, make_settings, register_tiny
from tests.app.rig import BASE, RIG, SHIFTED, WINDOW, rig_trial, upload_version

LABELS = dict(SHIFTED)  # instrument=Tool_A, condition=Pitch_2


@dataclass
class Served:
    """A server (HTTP and gRPC) with the swab's tiny model and the rig model."""

    url: str
    grpc: str
    client: httpx.Client
    app: Any
    context_id: int  # the rig's seeded context (LABELS)


def windows(n: int = 3) -> np.ndarray:
    x = rig_trial(5).features()
    ends = np.linspace(WINDOW, len(x), n).astype(int)
    return np.stack([x[e - WINDOW:e] for e in ends]).astype(np.float32)


def _seed(db: Database) -> int:
    with db.write() as session:
        v = resolve_model(session=session, ref="rig@1")
        return add_revision(session=session, model_version_id=v.id, labels=LABELS,
                            new=NewRevision(z=tuple(np.linspace(-0.9, 0.9, v.d_z))),
                            created_by="tests").id


@pytest.fixture
def served(database: Database, tmp_path: Path, backbone_dir: Path,
           rig_backbone_dir: Path) -> Iterator[Served]:
    settings = make_settings(tmp_path, database, grpc_port=free_port())
    register_tiny(database, LocalArtifactStore(settings.registry.artifacts_dir), backbone_dir)
    keys = _keys(database)
    app = create_app(settings, db=database)
    with running(app) as url, httpx.Client(base_url=url, timeout=60) as client:
        upload_version(client, keys["admin"], rig_backbone_dir)
        yield Served(url=url, grpc=f"127.0.0.1:{settings.grpc_port}", client=client, app=app,
                     context_id=_seed(database))


def _direct(served: Served, x: np.ndarray, labels: dict[str, str] | None) -> np.ndarray:
    inference = served.app.state.services.inference
    loaded = inference.loaded("rig")
    params = loaded.baseline()
    if labels is not None:
        params = loaded.context(inference.context(loaded.version, ContextChoice.of(labels)))
    out: np.ndarray = loaded.predict(x, params)
    return out


def _body(x: np.ndarray, **parameters: object) -> dict[str, object]:
    body: dict[str, object] = {"inputs": [{"name": "window", "shape": list(x.shape),
                                           "datatype": "FP32", "data": x.ravel().tolist()}]}
    if parameters:
        body["parameters"] = parameters
    return body


def test_metadata_names_the_schema_channels_label_and_context_labels(served: Served) -> None:
    meta = served.client.get("/v2/models/rig").json()
    assert meta["inputs"] == [{"name": "window", "datatype": "FP32", "shape": [-1, -1, 3]}]
    assert meta["outputs"] == [{"name": "grip_torque", "datatype": "FP32", "shape": [-1]}]
    p = meta["parameters"]
    assert p["signal_schema"] == "test-rig"
    assert p["features"] == ["jaw_angle", "motor_current", "cable_tension"]
    assert p["channels"] == [{"name": c.name, "unit": c.unit} for c in RIG.channels]
    assert p["label"] == {"name": "grip_torque", "unit": "mN·m"}
    assert p["output_units"] == {"grip_torque": "mN·m"}
    assert p["context_labels"] == ["instrument", "condition"]
    assert p["base_context"] == BASE
    assert p["sample_rate_hz"] == 100.0
    assert p["window_t"] == WINDOW
    swab = served.client.get("/v2/models/tiny").json()["parameters"]
    assert swab["signal_schema"] == "ur5e-swab"
    assert swab["label"] == {"name": "fsr", "unit": "ADC counts"}
    assert swab["output_units"] == {"force_adc": "ADC counts", "force_n": "N"}
    assert swab["context_labels"] == ["surface", "tool"]
    assert swab["base_context"] == {"surface": "wood", "tool": "standard"}
    version = served.client.get("/models/rig@1").json()
    assert version["signal_schema"] == "test-rig"
    assert version["context_labels"] == ["instrument", "condition"]


@pytest.mark.parametrize("database", BACKENDS, indirect=True)
def test_infer_by_labels_answers_the_label_and_says_which_context(served: Served) -> None:
    x = windows()
    base = served.client.post("/v2/models/rig/infer", json=_body(x))
    assert base.status_code == 200, base.text
    out = base.json()
    assert out["parameters"] == {"context": "baseline", "baseline_reason": "requested",
                                 "out_of_distribution": False}
    assert [o["name"] for o in out["outputs"]] == ["grip_torque"]
    assert out["outputs"][0]["shape"] == [3]
    np.testing.assert_allclose(out["outputs"][0]["data"], _direct(served, x, None), rtol=1e-5)

    r = served.client.post("/v2/models/rig/infer", json=_body(x, **LABELS))
    assert r.status_code == 200, r.text
    params = r.json()["parameters"]
    assert params["context"] == "adapted"
    assert params["context_id"] == served.context_id
    assert params["context_revision"] == 1
    assert params["context_key"] == "instrument=Tool_A,condition=Pitch_2"
    assert {k: params[k] for k in LABELS} == LABELS
    assert "surface" not in params
    adapted = np.asarray(r.json()["outputs"][0]["data"])
    np.testing.assert_allclose(adapted, _direct(served, x, LABELS), rtol=1e-5)
    assert not np.allclose(adapted, out["outputs"][0]["data"])
    by_id = served.client.post("/v2/models/rig/infer", json=_body(x, context_id=served.context_id))
    np.testing.assert_allclose(by_id.json()["outputs"][0]["data"], adapted, rtol=1e-6)


@pytest.mark.parametrize(("parameters", "shape", "outputs", "status", "fragments"), [
    ({"surface": "wood", "tool": "soft"}, (1, WINDOW, 3), None, 400,
     ("unknown request parameter", "instrument, condition, context_id")),
    ({"instrument": "Tool_A"}, (1, WINDOW, 3), None, 400, ("both instrument and condition",
                                                         "condition")),
    ({**LABELS, "context_id": 1}, (1, WINDOW, 3), None, 400, ("not both",)),
    ({"instrument": "Tool_A", "condition": "Pitch 2!"}, (1, WINDOW, 3), None, 400,
     ("condition",)),
    ({"instrument": "Tool_A", "condition": "Roll_1", "strict": True}, (1, WINDOW, 3), None,
     404, ("instrument=Tool_A,condition=Roll_1",)),
    ({}, (1, WINDOW, 24), None, 400, ("[B, T, 3]", "jaw_angle, motor_current, cable_tension")),
    ({}, (1, WINDOW, 3), [{"name": "force_n"}], 400, ("unknown output", "grip_torque")),
], ids=["swab parameters", "missing label", "labels and id", "bad value", "no such context",
        "swab width", "swab output"])
def test_bad_requests_name_what_the_version_reads(
        served: Served, parameters: dict[str, object], shape: tuple[int, ...],
        outputs: list[dict[str, str]] | None, status: int, fragments: tuple[str, ...]) -> None:
    body = _body(np.zeros(shape, np.float32), **parameters)
    if outputs:
        body["outputs"] = outputs
    r = served.client.post("/v2/models/rig/infer", json=body)
    assert r.status_code == status, r.text
    for fragment in fragments:
        assert fragment in r.json()["error"], r.json()


def test_tritonclient_http_binary_and_grpc_with_context_labels(served: Served) -> None:
    x = windows(4)
    expected = _direct(served, x, LABELS)
    with httpclient.InferenceServerClient(served.url.removeprefix("http://")) as c:
        inp = httpclient.InferInput("window", list(x.shape), "FP32")
        inp.set_data_from_numpy(x)  # binary tensors, tritonclient's default
        res = c.infer("rig", [inp], parameters=LABELS)
        np.testing.assert_allclose(res.as_numpy("grip_torque"), expected, rtol=1e-5)
        assert res.get_response()["parameters"]["condition"] == "Pitch_2"
    with grpcclient.InferenceServerClient(served.grpc) as c:
        meta = c.get_model_metadata("rig", as_json=True)
        assert meta["inputs"] == [{"name": "window", "datatype": "FP32",
                                   "shape": ["-1", "-1", "3"]}]
        assert [o["name"] for o in meta["outputs"]] == ["grip_torque"]
        inp = grpcclient.InferInput("window", list(x.shape), "FP32")
        inp.set_data_from_numpy(x)
        res = c.infer("rig", [inp], parameters=LABELS, request_id="g1")
        np.testing.assert_allclose(res.as_numpy("grip_torque"), expected, rtol=1e-5)
        params = res.get_response(as_json=True)["parameters"]
        assert params["instrument"] == {"string_param": "Tool_A"}
        assert params["context_key"] == {"string_param": "instrument=Tool_A,condition=Pitch_2"}
        for kwargs, status, fragment in (
                ({"parameters": {"surface": "wood", "tool": "soft"}}, "INVALID_ARGUMENT",
                 "instrument, condition, context_id"),
                ({"parameters": {"condition": "Pitch_2"}}, "INVALID_ARGUMENT", "instrument"),
                ({"outputs": [grpcclient.InferRequestedOutput("force_adc")]},
                 "INVALID_ARGUMENT", "grip_torque")):
            with pytest.raises(InferenceServerException) as err:
                c.infer("rig", [inp], **kwargs)
            assert err.value.status() == f"StatusCode.{status}"
            assert fragment in (err.value.message() or "")
        wide = grpcclient.InferInput("window", [1, WINDOW, 24], "FP32")
        wide.set_data_from_numpy(np.zeros((1, WINDOW, 24), np.float32))
        with pytest.raises(InferenceServerException) as err:
            c.infer("rig", [wide])
        assert "[B, T, 3]" in (err.value.message() or "")


def test_python_client_names_the_context_by_labels(served: Served) -> None:
    from client.http import Client

    x = windows(2)
    with Client(served.url) as tf:
        force = tf.infer("rig", x, context=LABELS)
        assert list(force.outputs) == ["grip_torque"]
        np.testing.assert_allclose(force.newton, _direct(served, x, LABELS), rtol=1e-5)
        np.testing.assert_array_equal(force.value, force.outputs["grip_torque"])
        assert force.parameters["context_id"] == served.context_id
        swab = tf.infer("tiny", np.zeros((1, 64, 24), np.float32))
        assert list(swab.outputs) == ["force_adc", "force_n"]
