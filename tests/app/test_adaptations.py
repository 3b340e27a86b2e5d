"""Adaptation end to end: upload 5 support trials, wait, infer with the new context.

These tests follow the upload → job → context → inference path with the validation gate
off (``TIPFORCE_ADAPT_GATE=false``: every fit becomes a revision): on the tiny synthetic
backbone, whether a fit clears the gate depends on the draw of trials. The gate's own
decisions are tested on known answers in test_gate.py and through the API in
test_gate_api.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.app.builders import SURFACE, TOOL, WINDOW_T, trial, trial_bytes
from tests.app.conftest import BACKENDS, Env, wait_for_job


def upload(env: Env, files: list[tuple[str, bytes]], *, surface: str = SURFACE,
           tool: str = TOOL, mode: str = "z", headers: dict[str, str] | None = None,
           model: str = "tiny@production"):  # type: ignore[no-untyped-def]
    return env.client.post(
        "/adaptations", headers=env.writer if headers is None else headers,
        data={"model": model, "surface": surface, "tool": tool, "mode": mode},
        files=[("trials", (n, d, "application/octet-stream")) for n, d in files])


def support_files(n: int = 5, fmt: str = "parquet") -> list[tuple[str, bytes]]:
    return [(f"support_{i}.{fmt}", trial_bytes(trial(10 + i), fmt)) for i in range(n)]


def held_out_rmse(env: Env, **params: object) -> float:
    """Return the RMSE [ADC] of HTTP inference on held-out composite×soft windows."""
    errs = []
    for seed in (50, 51):
        tr = trial(seed)
        x, y = tr.features(), tr.label()
        ends = np.arange(WINDOW_T, len(x), 25)
        batch = np.stack([x[e - WINDOW_T:e] for e in ends])
        body = {"inputs": [{"name": "window", "shape": list(batch.shape), "datatype": "FP32",
                            "data": batch.reshape(-1).tolist()}]}
        if params:
            body["parameters"] = params
        r = env.client.post("/v2/models/tiny/infer", json=body)
        assert r.status_code == 200, r.text
        errs.append(np.asarray(r.json()["outputs"][0]["data"]) - y[ends - 1])
    return float(np.sqrt(np.mean(np.concatenate(errs) ** 2)))


@pytest.mark.parametrize("database", BACKENDS, indirect=True)
def test_upload_five_trials_wait_infer_rmse_improves(env: Env) -> None:
    env.settings.adapt_gate = False
    before = held_out_rmse(env)
    r = upload(env, support_files(5))
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["state"] in ("queued", "running", "succeeded")
    assert job["k"] == 5
    assert r.headers["location"] == f"/adaptations/{job['id']}"
    done = wait_for_job(env.client, job["id"])
    assert done["state"] == "succeeded", done
    assert done["rmse_after"] < done["rmse_before"]
    assert done["revision"] == 1
    assert done["context_id"]
    after = held_out_rmse(env, surface=SURFACE, tool=TOOL)
    assert after < before, (before, after)
    by_id = held_out_rmse(env, context_id=done["context_id"])
    assert by_id == pytest.approx(after)
    ctx = env.client.get(f"/contexts/{done['context_id']}").json()
    assert ctx["current"]["job_id"] == job["id"]
    assert len(ctx["current"]["support_digests"]) == 5


def test_readout_mode_and_second_revision(env: Env) -> None:
    env.settings.adapt_gate = False
    first = wait_for_job(env.client, upload(env, support_files(3)).json()["id"])
    second = wait_for_job(env.client, upload(env, support_files(4, "csv"),
                                             mode="z+readout").json()["id"])
    assert first["state"] == second["state"] == "succeeded", (first, second)
    assert second["revision"] == 2
    assert second["mode"] == "z+readout"
    history = env.client.get(f"/contexts/{second['context_id']}/history").json()
    assert [h["revision"] for h in history] == [1, 2]
    assert [h["has_readout"] for h in history] == [False, True]
    assert history[1]["is_current"]
    assert not history[0]["is_current"]


def test_writes_need_a_write_key(env: Env) -> None:
    files = support_files(1)
    assert upload(env, files, headers={}).status_code == 401
    assert upload(env, files, headers=env.reader).status_code == 403
    r = upload(env, files, headers={"Authorization": "Bearer tfk_nope_nope"})
    assert r.status_code == 401
    assert r.json()["error"]["code"] == "unauthorized"
    assert env.client.get("/adaptations").json() == []


def test_unknown_model_and_bad_key_names_are_refused(env: Env) -> None:
    files = support_files(1)
    r = upload(env, files, model="nope")
    assert r.status_code == 404
    assert r.json()["error"]["code"] == "not_found"
    r = upload(env, files, surface="Steel!")
    assert r.status_code == 422
    assert "surface" in r.json()["error"]["message"]
    r = upload(env, files + files)
    assert r.status_code == 422
    assert "named" in r.json()["error"]["message"]


def test_cached_lookups_see_a_new_revision_at_once(env: Env, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """With a long cache TTL, a job finished in this process still shows up immediately."""
    from app.background import running
    from app.main import create_app
    from tests.app.conftest import make_settings

    env.app.state.services.jobs.stop()  # let the second app's thread take the jobs
    settings = make_settings(tmp_path / "cached", env.db, cache_ttl_s=600.0, adapt_gate=False)
    settings.data_dir = env.settings.data_dir
    x = trial(70).features()[None, :WINDOW_T]
    body = {"parameters": {"surface": SURFACE, "tool": TOOL}, "inputs": [
        {"name": "window", "shape": list(x.shape), "datatype": "FP32",
         "data": x.reshape(-1).tolist()}]}
    import httpx

    with running(create_app(settings, db=env.db)) as url, \
            httpx.Client(base_url=url, headers=env.writer, timeout=60) as c:
        revisions = []
        for n in (2, 3):
            files = [("trials", (f"k{n}_{i}.parquet", trial_bytes(trial(80 + 10 * n + i)),
                                 "application/octet-stream")) for i in range(n)]
            job = c.post("/adaptations", files=files, data={
                "model": "tiny@1", "surface": SURFACE, "tool": TOOL}).json()
            assert wait_for_job(c, job["id"])["state"] == "succeeded"
            for _ in range(2):  # the second call is served from the warm caches
                r = c.post("/v2/models/tiny/infer", json=body)
                assert r.status_code == 200, r.text
                revisions.append(r.json()["parameters"]["context_revision"])
    assert revisions == [1, 1, 2, 2]
