"""Open Inference Protocol: health, metadata, readiness, inference and its errors."""

from __future__ import annotations

import numpy as np
import pytest

from tests.app.builders import WINDOW_T, trial
from tests.app.conftest import BACKENDS, Env


def windows(n: int = 3, seed: int = 1) -> np.ndarray:
    x = trial(seed, "wood", "standard").features()
    ends = np.linspace(WINDOW_T, len(x), n).astype(int)
    return np.stack([x[e - WINDOW_T:e] for e in ends])


def infer_body(x: np.ndarray, **parameters: object) -> dict[str, object]:
    body: dict[str, object] = {"id": "r1", "inputs": [
        {"name": "window", "shape": list(x.shape), "datatype": "FP32",
         "data": x.reshape(-1).tolist()}]}
    if parameters:
        body["parameters"] = parameters
    return body


@pytest.mark.parametrize("database", BACKENDS, indirect=True)
def test_health_and_server_metadata(env: Env) -> None:
    c = env.client
    assert c.get("/v2/health/live").json() == {"name": None, "ready": True}
    assert c.get("/v2/health/ready").status_code == 200
    meta = c.get("/v2").json()
    assert meta["name"] == "tipforce"
    assert "version" in meta


def test_model_metadata_by_name_version_and_alias(env: Env) -> None:
    c = env.client
    for path in ("/v2/models/tiny", "/v2/models/tiny/versions/1",
                 "/v2/models/tiny/versions/production", "/v2/models/tiny@production"):
        r = c.get(path)
        assert r.status_code == 200, (path, r.text)
        body = r.json()
        assert body["platform"] == "onnx_onnxv1"
        assert body["inputs"] == [{"name": "window", "datatype": "FP32", "shape": [-1, -1, 24]}]
        assert [o["name"] for o in body["outputs"]] == ["force_adc", "force_n"]
    assert c.get("/v2/models/tiny/ready").json() == {"name": "tiny", "ready": True}


def test_infer_matches_direct_runtime_and_converts_to_newton(env: Env) -> None:
    x = windows()
    r = env.client.post("/v2/models/tiny/infer", json=infer_body(x))
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["model_name"] == "tiny"
    assert body["model_version"] == "1"
    assert body["id"] == "r1"
    assert body["parameters"]["context"] == "baseline"
    adc, newton = (np.array(o["data"]) for o in body["outputs"])
    loaded = env.app.state.services.inference.loaded("tiny")
    direct = loaded.predict(x.astype(np.float32), loaded.baseline())
    np.testing.assert_allclose(adc, direct, rtol=1e-6)
    np.testing.assert_allclose(newton, adc / 120.0, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(("body", "fragment"), [
    ({"inputs": [{"name": "window", "shape": [1, 2, 24], "datatype": "FP32",
                  "data": [0.0] * 47}]}, "47 values"),
    ({"inputs": [{"name": "window", "shape": [1, 2, 23], "datatype": "FP32",
                  "data": [0.0] * 46}]}, "[B, T, 24]"),
    ({"inputs": [{"name": "nope", "shape": [1, 1, 24], "datatype": "FP32",
                  "data": [0.0] * 24}]}, "unknown input"),
    ({"inputs": [{"name": "window", "shape": [1, 1, 24], "datatype": "FP32",
                  "data": ["a"] * 24}]}, "numbers"),
    ({"parameters": {"surface": "steel"}, "inputs": [
        {"name": "window", "shape": [1, 1, 24], "datatype": "FP32", "data": [0.0] * 24}]},
     "both surface and tool"),
    ({"parameters": {"surfce": "steel"}, "inputs": [
        {"name": "window", "shape": [1, 1, 24], "datatype": "FP32", "data": [0.0] * 24}]},
     "unknown request parameter"),
    ({"inputs": []}, "inputs"),
    ({"parameters": {"context_id": 2**40}, "inputs": [
        {"name": "window", "shape": [1, 1, 24], "datatype": "FP32", "data": [0.0] * 24}]},
     "out of range"),
    ({"inputs": [{"name": "window", "shape": [2**40, 2**40, 24], "datatype": "FP32",
                  "data": [0.0] * 24}]}, "needs"),
    ("not json", "invalid inference request"),
])
def test_bad_infer_requests_answer_400_with_error_string(env: Env, body: dict[str, object] | str,
                                                          fragment: str) -> None:
    r = (env.client.post("/v2/models/tiny/infer", content=body) if isinstance(body, str)
         else env.client.post("/v2/models/tiny/infer", json=body))
    assert r.status_code == 400, r.text
    assert set(r.json()) == {"error"}
    assert fragment in r.json()["error"]


def test_nan_input_names_window_sample_and_feature(env: Env) -> None:
    x = windows(2)
    x[1, 5, 20] = np.nan
    data = [None if np.isnan(v) else float(v) for v in x.reshape(-1)]
    body = {"inputs": [{"name": "window", "shape": list(x.shape), "datatype": "FP32",
                        "data": data}]}
    r = env.client.post("/v2/models/tiny/infer", json=body)
    assert r.status_code == 400
    assert "window 1, sample 5" in r.json()["error"]
    assert "fz" in r.json()["error"]


def test_unknown_model_version_and_context_are_404(env: Env) -> None:
    c = env.client
    x = windows(1)
    assert c.post("/v2/models/nope/infer", json=infer_body(x)).status_code == 404
    assert c.get("/v2/models/tiny/versions/7").status_code == 404
    # A regime without a context is served with z₀ (issue 31); strict asks for the 404.
    r = c.post("/v2/models/tiny/infer", json=infer_body(x, surface="steel", tool="hard",
                                                        strict=True))
    assert r.status_code == 404
    assert "adapt" in r.json()["error"]
    r = c.post("/v2/models/tiny/infer", json=infer_body(x, surface="steel", tool="hard"))
    assert r.status_code == 200
    assert r.json()["parameters"] == {"context": "baseline", "baseline_reason": "none",
                                      "requested_context": "surface=steel,tool=hard",
                                      "out_of_distribution": False}
    r = c.post("/v2/models/tiny/infer", json=infer_body(x, context_id=999))
    assert r.status_code == 404
    assert c.get("/v2/models/tiny/versions/99999999999999999999").status_code == 404
    assert c.get("/contexts/99999999999999").status_code == 422
