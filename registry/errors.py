"""The registry's one exception hierarchy; every error carries a stable ``code``.

Its root derives from the project's (``signals.errors.TipforceError``, with ``retryable``)::

    RegistryError                      code
    ├── NotFoundError                  not_found
    ├── ConflictError                  conflict
    │   └── InvalidTransitionError     invalid_transition
    ├── InvalidError                   invalid
    ├── ArtifactIntegrityError         integrity
    ├── ContextModelMismatchError      context_model_mismatch
    ├── AuthenticationError            unauthorized
    └── PermissionDeniedError          forbidden

The HTTP layer maps ``code`` to a status code in one place; tests assert on ``code``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

from signals.errors import TipforceError

if TYPE_CHECKING:
    from signals.schema import SchemaError

__all__ = [
    "ArtifactIntegrityError",
    "AuthenticationError",
    "ConflictError",
    "ContextModelMismatchError",
    "InvalidError",
    "InvalidTransitionError",
    "NotFoundError",
    "PermissionDeniedError",
    "RegistryError",
]


class RegistryError(TipforceError):
    """Base of every error the registry raises on purpose."""

    code: ClassVar[str] = "registry_error"

    def __init__(self, message: str, **details: Any) -> None:
        super().__init__(message)
        self.message = message
        self.details = details

    def to_dict(self) -> dict[str, Any]:
        """Return the error as a JSON-ready mapping (code, message, details)."""
        return {"code": self.code, "message": self.message, "details": self.details}


class NotFoundError(RegistryError):
    """The model, version, alias, context, job, trial or key does not exist."""

    code = "not_found"


class ConflictError(RegistryError):
    """The request clashes with what is stored (duplicate, retired, already revoked)."""

    code = "conflict"


class InvalidTransitionError(ConflictError):
    """A job state change that the state machine does not allow."""

    code = "invalid_transition"


class InvalidError(RegistryError):
    """The input is malformed (bad name, wrong length, unknown scope, ...)."""

    code = "invalid"

    @classmethod
    def from_schema(cls, exc: SchemaError) -> InvalidError:
        """Return a signal schema error as an InvalidError naming the label or channel."""
        details: dict[str, Any] = {"field": exc.field}
        if exc.missing:
            details["missing"] = list(exc.missing)
        if exc.extra:
            details["extra"] = list(exc.extra)
        return cls(str(exc), **details)


class ArtifactIntegrityError(RegistryError):
    """A stored artifact's bytes do not match its sha256; it is refused (fail closed)."""

    code = "integrity"


class ContextModelMismatchError(RegistryError):
    """A context was used with a model version other than the one that produced it."""

    code = "context_model_mismatch"


class AuthenticationError(RegistryError):
    """The API key is missing, malformed, unknown or revoked."""

    code = "unauthorized"


class PermissionDeniedError(RegistryError):
    """The API key is valid but lacks the scope the action needs."""

    code = "forbidden"


#: Every code the registry can raise, for the HTTP layer's mapping table.
ERROR_CODES: tuple[str, ...] = tuple(
    cls.code for cls in (
        NotFoundError, ConflictError, InvalidTransitionError, InvalidError,
        ArtifactIntegrityError, ContextModelMismatchError, AuthenticationError,
        PermissionDeniedError,
    )
)
