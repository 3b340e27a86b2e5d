"""The adaptation gate through the API: rejected jobs change nothing that is served.

Which fits the gate accepts depends on the data; these tests make the answer certain:
gate off (``TIPFORCE_ADAPT_GATE=false``) records a first revision whatever its figures, a
margin of 99 % rejects any fit, and a regime whose FSR carries a large offset is one
that an own readout must fix (z₀ is off by hundreds of ADC).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from client.stream import open_stream
from physics.trial import Trial
from tests.app.builders import SURFACE, TOOL, WINDOW_T, trial, trial_bytes
from tests.app.conftest import BACKENDS, Env, wait_for_job
from tests.app.test_adaptations import upload

OFFSET_ADC = 400.0


def files(seeds: range, offset: float = 0.0, surface: str = SURFACE, tool: str = TOOL
          ) -> list[tuple[str, bytes]]:
    out = []
    for s in seeds:
        t = trial(s, surface, tool)
        if offset:
            frame = t.frame.copy()
            frame["fsr"] = frame["fsr"] + offset
            t = Trial(frame=frame, meta=t.meta)
        out.append((f"gate_{s}.parquet", trial_bytes(t)))
    return out


def infer_bytes(env: Env, **params: object) -> tuple[int, bytes]:
    """Return the status and the exact output bytes of REST inference on fixed windows."""
    x = trial(70).features()
    batch = np.stack([x[e - WINDOW_T:e] for e in range(WINDOW_T, len(x), 40)])
    body: dict[str, object] = {"inputs": [{"name": "window", "shape": list(batch.shape),
                                           "datatype": "FP32",
                                           "data": batch.reshape(-1).tolist()}]}
    if params:
        body["parameters"] = params
    r = env.client.post("/v2/models/tiny/infer", json=body)
    if r.status_code != 200:
        return r.status_code, r.content
    outs = r.json()["outputs"]
    return 200, b"".join(np.asarray(o["data"], dtype=np.float64).tobytes() for o in outs)


def stream_bytes(env: Env, **ctx: str) -> bytes:
    """Return the exact estimates a fresh WebSocket stream gives for fixed samples."""
    x = trial(71).features()[:150]
    with open_stream(env.url, "tiny", **ctx) as s:  # type: ignore[arg-type]
        est = [s.send(x[i:i + 30]) for i in range(0, len(x), 30)]
    return b"".join(np.asarray(e.adc, np.float64).tobytes() + np.asarray(e.newton).tobytes()
                    for e in est)


def served(env: Env) -> dict[str, object]:
    return {"infer_ctx": infer_bytes(env, surface=SURFACE, tool=TOOL),
            "infer_base": infer_bytes(env),
            # strict: the 404 of a regime without a context (issue 31); without, z₀ answers
            "infer_other": infer_bytes(env, surface="steel", tool="hard", strict=True),
            "infer_other_z0": infer_bytes(env, surface="steel", tool="hard"),
            "stream_ctx": stream_bytes(env, surface=SURFACE, tool=TOOL),
            "stream_base": stream_bytes(env)}


@pytest.mark.parametrize("database", BACKENDS, indirect=True)
def test_a_rejected_adaptation_changes_nothing_that_is_served(env: Env) -> None:
    env.settings.adapt_gate = False  # a first revision whatever its figures
    first = wait_for_job(env.client, upload(env, files(range(10, 13)), mode="z").json()["id"])
    assert first["state"] == "succeeded", first
    assert str(first["reason"]).startswith("gate off")
    before = served(env)
    assert before["infer_ctx"][0] == 200  # type: ignore[index]
    assert before["infer_other"][0] == 404  # type: ignore[index]
    assert before["infer_other_z0"] == before["infer_base"]

    env.settings.adapt_gate, env.settings.adapt_margin = True, 0.99
    for surface, tool in ((SURFACE, TOOL), ("steel", "hard")):  # with and without a context
        for mode in ("z", "z+readout", "auto"):
            r = upload(env, files(range(20, 24), surface=surface, tool=tool), surface=surface,
                       tool=tool, mode=mode)
            done = wait_for_job(env.client, r.json()["id"])
            assert done["state"] == "rejected", done
            assert done["decision"] == "rejected"
            assert done["context_id"] is None
            assert done["revision"] is None
            assert "needs ≤" in str(done["reason"])
    assert served(env) == before  # bit for bit: REST infer and WebSocket stream
    (ctx,) = env.client.get("/contexts").json()
    assert ctx["revision"] == 1
    assert ctx["current"]["job_id"] == first["id"]
    assert len(env.client.get(f"/contexts/{ctx['id']}/history").json()) == 1


@pytest.mark.parametrize("database", BACKENDS, indirect=True)
def test_an_accepted_adaptation_stores_its_figures(env: Env) -> None:
    r = upload(env, files(range(10, 15), OFFSET_ADC), mode="z+readout")
    job = wait_for_job(env.client, r.json()["id"])
    assert job["state"] == "succeeded", job
    assert job["decision"] == "accepted"
    assert job["fit_mode"] == "z+readout"
    v = job["validation"]
    assert isinstance(v, dict)
    assert set(v) >= {"z0", "current", "z", "z+readout", "folds", "margin"}
    assert v["folds"] == 5
    assert v["margin"] == pytest.approx(0.03)
    assert v["current"] is None
    assert v["z0"] > OFFSET_ADC / 2  # z₀ misses the offset
    assert v["z+readout"] <= 0.97 * v["z0"]
    ctx = env.client.get(f"/contexts/{job['context_id']}").json()
    assert ctx["current"]["validation"] == v  # the revision keeps the same figures
    assert ctx["current"]["has_readout"]
    # The dashboard shows them, with the decision.
    html = env.client.get("/dashboard").text
    assert 'data-decision="accepted"' in html
    assert f"CV z₀ {v['z0']:.1f}" in html
    assert 'data-testid="baseline-cell"' in html  # wood × standard shows z₀, not "no context"
    page = env.client.get(f"/dashboard/contexts/{job['context_id']}").text
    assert f"{v['z0']:.1f} → {v['z']:.1f} / {v['z+readout']:.1f}" in page


def test_auto_picks_the_mode_by_the_same_cross_validation(env: Env) -> None:
    job = wait_for_job(env.client, upload(env, files(range(10, 15), OFFSET_ADC),
                                          mode="auto").json()["id"])
    v = job["validation"]
    assert isinstance(v, dict)
    assert job["mode"] == "auto"
    want = "z+readout" if v["z+readout"] <= (1 - v["margin"]) * v["z"] else "z"
    assert job["fit_mode"] == want
    ctx = env.client.get(f"/contexts/{job['context_id']}").json()
    assert ctx["current"]["has_readout"] == (want == "z+readout")


def test_a_rejection_shows_on_the_dashboard_and_the_job_list(env: Env) -> None:
    env.settings.adapt_margin = 0.99
    job = wait_for_job(env.client, upload(env, files(range(10, 13))).json()["id"])
    assert job["state"] == "rejected"
    html = env.client.get("/dashboard").text
    assert 'data-testid="rejected-cell"' in html
    assert "last job rejected" in html
    listed = env.client.get("/adaptations", params={"state": "rejected"}).json()
    assert [j["id"] for j in listed] == [job["id"]]
    # The default mode is auto, and a client waiting on a rejected job gets it back.
    from client.http import Client

    token = env.writer["Authorization"].split()[1]
    with Client(env.url, api_key=token) as tf:
        got = tf.adapt(files(range(30, 32)), model="tiny@production", surface=SURFACE,
                       tool=TOOL)
    assert got["state"] == "rejected"
    assert got["mode"] == "auto"
    assert json.dumps(got["validation"])  # the figures are there to show
