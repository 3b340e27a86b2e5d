"""A per-epoch progress bar for training runs (rich), a no-op when disabled."""

from __future__ import annotations

from typing import Any


class EpochBar:
    """A rich progress bar that is a no-op when disabled (tests, quiet runs)."""

    def __init__(self, enabled: bool, label: str, total: int) -> None:
        self.enabled, self.label, self.total = enabled, label, total
        self._progress: Any = None

    def __enter__(self) -> EpochBar:
        if self.enabled:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self._progress = Progress(TextColumn("{task.description}"), BarColumn(),
                                      TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                                      transient=True)
            self._progress.__enter__()
            self._task = self._progress.add_task(self.label, total=self.total, info="")
        return self

    def advance(self, info: str) -> None:
        """Advance one epoch and show ``info``."""
        if self._progress is not None:
            self._progress.update(self._task, advance=1, info=info)

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)
