"""The OIP server and model metadata (app/serving/oip.py): every field a client reads."""

from __future__ import annotations

from importlib import metadata

import pytest

from app.serving import oip
from registry.errors import NotFoundError
from signals import SWAB
from tests.app.serving.conftest import RIG_BASE, Registered

WINDOW_POLICY = {"rule": "T >= window_t", "max_t": None, "shorter": "refused (400)",
                 "ood_sigma": 10.0}


def test_the_server_version_is_the_installed_package_version() -> None:
    assert oip.server_version() == metadata.version("tipforce")


def test_the_server_version_without_an_installed_package_is_unknown(
        monkeypatch: pytest.MonkeyPatch) -> None:
    def missing(name: str) -> str:
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", missing)
    assert oip.server_version() == "0+unknown"


def test_the_database_is_ready_when_its_schema_is_current(registered: Registered) -> None:
    assert oip.database_ready(registered.plane) is True


def test_a_database_that_fails_to_answer_is_not_ready(registered: Registered,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    def unreachable() -> bool:
        raise OSError("connection refused")

    monkeypatch.setattr(registered.plane.registry, "schema_is_current", unreachable)
    assert oip.database_ready(registered.plane) is False


def test_swab_metadata_names_the_input_outputs_and_every_parameter(
        registered: Registered) -> None:
    meta = oip.model_metadata(registered.plane, "swab", None).model_dump()
    assert meta == {
        "name": "swab", "versions": ["1"], "platform": "onnx_onnxv1",
        "inputs": [{"name": "window", "datatype": "FP32", "shape": [-1, -1, 24]}],
        "outputs": [{"name": "force_adc", "datatype": "FP32", "shape": [-1]},
                    {"name": "force_n", "datatype": "FP32", "shape": [-1]}],
        "parameters": {
            "window_t": 64, "sample_rate_hz": 300.0, "features": list(SWAB.feature_names),
            "aliases": ["production"], "d_z": 4, "signal_schema": "ur5e-swab",
            "channels": [{"name": c.name, "unit": c.unit} for c in SWAB.channels],
            "label": {"name": "fsr", "unit": "ADC counts"},
            "output_units": {"force_adc": "ADC counts", "force_n": "N"},
            "context_labels": ["surface", "tool"],
            "context_parameters": ["surface", "tool", "context_id", "strict"],
            "base_context": {"surface": "wood", "tool": "standard"},
            "window_policy": {**WINDOW_POLICY, "min_t": 64}, "tags": {"owner": "lab"}}}


def test_rig_metadata_states_its_own_schema(registered: Registered) -> None:
    meta = oip.model_metadata(registered.plane, "rig", None).model_dump()
    assert meta == {
        "name": "rig", "versions": ["1"], "platform": "onnx_onnxv1",
        "inputs": [{"name": "window", "datatype": "FP32", "shape": [-1, -1, 3]}],
        "outputs": [{"name": "grip_force", "datatype": "FP32", "shape": [-1]}],
        "parameters": {
            "window_t": 20, "sample_rate_hz": 1000.0,
            "features": ["jaw_angle", "motor_current", "cable_tension"], "aliases": [],
            "d_z": 3, "signal_schema": "test-rig",
            "channels": [{"name": "jaw_angle", "unit": "rad"},
                         {"name": "motor_current", "unit": "A"},
                         {"name": "cable_tension", "unit": "N"}],
            "label": {"name": "grip_force", "unit": "N"},
            "output_units": {"grip_force": "N"},
            "context_labels": ["instrument", "condition"],
            "context_parameters": ["instrument", "condition", "context_id", "strict"],
            "base_context": RIG_BASE, "window_policy": {**WINDOW_POLICY, "min_t": 20},
            "tags": {}}}


@pytest.mark.parametrize("ref", ["1", "production"])
def test_metadata_of_a_version_by_number_or_alias(registered: Registered, ref: str) -> None:
    meta = oip.model_metadata(registered.plane, "swab", ref)
    assert (meta.name, meta.versions) == ("swab", ["1"])


def test_metadata_of_a_version_that_does_not_exist_is_not_found(
        registered: Registered) -> None:
    with pytest.raises(NotFoundError):
        oip.model_metadata(registered.plane, "swab", "7")
