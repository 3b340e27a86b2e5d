"""The job lifecycle: the states an adaptation job passes through and the moves allowed.

States: ``queued → running → succeeded | rejected | failed | cancelled``;
``queued → cancelled``; ``running → queued`` only when a job is retried after its worker
died. ``_transition`` is the one place a job row changes state (and its timestamps).
"""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from registry.errors import InvalidTransitionError
from registry.jobs.orm import AdaptationJobRow

JobState = Literal["queued", "running", "succeeded", "rejected", "failed", "cancelled"]
FINAL_STATES: frozenset[str] = frozenset({"succeeded", "rejected", "failed", "cancelled"})
TRANSITIONS: dict[str, frozenset[str]] = {
    "queued": frozenset({"running", "cancelled"}),
    "running": frozenset({"succeeded", "rejected", "failed", "cancelled", "queued"}),
    "succeeded": frozenset(),
    "rejected": frozenset(),
    "failed": frozenset(),
    "cancelled": frozenset(),
}


def _transition(row: AdaptationJobRow, to: JobState, now: datetime) -> None:
    if to not in TRANSITIONS[row.state]:
        allowed = ", ".join(sorted(TRANSITIONS[row.state])) or "none (it is final)"
        raise InvalidTransitionError(
            f"job {row.id} is {row.state}; it cannot become {to} (allowed: {allowed})",
            job_id=row.id, state=row.state, to=to)
    row.state, row.updated_at = to, now
    if to in FINAL_STATES:
        row.finished_at = now
    elif to == "running":
        row.started_at = row.heartbeat_at = now
        row.attempts += 1
    elif to == "queued":
        row.worker = row.heartbeat_at = None
