"""The base of the resource bodies."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class Schema(BaseModel):
    """Base of the resource bodies."""

    model_config = ConfigDict(extra="forbid")
