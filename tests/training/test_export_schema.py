"""Export of a model of another schema than the swab's: artifacts.json and every ONNX graph name
the schema, its channels and the base context; an ablated model names just its inputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch

from runtime.artifacts import load_spec
from signals.schema import Channel, SignalSchema
from signals.swab import SWAB
from training.data import Normalisation
from training.export import export_artifacts
from training.film import FiLMConfig, FiLMModel
from training.models.lstm import LSTMConfig, LSTMModel

SCHEMA = SignalSchema(
    name="rig",
    channels=(Channel("u", "V", "drive"), Channel("v", "rad/s", "motion"),
              Channel("w", "A", "sense")),
    label=Channel("force", "N", description="load cell"),
    sample_rate_hz=50.0,
    context_labels=("robot", "peg"),
)
BASE = {"robot": "ur5", "peg": "p1"}


def small_model(n_features: int, seed: int = 0) -> FiLMModel:
    torch.manual_seed(seed)
    return FiLMModel(LSTMModel(LSTMConfig(n_features=n_features, hidden=8, head_hidden=4)),
                     FiLMConfig(d_z=4, d_h=16, hidden=8)).eval()


def small_norm(n_features: int) -> Normalisation:
    rng = np.random.default_rng(n_features)
    return Normalisation(rng.normal(size=n_features).astype(np.float32),
                         rng.uniform(0.5, 2.0, size=n_features).astype(np.float32), 3.0, 2.0)


def graph_meta(path: Path) -> dict[str, str]:
    return {p.key: p.value for p in onnx.load(str(path)).metadata_props}


@pytest.fixture(scope="module")
def rig_export(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("rig")
    export_artifacts(small_model(3), small_norm(3), root, window=20,
                     feature_names=SCHEMA.feature_names, schema=SCHEMA, base_context=BASE)
    return root


def test_artifacts_json_names_schema_and_base_context(rig_export: Path) -> None:
    doc = json.loads((rig_export / "artifacts.json").read_text())
    assert doc["signal_schema"] == SCHEMA.to_dict()
    assert doc["base_context"] == BASE
    assert doc["feature_names"] == ["u", "v", "w"]
    assert doc["n_features"] == 3
    spec = load_spec(rig_export)
    assert spec.signals == SCHEMA
    assert spec.signals.label == Channel("force", "N", description="load cell")
    assert spec.base_context == BASE


def test_every_graph_names_the_channels(rig_export: Path) -> None:
    spec = load_spec(rig_export)
    assert len(spec.graphs) >= 4
    for graph in spec.graphs.values():
        meta = graph_meta(rig_export / graph.file)
        assert json.loads(meta["tipforce.channels"]) == ["u", "v", "w"], graph.file
        assert meta["tipforce.signal_schema"] == "rig"
        assert json.loads(meta["tipforce.label"]) == {"name": "force", "unit": "N",
                                                      "description": "load cell"}


def test_ablated_model_writes_a_schema_of_its_inputs(tmp_path: Path) -> None:
    export_artifacts(small_model(2), small_norm(2), tmp_path, window=20,
                     feature_names=["u", "w"], schema=SCHEMA, base_context=BASE)
    sig = load_spec(tmp_path).signals
    assert sig.feature_names == ("u", "w")
    assert sig.channels == (SCHEMA.channel("u"), SCHEMA.channel("w"))
    assert (sig.name, sig.label, sig.sample_rate_hz, sig.context_labels) == (
        "rig", SCHEMA.label, 50.0, ("robot", "peg"))
    for graph in load_spec(tmp_path).graphs.values():
        assert json.loads(graph_meta(tmp_path / graph.file)["tipforce.channels"]) == ["u", "w"]


def test_unknown_feature_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"^feature\(s\) \['q1'\] are not channels of schema "
                                         r"'rig'$"):
        export_artifacts(small_model(2), small_norm(2), tmp_path, window=20,
                         feature_names=["u", "q1"], schema=SCHEMA)
    assert not (tmp_path / "artifacts.json").exists()


def test_swab_export_writes_a_null_schema(tmp_path: Path) -> None:
    export_artifacts(small_model(24), small_norm(24), tmp_path, window=20)
    doc = json.loads((tmp_path / "artifacts.json").read_text())
    assert doc["signal_schema"] is None
    assert doc["base_context"] == {}
    spec = load_spec(tmp_path)
    assert spec.signals == SWAB
    meta = graph_meta(tmp_path / spec.graphs["window"].file)
    assert json.loads(meta["tipforce.channels"]) == list(SWAB.feature_names)
    assert meta["tipforce.signal_schema"] == "ur5e-swab"


def test_export_without_feature_names_lists_the_schema_channels(tmp_path: Path) -> None:
    # The graphs name the schema's channels; artifacts.json must list the same inputs (an
    # empty list reads as the swab's 24 features in runtime.adapt.support.encode_each).
    export_artifacts(small_model(3), small_norm(3), tmp_path, window=20, schema=SCHEMA)
    spec = load_spec(tmp_path)
    assert json.loads(graph_meta(tmp_path / spec.graphs["window"].file)["tipforce.channels"]
                      ) == ["u", "v", "w"]
    assert spec.feature_names == ["u", "v", "w"]
