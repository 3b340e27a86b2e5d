"""Strict inputs with clear errors, swab and rig (issue 31): the input's name, T against the
version's declared window (its window_policy in the metadata), and an out-of-distribution
flag, not a refusal, for values far outside the training data; REST and gRPC alike.
"""

from __future__ import annotations

import numpy as np
import pytest
from tritonclient.utils import InferenceServerException

from app.serving.inputs import OOD_SIGMA
from tests.app.served import (
    Served,
    grpc,
    grpc_params,
    rest,
    served_app,  # noqa: F401  (the fixture `served`)
    windows,
)

WINDOW = {"tiny": 64, "rig": 20}


@pytest.mark.parametrize("model", ["tiny", "rig"])
def test_the_input_is_named_window(served: Served, model: str) -> None:
    x = windows(model, 1)
    doc = {"inputs": [{"name": "x", "shape": list(x.shape), "datatype": "FP32",
                       "data": x.ravel().tolist()}]}
    r = served.client.post(f"/v2/models/{model}/infer", json=doc)
    assert r.status_code == 400
    assert "unknown input 'x'" in r.json()["error"]
    assert "'window'" in r.json()["error"]


@pytest.mark.parametrize("model", ["tiny", "rig"])
def test_windows_shorter_than_the_declared_window_are_refused(served: Served,
                                                              model: str) -> None:
    t = WINDOW[model]
    meta = served.client.get(f"/v2/models/{model}").json()["parameters"]
    assert meta["window_t"] == t
    assert meta["window_policy"]["rule"] == "T >= window_t"
    assert meta["window_policy"]["min_t"] == t
    x = windows(model, 2)
    short = np.ascontiguousarray(x[:, -10:])
    r = rest(served, model, short)
    assert r.status_code == 400
    assert "T=10 samples" in r.json()["error"]
    assert f"a window of {t} samples" in r.json()["error"]
    with pytest.raises(InferenceServerException) as err:
        grpc(served, model, short)
    assert err.value.status() == "StatusCode.INVALID_ARGUMENT"
    assert f"window of {t}" in (err.value.message() or "")
    longer = np.concatenate([x, x], axis=1)  # more history is fine
    assert rest(served, model, longer).status_code == 200


@pytest.mark.parametrize("model", ["tiny", "rig"])
def test_values_far_outside_the_training_data_are_flagged_not_refused(served: Served,
                                                                     model: str) -> None:
    x = windows(model, 3)
    ok = rest(served, model, x).json()
    assert ok["parameters"]["out_of_distribution"] is False
    far = x.copy()
    far[1, -5:, 1] = 1e30  # one channel of one window, as the user sent
    r = rest(served, model, far)
    assert r.status_code == 200
    p = r.json()["parameters"]
    assert p["out_of_distribution"] is True
    assert p["ood_windows"] == 1
    channel = served.client.get(f"/v2/models/{model}").json()["parameters"]["features"][1]
    assert p["ood_channels"] == channel
    assert p["ood_max_sigma"] > OOD_SIGMA
    g = grpc_params(grpc(served, model, far))
    assert g["out_of_distribution"] is True
    assert g["ood_channels"] == channel
