"""Adaptation jobs of a version of another signal schema: the context by its labels.

``POST /adaptations`` takes the context as ``label=value,label=value`` or a JSON object in
the ``context`` form field; the support trials are checked against the version's schema
(columns, rate, label) and the job's records carry the labels. The gate is off here, as in
test_adaptations.py: these tests follow the path, not the gate's decision.
"""

from __future__ import annotations

import json
from dataclasses import replace

import httpx
import numpy as np
import pytest

from signals.trial import SCHEMA_META
from tests.app.builders import SURFACE, TOOL, trial, trial_bytes
from tests.app.conftest import BACKENDS, Env, wait_for_job
from tests.app.rig import RIG, SHIFTED, WINDOW, rig_bytes, rig_trial

KEY = "instrument=Tool_A,condition=Pitch_2"


def adapt(env: Env, files: list[tuple[str, bytes]], *, model: str = "rig@production",
          **form: str) -> httpx.Response:
    return env.client.post("/adaptations", headers=env.writer,
                           data={"model": model, "mode": "z", **form},
                           files=[("trials", (n, d, "application/octet-stream"))
                                  for n, d in files])


def support(n: int = 3, fmt: str = "parquet", seed: int = 30) -> list[tuple[str, bytes]]:
    return [(f"s{i}.{fmt}", rig_bytes(rig_trial(seed + i), fmt)) for i in range(n)]


@pytest.mark.parametrize("database", BACKENDS, indirect=True)
def test_upload_with_context_labels_adapts_that_context(rig_env: Env) -> None:
    env = rig_env
    env.settings.adapt_gate = False
    r = adapt(env, support(3), context=KEY)
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["labels"] == SHIFTED
    assert job["context_key"] == KEY
    assert job["surface"] is None
    assert job["tool"] is None
    done = wait_for_job(env.client, job["id"])
    assert done["state"] == "succeeded", done
    assert done["revision"] == 1
    ctx = env.client.get(f"/contexts/{done['context_id']}").json()
    assert ctx["labels"] == SHIFTED
    assert ctx["context_key"] == KEY
    assert len(ctx["current"]["support_digests"]) == 3
    x = rig_trial(60).features()[None, :WINDOW]
    body = {"parameters": dict(SHIFTED), "inputs": [
        {"name": "window", "shape": list(x.shape), "datatype": "FP32",
         "data": x.ravel().tolist()}]}
    answer = env.client.post("/v2/models/rig/infer", json=body).json()
    assert answer["parameters"]["context_id"] == done["context_id"]
    assert answer["parameters"]["condition"] == "Pitch_2"
    # A second job, the context as a JSON object and the trials as bare CSV: revision 2.
    again = adapt(env, support(2, "csv", seed=40), context=json.dumps(SHIFTED))
    assert again.status_code == 202, again.text
    assert wait_for_job(env.client, again.json()["id"])["revision"] == 2
    listed = env.client.get("/contexts", params={"model": "rig@1"}).json()
    assert [c["labels"] for c in listed] == [SHIFTED]


def test_the_swab_form_takes_the_context_field_too(rig_env: Env) -> None:
    env = rig_env
    env.settings.adapt_gate = False
    files = [(f"w{i}.parquet", trial_bytes(trial(10 + i))) for i in range(2)]
    r = adapt(env, files, model="tiny@1", context=f"surface={SURFACE},tool={TOOL}")
    assert r.status_code == 202, r.text
    assert r.json()["surface"] == SURFACE
    assert r.json()["labels"] == {"surface": SURFACE, "tool": TOOL}
    assert wait_for_job(env.client, r.json()["id"])["state"] == "succeeded"


def test_the_swab_unit_heuristics_do_not_judge_another_schema(rig_env: Env) -> None:
    rig_env.settings.adapt_gate = False
    big = rig_trial(50)
    big.frame["jaw_angle"] *= 100.0  # 50 rad: degrees for a UR5e joint, fine for this rig
    big.frame["grip_torque"] = big.frame["grip_torque"] / 1000.0  # small fractions
    r = adapt(rig_env, [("big.parquet", rig_bytes(big))], context=KEY)
    assert r.status_code == 202, r.text


