"""The service's one settings class: environment variables with the ``TIPFORCE_`` prefix.

Defaults are safe for a lab workstation: SQLite in the per-user data directory (the
registry's defaults, so the CLI and the server agree), reads open, writes keyed, and
conservative limits on uploads and request rate.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from app.streaming.settings import StreamSettings
from registry.services import (
    RegistryConfig,
    default_data_dir,
    default_database_url,
    normalise_url,
)

JobBackend = Literal["inprocess", "procrastinate"]


class Settings(BaseSettings):
    """Configuration of the HTTP service (``TIPFORCE_<FIELD>`` in the environment)."""

    model_config = SettingsConfigDict(env_prefix="TIPFORCE_", extra="ignore")

    data_dir: Path = Field(default_factory=default_data_dir,
                           description="Artifacts, uploads, model cache and the SQLite file.")
    database_url: str = Field(default="", description="SQLAlchemy URL; empty: SQLite in data_dir.")
    # Where `tipforce calibrate` folders are read from (the dashboard's calibrations page);
    # unset: <data_dir>/calibrations.
    calibrations_dir: Path = Field(
        default_factory=lambda data: Path(data.get("data_dir") or default_data_dir())
        / "calibrations",
        description="Calibration folders (each with a report.json); unset: "
                    "data_dir/calibrations.")
    # Reads (inference, listing) may be open on a lab network; writes always need a key.
    read_requires_key: bool = False
    # Job execution: threads in the server, or procrastinate workers on PostgreSQL.
    jobs: JobBackend = "inprocess"
    job_threads: int = Field(default=1, ge=0, le=8)
    job_poll_s: float = Field(default=1.0, gt=0)
    job_max_attempts: int = Field(default=2, ge=1, le=10)
    # The adaptation gate: a new revision must beat z₀ and the current one by this fraction
    # of cross-validated RMSE to become current (runtime.adapt.adapt_context).
    adapt_margin: float = Field(default=0.03, ge=0.0, lt=1.0)
    # false: measure the same figures but make every fit current (the behaviour before).
    adapt_gate: bool = True
    # Limits.
    max_request_bytes: int = Field(default=64 * 1024 * 1024, ge=1024)
    max_upload_files: int = Field(default=20, ge=1)
    max_rows_per_trial: int = Field(default=200_000, ge=10)
    max_infer_batch: int = Field(default=1024, ge=1)
    max_infer_values: int = Field(default=4_000_000, ge=24)
    rate_limit_per_s: float = Field(default=500.0, ge=0, description="Per client; 0 disables.")
    rate_limit_burst: int = Field(default=1000, ge=1)
    # Per-client budgets (app/budgets.py): a client is a verified key's id or, without
    # one, the peer address. Streams: per key, per anonymous address, all anonymous
    # together (so keyed robots always find a slot), and opens per second per client.
    max_streams_per_key: int = Field(default=1024, ge=1)
    max_streams_per_address: int = Field(default=64, ge=1)
    max_anonymous_streams: int = Field(default=1024, ge=1)
    stream_opens_per_s: float = Field(default=20.0, ge=0, description="Per client; 0: no limit.")
    stream_open_burst: int = Field(default=100, ge=1)
    max_pending_sockets_per_address: int = Field(default=32, ge=1)
    # HTTP requests and gRPC calls running at once, per client: each may hold a body of up
    # to max_request_bytes, so this bounds what one client can make the server hold.
    max_requests_in_flight_per_key: int = Field(default=256, ge=1)
    max_requests_in_flight_per_address: int = Field(default=32, ge=1)
    # Caches: how long a resolved model ref, context or API key is trusted (bounds how
    # stale another replica's change can look here).
    cache_ttl_s: float = Field(default=2.0, ge=0)
    onnx_threads: int = Field(default=1, ge=1, le=16)
    cors_origins: list[str] = Field(default_factory=list)
    # OIP gRPC beside HTTP (`tipforce serve --grpc-port`, default 8001 there); 0: off.
    grpc_port: int = Field(default=0, ge=0, le=65535)
    grpc_host: str = "127.0.0.1"
    # The stream endpoint's limits and timeouts (``TIPFORCE_STREAM_<FIELD>``).
    stream: StreamSettings = Field(default_factory=StreamSettings)

    @field_validator("database_url")
    @classmethod
    def _normalise(cls, value: str) -> str:
        return normalise_url(value) if value else value

    @model_validator(mode="after")
    def _fill_database(self) -> Settings:
        if not self.database_url:
            self.database_url = default_database_url(self.data_dir)
        if self.jobs == "procrastinate" and not self.database_url.startswith("postgresql"):
            raise ValueError("TIPFORCE_JOBS=procrastinate needs a PostgreSQL "
                             "TIPFORCE_DATABASE_URL; use TIPFORCE_JOBS=inprocess with SQLite")
        return self

    @property
    def registry(self) -> RegistryConfig:
        """Return the registry's view of these locations."""
        return RegistryConfig(data_dir=self.data_dir, database_url=self.database_url)

    @property
    def model_cache_dir(self) -> Path:
        """Return where verified artifact sets are unpacked for ONNX Runtime."""
        return self.data_dir / "model-cache"
