"""The project's one error root and its retry rule."""

from __future__ import annotations

import pytest
from sqlalchemy.exc import OperationalError

from app.errors import RateLimitedError, UnavailableError, UploadError
from physics.discrepancy.problem import DiagnosisError
from physics.params import ParameterError
from physics.replay import PatchError
from registry.errors import ERROR_CODES, InvalidError, NotFoundError, RegistryError
from robotio.errors import RobotIOError
from runtime.adapt import AdaptationError
from runtime.artifacts import ArtifactError
from signals import SchemaError, TipforceError, TrialFormatError, retryable


@pytest.mark.parametrize("cls", [RegistryError, SchemaError, TrialFormatError, ArtifactError,
                                 AdaptationError, ParameterError, PatchError, DiagnosisError,
                                 RobotIOError, UploadError])
def test_every_project_error_has_the_one_root(cls: type[Exception]) -> None:
    assert issubclass(cls, TipforceError)


@pytest.mark.parametrize("cls", [SchemaError, TrialFormatError, ArtifactError, AdaptationError,
                                 ParameterError, PatchError, DiagnosisError, RobotIOError])
def test_bad_data_errors_stay_value_errors(cls: type[Exception]) -> None:
    assert issubclass(cls, ValueError)


def test_bad_input_is_not_retried() -> None:
    assert not retryable(InvalidError("bad"))
    assert not retryable(NotFoundError("gone"))
    assert not retryable(UploadError("bad file"))
    assert not retryable(AdaptationError("no labels"))
    assert not retryable(TrialFormatError("bad column"))
    assert not retryable(ValueError("a foreign library's bad input"))


def test_temporary_conditions_are_retried() -> None:
    assert retryable(UnavailableError("database down"))
    assert retryable(RateLimitedError("slow down"))
    assert retryable(OperationalError("select 1", {}, Exception("connection lost")))
    assert retryable(RuntimeError("a killed worker's leftovers"))


def test_no_registry_code_is_retryable() -> None:
    # The registry's own errors are about the request, never about the moment.
    assert ERROR_CODES
    for cls in RegistryError.__subclasses__():
        if cls.__module__ == "registry.errors":
            assert not cls.retryable, cls