def _swab_file() -> bytes:
    return trial_bytes(trial(3))


def _other_schema() -> bytes:
    other = rig_trial(35)
    other.meta[SCHEMA_META] = replace(RIG, name="other-rig", sample_rate_hz=200.0).to_dict()
    return rig_bytes(other)


def _missing_channel() -> bytes:
    return rig_bytes(rig_trial(31), "csv").replace(b"motor_current,", b"", 1)


@pytest.mark.parametrize(("form", "make", "fragments"), [
    ({"context": KEY}, _missing_channel, ("bad.csv", "motor_current", "missing")),
    ({"context": KEY}, _swab_file, ("bad.parquet", "missing", "jaw_angle")),
    ({"context": KEY}, _other_schema, ("bad.parquet", "'other-rig' does not match 'test-rig'",
                                       "sample rate 200 Hz, expected 100 Hz")),
    ({"context": "instrument=Tool_A,condition=Roll_1"}, None,
     ("ok.parquet", "condition 'Pitch_2'", "'Roll_1'")),
    ({"context": "instrument=Tool_A"}, None, ("missing label", "condition")),
    ({"surface": "wood", "tool": "soft"}, None, ("surface", "instrument")),
    ({"context": KEY, "surface": "wood", "tool": "soft"}, None, ("not both",)),
    ({}, None, ("context",)),
    ({"context": "instrument:Tool_A"}, None, ("label=value",)),
    ({"context": '{"instrument": 4}'}, None, ("string",)),
], ids=["missing channel", "a swab trial", "another schema", "another context",
        "missing label", "swab labels", "both forms", "no context", "not a key", "JSON number"])
def test_bad_uploads_name_the_problem_and_store_nothing(
        rig_env: Env, form: dict[str, str], make: object, fragments: tuple[str, ...]) -> None:
    from tests.reliability.state import snapshot

    env = rig_env
    name = "bad.csv" if make is _missing_channel else "bad.parquet"
    data = make() if callable(make) else rig_bytes(rig_trial(32))
    before = snapshot(env.db, env.settings.data_dir)
    r = adapt(env, [("ok.parquet", rig_bytes(rig_trial(33))), (name, data)], **form)
    assert r.status_code == 422, r.text
    message = r.json()["error"]["message"]
    for fragment in fragments:
        assert fragment in message, message
    assert snapshot(env.db, env.settings.data_dir) == before


def test_a_wrong_rate_names_the_schema_rate(rig_env: Env) -> None:
    slow = rig_trial(34)
    slow.frame["t"] = slow.frame["t"] * 2
    r = adapt(rig_env, [("slow.parquet", rig_bytes(slow))], context=KEY)
    assert r.status_code == 422
    assert "50.0 Hz" in r.json()["error"]["message"]
    assert "100 Hz" in r.json()["error"]["message"]
    assert np.isfinite(slow.frame["t"]).all()


def test_a_swab_version_on_some_channels_takes_the_full_swab_files() -> None:
    from app.validation import check_trial
    from signals.swab import SWAB

    ablated = replace(SWAB, channels=SWAB.channels[:18])  # trained without the wrist F/T
    ok = check_trial(trial_bytes(trial(3)), "a.parquet", window_t=64, sample_rate_hz=300.0,
                     max_rows=10_000, schema=ablated, context={"surface": "composite",
                                                               "tool": "soft"})
    assert ok.n_rows == 600
    rig = check_trial(rig_bytes(rig_trial(3)), "r.parquet", window_t=WINDOW,
                      sample_rate_hz=RIG.sample_rate_hz, max_rows=10_000, schema=RIG,
                      context=SHIFTED)
    assert rig.n_labelled == len(rig_trial(3).frame)
