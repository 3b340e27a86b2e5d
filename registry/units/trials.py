"""The units of work on support trials: store once by digest, look up, load verified."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from registry.trials.service import (
    SupportTrial,
    find_support_trials,
    get_support_trial,
    list_support_trials,
    load_support_trial,
    store_support_trial,
)
from registry.units.base import UnitOfWork


class TrialUnits(UnitOfWork):
    """Store, find, list and load support trial files."""

    def store_support_trial(self, *, data: bytes, filename: str, uploaded_by: str,
                            labels: Mapping[str, str] | None = None,
                            surface: str | None = None, tool: str | None = None,
                            n_rows: int | None = None,
                            meta: dict[str, Any] | None = None) -> SupportTrial:
        """Store an uploaded trial file once by digest (a re-upload returns the first)."""
        with self._write("trials") as session:
            return store_support_trial(session=session, store=self.store, data=data,
                                       filename=filename, labels=labels, surface=surface,
                                       tool=tool, uploaded_by=uploaded_by, n_rows=n_rows,
                                       meta=meta)

    def get_support_trial(self, digest: str) -> SupportTrial:
        """Return a stored trial's record by digest."""
        with self._read() as session:
            return get_support_trial(session=session, digest=digest)

    def find_support_trials(self, digests: Iterable[str]) -> dict[str, SupportTrial]:
        """Return the stored records among these digests (missing ones absent)."""
        with self._read() as session:
            return find_support_trials(session=session, digests=digests)

    def list_support_trials(self, *, labels: Mapping[str, str] | None = None,
                            surface: str | None = None,
                            tool: str | None = None) -> list[SupportTrial]:
        """Return stored trials, newest first, optionally with some labels (e.g. a surface)."""
        with self._read() as session:
            return list_support_trials(session=session, labels=labels, surface=surface,
                                       tool=tool)

    def load_support_trial(self, digest: str) -> bytes:
        """Return a stored trial's bytes, verified against its digest."""
        with self._read() as session:
            return load_support_trial(session=session, store=self.store, digest=digest)
