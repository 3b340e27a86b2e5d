"""A served app (HTTP and gRPC) with a swab model and a rig model, each with one context.

``tiny@1`` (swab, production) has a context for composite × soft and ``rig@1`` (the
small schema of tests/app/rig.py, production) one for SHIFTED; helpers ask each protocol
the same question so the tests can compare REST, gRPC and streams.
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

from app.background import free_port, running
from app.main import create_app
from client.stream import open_stream
from registry.artifacts import LocalArtifactStore
from registry.contexts.entities import NewRevision
from registry.contexts.service import add_revision
from registry.db import Database
from registry.models.service import resolve_model
from tests.app.builders import SURFACE, TOOL, WINDOW_T, trial
from tests.app.conftest import _keys, make_settings, register_tiny
from tests.app.rig import SHIFTED, WINDOW, rig_trial, upload_version

SWAB_CONTEXT = {"surface": SURFACE, "tool": TOOL}


@dataclass
class Served:
    """The running service and what was seeded."""

    url: str
    grpc: str
    client: httpx.Client
    app: Any
    db: Database
    admin: dict[str, str]
    writer: dict[str, str]
    reader: dict[str, str]
    contexts: dict[str, int]  # model name → the seeded context's id


def seed(db: Database, ref: str, labels: dict[str, str], lo: float = -0.8) -> int:
    """Record a context revision of ``ref`` for ``labels``; return the context's id."""
    with db.write() as session:
        v = resolve_model(session=session, ref=ref)
        return add_revision(session=session, model_version_id=v.id, labels=labels,
                            new=NewRevision(z=tuple(np.linspace(lo, -lo, v.d_z))),
                            created_by="tests").id


@pytest.fixture(name="served")
def served_app(database: Database, tmp_path: Path, backbone_dir: Path,
           rig_backbone_dir: Path) -> Iterator[Served]:
    """Serve tiny@1 and rig@1 (both production, one context each) over HTTP and gRPC."""
    settings = make_settings(tmp_path, database, grpc_port=free_port())
    register_tiny(database, LocalArtifactStore(settings.registry.artifacts_dir), backbone_dir)
    keys = _keys(database)
    app = create_app(settings, db=database)
    with running(app) as url, httpx.Client(base_url=url, timeout=60) as client:
        upload_version(client, keys["admin"], rig_backbone_dir)
        contexts = {"tiny": seed(database, "tiny@1", SWAB_CONTEXT),
                    "rig": seed(database, "rig@1", SHIFTED)}
        yield Served(url=url, grpc=f"127.0.0.1:{settings.grpc_port}", client=client,
                     app=app, db=database, admin=keys["admin"], writer=keys["write"],
                     reader=keys["read"], contexts=contexts)


def windows(model: str, n: int = 3) -> np.ndarray:
    """Return n full windows of the model's schema (swab: 24 channels, rig: 3)."""
    x = trial(5, "wood", "standard").features() if model == "tiny" else rig_trial(5).features()
    t = WINDOW_T if model == "tiny" else WINDOW
    ends = np.linspace(t, len(x), n).astype(int)
    return np.stack([x[e - t:e] for e in ends]).astype(np.float32)


def body(x: np.ndarray, **parameters: object) -> dict[str, object]:
    """Return an OIP JSON request body."""
    doc: dict[str, object] = {"inputs": [{"name": "window", "shape": list(x.shape),
                                          "datatype": "FP32", "data": x.ravel().tolist()}]}
    if parameters:
        doc["parameters"] = parameters
    return doc


def rest(s: Served, model: str, x: np.ndarray, version: str | None = None,
         **parameters: object) -> httpx.Response:
    """POST an infer request (unversioned unless ``version``)."""
    path = f"/v2/models/{model}" + (f"/versions/{version}" if version else "") + "/infer"
    return s.client.post(path, json=body(x, **parameters))


def grpc(s: Served, model: str, x: np.ndarray, version: str = "",
         **parameters: object) -> Any:
    """Run ModelInfer with tritonclient's gRPC client; return the InferResult."""
    with grpcclient.InferenceServerClient(s.grpc) as c:
        inp = grpcclient.InferInput("window", list(x.shape), "FP32")
        inp.set_data_from_numpy(x)
        return c.infer(model, [inp], model_version=version, parameters=parameters or None)


def stream(s: Served, model: str, samples: np.ndarray, **kwargs: Any
           ) -> tuple[dict[str, Any], np.ndarray]:
    """Open a stream (unversioned unless ``version=``), send samples; return info, estimates."""
    with open_stream(s.url, model, **kwargs) as st:
        est = np.concatenate([st.send(samples[i:i + 20]).newton
                              for i in range(0, len(samples), 20)])
        return dict(st.info), est


def grpc_params(result: Any) -> dict[str, object]:
    """Return a gRPC answer's parameters as plain values."""
    out: dict[str, object] = {}
    for key, value in result.get_response().parameters.items():
        out[key] = getattr(value, value.WhichOneof("parameter_choice"))
    return out
