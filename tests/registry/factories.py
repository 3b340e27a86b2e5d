"""Builders for registry tests: metadata, tiny real ONNX graphs, versions, contexts."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from registry.artifacts import ArtifactStore
from registry.contexts.entities import Context, NewRevision
from registry.contexts.service import add_revision
from registry.db import Database
from registry.models.entities import ModelMetadata, ModelVersion
from registry.models.service import register_model_version
from signals import SWAB, Channel, SignalSchema

N_FEATURES = 24


def digest_of(text: str) -> str:
    """Return the sha256 hex of a string (a stand-in data or trial digest)."""
    return hashlib.sha256(text.encode()).hexdigest()


def onnx_bytes(scale: float = 1.0) -> bytes:
    """Return a small real ONNX graph (y = x * scale), distinct per scale."""
    try:
        from onnx import TensorProto, helper
    except ImportError:  # onnx comes with the train extra; the registry only hashes bytes
        return f"fake onnx graph, scale {scale!r}".encode()

    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, ["B", "T", N_FEATURES])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, ["B", "T", N_FEATURES])
    k = helper.make_tensor("k", TensorProto.FLOAT, [1], [scale])
    graph = helper.make_graph([helper.make_node("Mul", ["x", "k"], ["y"])], "fake", [x], [y],
                              initializer=[k])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    return bytes(model.SerializeToString())


def metadata(**overrides: Any) -> ModelMetadata:
    """Return valid model metadata; keyword arguments replace fields."""
    fields: dict[str, Any] = {
        "architecture": "lstm_film",
        "config": {"hidden": 64, "head_hidden": 32},
        "window_t": 64,
        "sample_rate_hz": 300.0,
        "normalisation": {"x_mean": [0.0] * N_FEATURES, "x_std": [1.0] * N_FEATURES,
                          "y_mean": 100.0, "y_std": 50.0},
        "fsr_calibration": {"coeffs": [0.0, 0.0, 0.0, 0.0, 0.0083, 0.0], "rmse_n": 0.05},
        "d_z": 4,
        "data_digest": digest_of("manifest"),
        "metrics": {"val_rmse_adc": 12.5},
    }
    fields.update(overrides)
    return ModelMetadata.model_validate(fields)


def make_version(db: Database, store: ArtifactStore, name: str = "tipforce-lstm",
                 scale: float = 1.0, **meta: Any) -> ModelVersion:
    """Register a version in its own transaction and return it."""
    with db.write() as session:
        return register_model_version(session=session, store=store, name=name,
                                      artifacts={"model": onnx_bytes(scale)},
                                      metadata=metadata(**meta), created_by="tester")


def make_context(db: Database, version: ModelVersion, surface: str = "steel",
                 tool: str = "soft", z: tuple[float, ...] | None = None,
                 **fields: Any) -> Context:
    """Record a context revision in its own transaction and return the context."""
    z = z if z is not None else tuple(0.1 * i for i in range(version.d_z))
    with db.write() as session:
        return add_revision(session=session, model_version_id=version.id, surface=surface,
                            tool=tool, new=NewRevision(z=z, **fields), created_by="tester")


#: A non-swab schema for the tests: three channels, a regime named by two labels.
RIG = SignalSchema(
    name="test-rig",
    channels=(Channel("jaw_angle", "rad", "kinematics"), Channel("motor_current", "A", "motor"),
              Channel("cable_tension", "N", "motor")),
    label=Channel("grip_force", "N"), sample_rate_hz=1000.0,
    context_labels=("instrument", "condition"))


def write_bundle(root: Path, *, schema: SignalSchema | None = None,
                 base_context: dict[str, str] | None = None, d_z: int = 4, window: int = 64,
                 seed: str = "a") -> Path:
    """Write an exported artifact set (``artifacts.json`` and stand-in files) and return it.

    ``schema`` None writes a swab-era set (no ``signal_schema``); the graphs are bytes the
    registry only hashes, distinct per ``seed``.
    """
    from runtime.artifacts import SPEC_FILE, ArtifactSet, StateNames, graph_specs, state_pairs

    n = len((schema or SWAB).channels)
    names = StateNames()
    specs = graph_specs(names, n_features=n, d_z=d_z, d_h=8, d_r=8, hidden=8)
    root.mkdir(parents=True, exist_ok=True)
    for key, spec in specs.items():
        data = f"graph {key} of bundle {seed}".encode()
        (root / spec.file).write_bytes(data)
        spec.sha256 = hashlib.sha256(data).hexdigest()
    head = f"film head of bundle {seed}".encode()
    art = ArtifactSet(
        graphs=specs, state_pairs=state_pairs(names), n_features=n,
        feature_names=list((schema or SWAB).feature_names), window=window, d_z=d_z, d_h=8,
        d_readout=8, hidden=8, z0=[0.0] * d_z,
        normalisation={"x_mean": [0.0] * n, "x_std": [1.0] * n, "y_mean": 1.0, "y_std": 2.0},
        head_sha256=hashlib.sha256(head).hexdigest(),
        source={"arch": "lstm_film", "data_digest": digest_of(f"data {seed}")},
        signal_schema=None if schema is None else schema.to_dict(),
        base_context=dict(base_context or {}))
    (root / art.head_file).write_bytes(head)
    (root / SPEC_FILE).write_text(art.to_json())
    return root


def register_bundle(db: Database, store: ArtifactStore, root: Path,
                    name: str = "rig-lstm") -> ModelVersion:
    """Register an artifact set folder as the model's next version and return it."""
    from registry.services import Bundle, Registry

    return Registry(db, store).register_version(name=name, bundle=Bundle.from_dir(root),
                                                created_by="tester")


def add_context(db: Database, version: ModelVersion, labels: dict[str, str],
                z: tuple[float, ...] | None = None, **fields: Any) -> Context:
    """Record a revision of the context with these labels and return the context."""
    z = z if z is not None else tuple(0.1 * i for i in range(version.d_z))
    with db.write() as session:
        return add_revision(session=session, model_version_id=version.id, labels=labels,
                            new=NewRevision(z=z, **fields), created_by="tester")
