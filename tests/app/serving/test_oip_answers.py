"""The context a request's parameters choose, the outputs it asks for, and the answer's
values and parameters (app/serving/oip.py), REST and gRPC alike."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from app.serving.infer import BASELINE, ContextChoice, InferOutcome
from app.serving.oip import choose_context, outcome_parameters, outcome_values, output_names
from registry.services import ModelVersion
from tests.app.serving.conftest import Registered
from tests.app.serving.oip_cases import refused

SWAB_CONTEXT = {"surface": "steel", "tool": "soft"}


@pytest.mark.parametrize("parameters", [None, {}, {"binary_data_output": True}])
def test_no_context_parameters_choose_the_baseline(parameters: dict[str, object] | None
                                                   ) -> None:
    choice = choose_context(parameters)
    assert choice == ContextChoice(labels=(), context_id=None, strict=False)
    assert choice.baseline


def test_labels_are_kept_in_the_order_given_without_the_protocols_own() -> None:
    choice = choose_context({"tool": "soft", "binary_data_output": False, "surface": "steel"})
    assert choice == ContextChoice(labels=(("tool", "soft"), ("surface", "steel")))


@pytest.mark.parametrize("strict", [True, False])
def test_strict_is_read_and_not_taken_for_a_label(strict: bool) -> None:
    choice = choose_context({**SWAB_CONTEXT, "strict": strict})
    assert choice == ContextChoice(labels=tuple(SWAB_CONTEXT.items()), strict=strict)


@pytest.mark.parametrize("value", ["yes", "true", 1, 0, None])
def test_a_strict_that_is_not_a_boolean_is_refused(value: object) -> None:
    err = refused(choose_context, {"strict": value})
    assert err.message == f"parameter 'strict' must be true or false, got {value!r}"


@pytest.mark.parametrize("cid", [7, "7"])
def test_a_context_id_is_read_as_an_id_not_a_label(cid: object) -> None:
    choice = choose_context({"context_id": cid, "strict": True})
    assert choice == ContextChoice(context_id=7, labels=(), strict=True)


@pytest.mark.parametrize("cid", [0, "x", -1, 2**31, True])
def test_a_context_id_that_names_no_id_is_refused_naming_context_id(cid: object) -> None:
    assert refused(choose_context, {"context_id": cid}).message.startswith("context_id ")


@pytest.mark.parametrize("value", [3, 1.5, True])
def test_a_label_that_is_not_a_string_is_refused_naming_it(value: object) -> None:
    err = refused(choose_context, {"surface": "steel", "tool": value})
    assert err.message == "parameter 'tool' must be a string"


@pytest.mark.parametrize("requested", [None, []])
def test_every_output_is_answered_when_none_is_asked_for(swab: ModelVersion,
                                                         requested: list[str] | None) -> None:
    assert output_names(swab, requested) == ["force_adc", "force_n"]


@pytest.mark.parametrize("requested", [["force_n"], ["force_n", "force_adc"], ["force_adc"]])
def test_the_outputs_asked_for_are_answered_in_that_order(swab: ModelVersion,
                                                          requested: list[str]) -> None:
    assert output_names(swab, tuple(requested)) == requested


def test_an_output_the_version_lacks_is_refused_naming_its_outputs(
        registered: Registered) -> None:
    err = refused(output_names, registered.swab, ["force_n", "grip_force", "x"])
    assert err.message == ("unknown output(s) ['grip_force', 'x']; swab@1's outputs are "
                           "force_adc, force_n")
    assert err.details == {"unknown": ["grip_force", "x"], "outputs": ["force_adc", "force_n"]}
    assert output_names(registered.rig, ["grip_force"]) == ["grip_force"]
    assert refused(output_names, registered.rig, ["force_adc"]).details == {
        "unknown": ["force_adc"], "outputs": ["grip_force"]}


def _outcome(version: ModelVersion, **fields: Any) -> InferOutcome:
    adc = np.array([120.0, 240.0], np.float32)
    return InferOutcome(version=version, context=None, force_adc=adc,
                        force_n=np.array([1.0, 2.0], np.float32), **fields)


def test_a_swab_answer_has_force_adc_and_force_n(swab: ModelVersion) -> None:
    values = outcome_values(_outcome(swab))
    assert list(values) == ["force_adc", "force_n"]
    assert values["force_adc"].tolist() == [120.0, 240.0]
    assert values["force_n"].tolist() == [1.0, 2.0]


def test_another_schemas_answer_is_named_after_its_label(registered: Registered) -> None:
    values = outcome_values(_outcome(registered.rig))
    assert list(values) == ["grip_force"]
    assert values["grip_force"].tolist() == [120.0, 240.0]


def test_the_answer_parameters_say_which_context_and_the_ood_flag(swab: ModelVersion) -> None:
    assert outcome_parameters(_outcome(swab)) == {"context": "baseline",
                                                  "baseline_reason": "requested"}
    ood = {"out_of_distribution": True, "ood_windows": 1, "ood_channels": "fz"}
    assert outcome_parameters(_outcome(swab, chosen=BASELINE, ood=ood)) == {
        "context": "baseline", "baseline_reason": "requested", **ood}
