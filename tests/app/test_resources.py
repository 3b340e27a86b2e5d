"""Models, contexts, auth, limits and metrics over real HTTP."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import numpy as np
import pytest

from app.background import running
from app.main import create_app
from registry.contexts.entities import NewRevision
from registry.contexts.service import add_revision
from registry.labels import context_key
from registry.models.service import resolve_model
from runtime.artifacts import SPEC_FILE, load_spec
from tests.app.conftest import Env, make_settings


def bundle_files(root: Path) -> list[tuple[str, tuple[str, bytes, str]]]:
    spec = load_spec(root)
    names = [SPEC_FILE, spec.head_file, *(g.file for g in spec.graphs.values())]
    return [("files", (n, (root / n).read_bytes(), "application/octet-stream")) for n in names]


def seed_context(env: Env, surface: str = "steel", tool: str = "soft") -> int:
    with env.db.write() as session:
        v = resolve_model(session=session, ref="tiny@1")
        ctx = add_revision(session=session, model_version_id=v.id, surface=surface, tool=tool,
                           new=NewRevision(z=tuple(np.linspace(-0.5, 0.5, 8))),
                           created_by="tests")
    return ctx.id


def test_register_a_version_by_upload_then_move_and_roll_back_the_alias(
        env: Env, backbone_dir: Path) -> None:
    c = env.client
    meta = json.dumps({"data_digest": "1" * 64, "description": "uploaded"})
    r = c.post("/models/tiny/versions", headers=env.admin, files=bundle_files(backbone_dir),
               data={"metadata": meta, "alias": "staging"})
    assert r.status_code == 201, r.text
    v2 = r.json()
    assert v2["version"] == 2
    assert v2["aliases"] == ["staging"]
    assert v2["window_t"] == 64
    assert {a["role"] for a in v2["artifacts"]} >= {"model", "spec", "film_head", "step"}
    assert [m["name"] for m in c.get("/models").json()] == ["tiny"]
    assert c.get("/models/tiny@staging").json()["version"] == 2
    assert [v["version"] for v in c.get("/models/tiny/versions").json()] == [1, 2]
    r = c.put("/models/tiny/aliases/production", headers=env.admin, json={"version": 2})
    assert r.json()["from_version"] == 1
    assert r.json()["to_version"] == 2
    assert c.post("/v2/models/tiny/versions/production/infer", json={"inputs": [
        {"name": "window", "shape": [1, 64, 24], "datatype": "FP32", "data": [0.0] * 1536}]}
    ).json()["model_version"] == "2"
    r = c.put("/models/tiny/aliases/production", headers=env.admin, json={"rollback": True})
    assert r.json()["to_version"] == 1
    history = c.get("/models/tiny/aliases", params={"alias": "production"}).json()
    assert [(h["action"], h["to_version"]) for h in history] == [
        ("set", 1), ("set", 2), ("rollback", 1)]


def test_registration_refuses_tampered_or_incomplete_sets(env: Env, backbone_dir: Path) -> None:
    files = bundle_files(backbone_dir)
    meta = {"metadata": json.dumps({"data_digest": "1" * 64})}
    tampered = [(k, (n, d[:-1] + bytes([d[-1] ^ 1]), t) if n == "step.onnx" else (n, d, t))
                for k, (n, d, t) in files]
    r = env.client.post("/models/tiny/versions", headers=env.admin, files=tampered, data=meta)
    assert r.status_code == 422
    assert "step.onnx" in r.json()["error"]["message"]
    r = env.client.post("/models/tiny/versions", headers=env.admin, files=files[:-1], data=meta)
    assert r.status_code == 422
    assert "incomplete" in r.json()["error"]["message"]
    r = env.client.post("/models/tiny/versions", headers=env.writer, files=files, data=meta)
    assert r.status_code == 403
    assert len(env.client.get("/models/tiny/versions").json()) == 1


def test_contexts_show_history_export_import_and_retire(env: Env) -> None:
    c = env.client
    cid = seed_context(env)
    ctx = c.get(f"/contexts/{cid}").json()
    assert ctx["model"] == "tiny@1"
    assert ctx["revision"] == 1
    assert len(ctx["current"]["z"]) == 8
    assert [x["id"] for x in c.get("/contexts", params={"model": "tiny@production"}).json()] \
        == [cid]
    doc = c.get("/contexts/export", params={"model": "tiny@1"}).json()
    assert doc["format"] == "tipforce.contexts"
    assert len(doc["contexts"]) == 1
    r = c.post("/contexts/import", headers=env.writer, json=doc)
    assert r.status_code == 200, r.text
    assert r.json()[0]["revision"] == 2
    assert r.json()[0]["current"]["source"] == "imported"
    assert [h["revision"] for h in c.get(f"/contexts/{cid}/history").json()] == [1, 2]
    body = {"parameters": {"context_id": cid}, "inputs": [
        {"name": "window", "shape": [1, 64, 24], "datatype": "FP32", "data": [0.0] * 1536}]}
    assert c.post("/v2/models/tiny/infer", json=body).json()["parameters"][
        "context_revision"] == 2
    assert c.post(f"/contexts/{cid}/retire", headers=env.reader).status_code == 403
    assert c.post(f"/contexts/{cid}/retire", headers=env.writer).json()["status"] == "retired"
    assert c.post(f"/contexts/{cid}/retire", headers=env.writer).status_code == 409
    r = c.post("/v2/models/tiny/infer", json=body)
    assert r.status_code == 409
    assert "retired" in r.json()["error"]
    assert c.get("/contexts").json() == []
    # The export taken before the retirement does not bring the context back unasked.
    r = c.post("/contexts/import", headers=env.writer, json=doc)
    assert r.status_code == 409, r.text
    assert r.json()["error"]["details"]["retired"] == [context_key(doc["contexts"][0]["labels"])]
    assert c.get("/contexts").json() == []
    r = c.post("/contexts/import", headers=env.writer, json=doc, params={"revive": True})
    assert r.status_code == 200, r.text
    assert [x["status"] for x in c.get("/contexts").json()] == ["active"]


def test_errors_have_one_shape_and_openapi_documents_every_route(env: Env) -> None:
    r = env.client.get("/contexts/12345")
    assert r.status_code == 404
    assert set(r.json()["error"]) == {"code", "message", "details"}
    assert env.client.get("/contexts/abc").json()["error"]["code"] == "invalid"
    spec = env.client.get("/openapi.json").json()
    for path in ("/v2/models/{name}/infer", "/adaptations", "/adaptations/{job_id}",
                 "/models/{name}/versions", "/contexts/export"):
        assert path in spec["paths"]
    assert "bearer" in json.dumps(spec["components"]["securitySchemes"]).lower()
    infer = spec["paths"]["/v2/models/{name}/infer"]["post"]
    assert "examples" in json.dumps(spec["components"]["schemas"]["InferenceRequest"])
    assert "400" in infer["responses"]


def test_metrics_count_requests_by_route_template(env: Env) -> None:
    env.client.get("/v2/models/tiny")
    text = env.client.get("/metrics").text
    assert 'tipforce_http_requests_total{method="GET",route="/v2/models/{name}",status="200"}' \
        in text
    assert "tipforce_adaptation_jobs_total" in text
    assert "tipforce_active_streams" in text


def _app_env(tmp_path: Path, env: Env, **overrides: object):  # type: ignore[no-untyped-def]
    settings = make_settings(tmp_path / "second", env.db, **overrides)
    settings.data_dir = env.settings.data_dir  # same artifact store
    return create_app(settings, db=env.db, start_jobs=False)


def test_reads_can_require_a_key(env: Env, tmp_path: Path) -> None:
    app = _app_env(tmp_path, env, read_requires_key=True)
    with running(app) as url, httpx.Client(base_url=url) as c:
        assert c.get("/models").status_code == 401
        assert c.get("/v2/models/tiny").json() == {
            "error": c.get("/v2/models/tiny").json()["error"]}
        assert c.get("/models", headers=env.reader).status_code == 200
        assert c.get("/v2/health/ready").status_code == 200  # probes stay open


def test_body_size_and_rate_limits(env: Env, tmp_path: Path) -> None:
    app = _app_env(tmp_path, env, max_request_bytes=2048, rate_limit_per_s=1.0,
                   rate_limit_burst=3)
    with running(app) as url, httpx.Client(base_url=url) as c:
        big = {"inputs": [{"name": "window", "shape": [1, 100, 24], "datatype": "FP32",
                           "data": [0.0] * 2400}]}
        r = c.post("/v2/models/tiny/infer", json=big)
        assert r.status_code == 413
        assert "limit" in r.json()["error"]
        codes = [c.get("/models").status_code for _ in range(5)]
        assert codes[:2] == [200, 200]
        assert codes[-1] == 429
        r = c.get("/models")
        assert r.json()["error"]["code"] == "rate_limited"
        assert "retry-after" in r.headers


@pytest.mark.parametrize("header", ["Basic abc", "Bearer", "Bearer tfk_x_y"])
def test_malformed_keys_are_401_on_writes(env: Env, header: str) -> None:
    r = env.client.post("/contexts/1/retire", headers={"Authorization": header})
    assert r.status_code == 401


def test_an_unreachable_database_answers_503(tmp_path: Path) -> None:
    from app.settings import Settings

    settings = Settings(data_dir=tmp_path, database_url="postgresql://nobody@127.0.0.1:9/none",
                        cache_ttl_s=0.0)
    app = create_app(settings, start_jobs=False)
    with running(app) as url, httpx.Client(base_url=url) as c:
        assert c.get("/v2/health/live").status_code == 200
        assert c.get("/v2/health/ready").status_code == 503
        r = c.get("/models")
        assert r.status_code == 503
        assert r.json()["error"]["code"] == "unavailable"
        r = c.get("/v2/models/tiny")
        assert r.status_code == 503
        assert "database" in r.json()["error"]
