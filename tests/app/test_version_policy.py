"""The version policy and the z₀ fallback, on REST, gRPC and streams, swab and rig (issue 31).

Registering a second version with an alias other than production changes no unversioned
answer; a move of production that would drop contexts is refused unless they are
re-adapted first (or forced); a regime without an accepted context is served with z₀ and
the answer says why (none, rejected, retired), and ``strict`` gives the 404 instead.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tritonclient.utils import InferenceServerException

from client.stream import StreamError
from tests.app.builders import trial, trial_bytes
from tests.app.conftest import BACKENDS, wait_for_job
from tests.app.rig import SHIFTED, rig_bytes, rig_trial, upload_version
from tests.app.served import (
    SWAB_CONTEXT,
    Served,
    grpc,
    grpc_params,
    rest,
    served_app,  # noqa: F401  (the fixture `served`)
    stream,
    windows,
)

OTHER = {"tiny": {"surface": "steel", "tool": "hard"},
         "rig": {"instrument": "Tool_A", "condition": "Base"}}
KEYS = {"tiny": "surface=steel,tool=hard", "rig": "instrument=Tool_A,condition=Base"}


def _labels(model: str) -> dict[str, str]:
    return SWAB_CONTEXT if model == "tiny" else dict(SHIFTED)


def _answers(s: Served, model: str) -> tuple[dict[str, object], object, tuple[object, ...]]:
    x = windows(model)
    labels = _labels(model)
    r = rest(s, model, x, **labels)
    assert r.status_code == 200, r.text
    g = grpc(s, model, x, **labels)
    info, est = stream(s, model, x[0], context=labels)
    return r.json(), g, (info["version"], (info["context"] or {}).get("id"),
                         info["parameters"], est.tobytes())


@pytest.mark.parametrize("database", BACKENDS, indirect=True)
@pytest.mark.parametrize("model", ["tiny", "rig"])
def test_a_staging_version_changes_no_unversioned_context_request(
        served: Served, model: str, backbone_dir: Path, rig_backbone_dir: Path) -> None:
    before_rest, before_grpc, before_stream = _answers(served, model)
    assert before_rest["model_version"] == "1"
    assert before_rest["parameters"]["context"] == "adapted"  # type: ignore[index]
    assert before_stream[1] == served.contexts[model]

    upload_version(served.client, served.admin,
                   backbone_dir if model == "tiny" else rig_backbone_dir, name=model,
                   alias="staging")
    after_rest, after_grpc, after_stream = _answers(served, model)
    assert after_rest == before_rest  # same version, context and bytes over REST
    assert after_grpc.get_response().model_version == "1"
    assert grpc_params(after_grpc) == grpc_params(before_grpc)
    for name in after_rest["outputs"]:  # type: ignore[attr-defined]
        out = name["name"]
        np.testing.assert_array_equal(after_grpc.as_numpy(out), before_grpc.as_numpy(out))
    assert after_stream == before_stream  # same version, context, parameters, estimates
    # The new version is reachable by its alias; it has no context yet, so z₀ answers.
    staged = rest(served, model, windows(model), version="staging", **_labels(model)).json()
    assert staged["model_version"] == "2"
    assert staged["parameters"]["baseline_reason"] == "none"


def _upload(s: Served, model: str, labels: dict[str, str], seeds: range) -> str:
    if model == "tiny":
        files = [("trials", (f"t{i}.parquet", trial_bytes(trial(i, labels["surface"],
                                                                 labels["tool"])), "x"))
                 for i in seeds]
    else:
        files = [("trials", (f"r{i}.parquet", rig_bytes(rig_trial(i, labels)), "x"))
                 for i in seeds]
    context = ",".join(f"{k}={v}" for k, v in labels.items())
    r = s.client.post("/adaptations", headers=s.writer, files=files,
                      data={"model": f"{model}@1", "context": context, "mode": "z"})
    assert r.status_code == 202, r.text
    job = wait_for_job(s.client, r.json()["id"])
    return str(job["state"])


@pytest.mark.parametrize("model", ["tiny", "rig"])
def test_a_regime_without_a_context_is_served_with_z0_and_says_why(served: Served,
                                                                   model: str) -> None:
    x = windows(model)
    other = OTHER[model]
    base = rest(served, model, x).json()
    assert base["parameters"] == {"context": "baseline", "baseline_reason": "requested",
                                  "out_of_distribution": False}
    why = {"context": "baseline", "baseline_reason": "none", "requested_context": KEYS[model],
           "out_of_distribution": False}
    r = rest(served, model, x, **other).json()
    assert r["parameters"] == why
    assert [o["data"] for o in r["outputs"]] == [o["data"] for o in base["outputs"]]
    g = grpc(served, model, x, **other)
    assert grpc_params(g) == why
    info, _est = stream(served, model, x[0], context=other)
    assert info["context"] is None
    assert info["parameters"] == {k: v for k, v in why.items() if k != "out_of_distribution"}
    # strict: the 404 of before, on every protocol
    r404 = rest(served, model, x, strict=True, **other)
    assert r404.status_code == 404
    assert KEYS[model] in r404.json()["error"]
    with pytest.raises(InferenceServerException) as err:
        grpc(served, model, x, strict=True, **other)
    assert err.value.status() == "StatusCode.NOT_FOUND"
    with pytest.raises(StreamError) as serr:
        stream(served, model, x[0], context=other, strict=True)
    assert serr.value.code == "not_found"

    # A rejected adaptation: still z₀, and now the answer says it was rejected.
    served.app.state.services.settings.adapt_margin = 0.99
    assert _upload(served, model, other, range(30, 33)) == "rejected"
    r = rest(served, model, x, **other).json()
    assert r["parameters"]["baseline_reason"] == "rejected"
    assert grpc_params(grpc(served, model, x, **other))["baseline_reason"] == "rejected"
    info, _ = stream(served, model, x[0], context=other)
    assert info["parameters"]["baseline_reason"] == "rejected"

    # A retired context: z₀ and "retired"; strict gets the 409 it got before.
    cid = served.contexts[model]
    assert served.client.post(f"/contexts/{cid}/retire",
                              headers=served.writer).status_code == 200
    r = rest(served, model, x, **_labels(model)).json()
    assert r["parameters"]["baseline_reason"] == "retired"
    assert rest(served, model, x, strict=True, **_labels(model)).status_code == 409
    # An id names one row: never replaced by z₀.
    assert rest(served, model, x, context_id=cid).status_code == 409


def test_moving_production_to_a_version_without_the_contexts_needs_readapt_or_force(
        served: Served, backbone_dir: Path) -> None:
    served.app.state.services.settings.adapt_gate = False  # accept whatever the figures
    assert _upload(served, "tiny", {"surface": "steel", "tool": "soft"}, range(40, 43)) == \
        "succeeded"
    upload_version(served.client, served.admin, backbone_dir, name="tiny", alias="staging")
    r = served.client.put("/models/tiny/aliases/production", headers=served.admin,
                          json={"version": 2})
    assert r.status_code == 409
    missing = r.json()["error"]["details"]["missing"]
    assert missing == ["surface=composite,tool=soft", "surface=steel,tool=soft"]
    assert rest(served, "tiny", windows("tiny")).json()["model_version"] == "1"
    # Re-adapt first: steel × soft has stored trials and is rebuilt; composite × soft was
    # seeded without any, so the move is still refused, naming it.
    r = served.client.put("/models/tiny/aliases/production", headers=served.admin,
                          json={"version": 2, "readapt": True})
    assert r.status_code == 409, r.text
    assert r.json()["error"]["details"]["missing"] == ["surface=composite,tool=soft"]
    r = served.client.put("/models/tiny/aliases/production", headers=served.admin,
                          json={"version": 2, "readapt": True, "force": True})
    assert r.status_code == 200, r.text
    assert r.json()["readapted"][0]["status"] == "skipped"
    moved = rest(served, "tiny", windows("tiny"), surface="steel", tool="soft").json()
    assert moved["model_version"] == "2"
    assert moved["parameters"]["context"] == "adapted"
    lost = rest(served, "tiny", windows("tiny"), **SWAB_CONTEXT).json()
    assert lost["parameters"]["baseline_reason"] == "none"
