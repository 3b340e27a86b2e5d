"""The project's one error root: every error tipforce raises on purpose derives from it.

::

    TipforceError                                  retryable
    ├── registry.errors.RegistryError (a code)     no
    │   ├── app.errors.RateLimitedError            yes (after Retry-After)
    │   └── app.errors.UnavailableError            yes (the database is back shortly)
    └── bad data, each also a ValueError           no
        ├── signals.SchemaError, signals.TrialFormatError
        ├── physics: ParameterError, PatchError, DiagnosisError
        ├── runtime: ArtifactError, AdaptationError
        ├── training.checkpoint.CheckpointError
        └── robotio.errors.RobotIOError

``retryable`` says whether the same call may succeed later unchanged: the job runner retries
on it (``app/jobs/flows.py``). The clients (``client/``) stand apart and keep their own
errors, so that a robot PC installs them alone.
"""

from __future__ import annotations

from typing import ClassVar

__all__ = ["TipforceError", "retryable"]


class TipforceError(Exception):
    """Base of every error the project raises on purpose."""

    #: Whether the same call may succeed later, unchanged (a lost database, a rate limit).
    retryable: ClassVar[bool] = False


def retryable(exc: BaseException) -> bool:
    """Return whether a failed call may succeed when run again unchanged.

    The project's errors say so themselves; a foreign ``ValueError`` (numpy, pandas) is bad
    input too, and anything else (a lost connection, a killed process) is worth another try.
    """
    if isinstance(exc, TipforceError):
        return exc.retryable
    return not isinstance(exc, ValueError)
