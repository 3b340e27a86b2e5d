"""Plain, frozen entities for models: what services take and return (never ORM rows)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from registry.base import SHA256_RE

VersionStatus = Literal["ready", "archived"]
AliasAction = Literal["set", "rollback", "delete"]


class Entity(BaseModel):
    """Base of the registry's entities: immutable and validated."""

    model_config = ConfigDict(frozen=True, extra="forbid")


class FeatureSpec(Entity):
    """One model input column and its unit."""

    name: str
    unit: str


def default_features() -> tuple[FeatureSpec, ...]:
    """Return the 24 trial-format inputs in order, with their units."""
    from physics.trial import FEATURES, UNITS

    return tuple(FeatureSpec(name=f, unit=UNITS[f]) for f in FEATURES)


class Normalisation(Entity):
    """Input and output normalisation (``training.data.Normalisation.to_dict()``)."""

    x_mean: tuple[float, ...]
    x_std: tuple[float, ...]
    y_mean: float
    y_std: float = Field(gt=0)

    @model_validator(mode="after")
    def _same_length(self) -> Normalisation:
        if len(self.x_mean) != len(self.x_std):
            raise ValueError(
                f"x_mean has {len(self.x_mean)} values but x_std has {len(self.x_std)}")
        if any(s <= 0 for s in self.x_std):
            raise ValueError("every x_std must be > 0")
        return self


class FsrCalibration(Entity):
    """FSR ADC → newton polynomial, highest power first (as numpy.polyfit)."""

    coeffs: tuple[float, ...] = Field(min_length=1)
    rmse_n: float | None = None


class ModelMetadata(Entity):
    """What a caller supplies when registering a version (beside the artifacts)."""

    architecture: str = Field(min_length=1, max_length=64)
    config: dict[str, Any] = Field(default_factory=dict)
    features: tuple[FeatureSpec, ...] = Field(default_factory=default_features)
    window_t: int = Field(ge=1)
    sample_rate_hz: float = Field(default=300.0, gt=0)
    normalisation: Normalisation
    fsr_calibration: FsrCalibration
    d_z: int = Field(ge=0)
    data_digest: str
    metrics: dict[str, float] = Field(default_factory=dict)
    extra: dict[str, Any] = Field(default_factory=dict)
    description: str = ""

    @field_validator("data_digest")
    @classmethod
    def _digest(cls, value: str) -> str:
        if not SHA256_RE.match(value):
            raise ValueError("data_digest must be a lowercase hex sha256 (64 characters)")
        return value

    @model_validator(mode="after")
    def _normalisation_matches_features(self) -> ModelMetadata:
        n = len(self.features)
        if len(self.normalisation.x_mean) != n:
            raise ValueError(
                f"normalisation has {len(self.normalisation.x_mean)} input statistics but the "
                f"model has {n} features")
        return self


class Artifact(Entity):
    """One stored file of a version."""

    role: str
    sha256: str
    size_bytes: int
    filename: str


class ModelVersion(Entity):
    """A registered backbone version with everything needed to serve it."""

    id: int
    name: str
    version: int
    status: VersionStatus
    architecture: str
    config: dict[str, Any]
    features: tuple[FeatureSpec, ...]
    window_t: int
    sample_rate_hz: float
    normalisation: Normalisation
    fsr_calibration: FsrCalibration
    d_z: int
    data_digest: str
    metrics: dict[str, float]
    extra: dict[str, Any]
    description: str
    artifacts: tuple[Artifact, ...]
    aliases: tuple[str, ...]
    created_at: datetime
    created_by: str

    @property
    def ref(self) -> str:
        """Return ``name@version``."""
        return f"{self.name}@{self.version}"

    def artifact(self, role: str = "model") -> Artifact:
        """Return the artifact with this role (``model`` is the ONNX graph)."""
        for art in self.artifacts:
            if art.role == role:
                return art
        from registry.errors import NotFoundError

        roles = ", ".join(a.role for a in self.artifacts) or "none"
        raise NotFoundError(
            f"{self.ref} has no artifact with role {role!r} (it has: {roles})", role=role)


class RegisteredModel(Entity):
    """A model name with its versions count and aliases."""

    id: int
    name: str
    latest_version: int
    aliases: dict[str, int]
    created_at: datetime


class AliasEvent(Entity):
    """One recorded move of an alias."""

    id: int
    name: str
    alias: str
    action: AliasAction
    from_version: int | None
    to_version: int | None
    moved_at: datetime
    moved_by: str
    note: str
