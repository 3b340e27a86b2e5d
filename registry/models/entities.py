"""Plain, frozen entities for models: what services take and return (never ORM rows)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    field_validator,
    model_validator,
)

from registry.base import SHA256_RE
from signals.schema import SignalSchema
from signals.swab import SWAB

VersionStatus = Literal["ready", "archived"]
AliasAction = Literal["set", "rollback", "delete"]


class Entity(BaseModel):
    """Base of the registry's entities: immutable and validated."""

    model_config = ConfigDict(frozen=True, extra="forbid")


class FeatureSpec(Entity):
    """One model input column and its unit."""

    name: str
    unit: str


def features_of(schema: SignalSchema) -> tuple[FeatureSpec, ...]:
    """Return a signal schema's input channels as feature specs, in model order."""
    return tuple(FeatureSpec(name=c.name, unit=c.unit) for c in schema.channels)


def default_features() -> tuple[FeatureSpec, ...]:
    """Return the swab's 24 trial-format inputs in order, with their units."""
    return features_of(SWAB)


def schema_from_doc(doc: dict[str, Any] | None) -> SignalSchema:
    """Return the schema a version stores (None: the swab's, as before schemas existed)."""
    return SWAB if doc is None else SignalSchema.from_dict(doc)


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
    """What a caller supplies when registering a version (beside the artifacts).

    ``signal_schema`` is ``SignalSchema.to_dict()`` of what the model was trained on (None:
    the swab's); ``features`` and ``sample_rate_hz`` default to the schema's, and
    registration refuses features that are not its channels. ``base_context`` is the regime
    z₀ stands for (empty when the exporter named none).
    """

    architecture: str = Field(min_length=1, max_length=64)
    config: dict[str, Any] = Field(default_factory=dict)
    signal_schema: dict[str, Any] | None = None
    base_context: dict[str, str] = Field(default_factory=dict)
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

    @model_validator(mode="before")
    @classmethod
    def _defaults_from_schema(cls, data: Any) -> Any:
        if not isinstance(data, dict) or ("features" in data and "sample_rate_hz" in data):
            return data
        schema = schema_from_doc(data.get("signal_schema"))  # SchemaError is a ValueError
        data = dict(data)
        data.setdefault("features", [f.model_dump() for f in features_of(schema)])
        data.setdefault("sample_rate_hz", schema.sample_rate_hz)
        return data

    @field_validator("signal_schema")
    @classmethod
    def _schema(cls, value: dict[str, Any] | None) -> dict[str, Any] | None:
        if value is not None:
            SignalSchema.from_dict(value)  # raises SchemaError (a ValueError) naming the fault
        return value

    @field_validator("data_digest")
    @classmethod
    def _digest(cls, value: str) -> str:
        if not SHA256_RE.match(value):
            raise ValueError("data_digest must be a lowercase hex sha256 (64 characters)")
        return value

    @model_validator(mode="after")
    def _base_context_fits(self) -> ModelMetadata:
        if self.base_context:
            self.signals.context(self.base_context, what="base_context")
        return self

    @model_validator(mode="after")
    def _normalisation_matches_features(self) -> ModelMetadata:
        n = len(self.features)
        if len(self.normalisation.x_mean) != n:
            raise ValueError(
                f"normalisation has {len(self.normalisation.x_mean)} input statistics but the "
                f"model has {n} features")
        return self

    @property
    def signals(self) -> SignalSchema:
        """Return the signal schema the version is registered with (the swab's when None)."""
        return schema_from_doc(self.signal_schema)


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
    # SignalSchema.to_dict() (swab versions too) and the regime z₀ stands for.
    signal_schema: dict[str, Any]
    base_context: dict[str, str]
    artifacts: tuple[Artifact, ...]
    aliases: tuple[str, ...]
    created_at: datetime
    created_by: str
    tags: dict[str, str] = Field(default_factory=dict)
    # Parsed once when the entity is built: contexts are checked against it per request.
    _signals: SignalSchema = PrivateAttr()

    def model_post_init(self, context: Any, /) -> None:
        """Parse the stored signal schema once."""
        self._signals = schema_from_doc(self.signal_schema)

    @property
    def signals(self) -> SignalSchema:
        """Return the version's signal schema."""
        return self._signals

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


class VersionDeletion(Entity):
    """What deleting a version removed: the version, its contexts and its jobs."""

    name: str
    version: int
    contexts: int
    jobs: int
    deleted_at: datetime
    deleted_by: str
    note: str = ""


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
