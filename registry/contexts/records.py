"""The adaptation's typed records, as the context bank and the jobs store them (JSON).

``Readout`` is a context's own readout (mode z+readout); ``Validation`` the gate's
leave-one-trial-out figures (``runtime.adapt.Validation``). Both read every row written
before they existed: the stored JSON is the same (``to_json``), keys a later version adds
are kept, and figures an older one did not store take their defaults.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, SerializerFunctionWrapHandler, model_serializer

__all__ = ["Readout", "Validation"]


class _Record(BaseModel):
    # Unknown keys are kept (a row of a later version reads and writes back unchanged).
    model_config = ConfigDict(frozen=True, extra="allow", populate_by_name=True)


class Readout(_Record):
    """A context's own linear readout, ``y = w · h + b`` (label unit), and its interval."""

    w: tuple[float, ...]
    b: float
    # The conformal interval's half-width [label unit], when the revision stores one.
    interval_adc: float | None = None

    def to_json(self) -> dict[str, Any]:
        """Return the readout as stored (``{"w": [...], "b": ...}``, the interval if any)."""
        return self.model_dump(mode="json", exclude_none=True)


class Validation(_Record):
    """Leave-one-trial-out RMSE (label unit) of each candidate, as the gate measured it.

    ``z0``: nothing fitted; ``current``: the revision served before (None: none);
    ``z`` and ``z_readout`` (stored as ``z+readout``): the K-fold fits; ``folds`` and
    ``margin`` the gate's; ``current_trials`` and ``new_on_current_trials`` the like-for-like
    comparison with the current revision.
    """

    z0: float
    current: float | None = None
    z: float | None = None
    z_readout: float | None = Field(default=None, alias="z+readout")
    folds: int
    margin: float
    current_trials: int = 0
    new_on_current_trials: float | None = None

    @model_serializer(mode="wrap")
    def _stored_keys(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        # Always the stored key ``z+readout``, whoever dumps it (the CLI's JSON, the API).
        out: dict[str, Any] = handler(self)
        return {("z+readout" if k == "z_readout" else k): v for k, v in out.items()}

    def of(self, mode: str) -> float | None:
        """Return the cross-validated RMSE of a fit mode (``z`` or ``z+readout``)."""
        return self.z if mode == "z" else self.z_readout if mode == "z+readout" else None

    def to_json(self) -> dict[str, Any]:
        """Return the figures as stored with the job and the revision."""
        return self.model_dump(mode="json")
