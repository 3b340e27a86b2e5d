"""What `tipforce demo` reports: one row per shifted regime, the table, the verdict, JSON.

Every figure is measured on simulated data, and the table and verdict say so.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from rich.table import Table


@dataclass(frozen=True)
class RegimeRow:
    """One line of the demo's table (and of its JSON)."""

    surface: str
    tool: str
    decision: str  # "accepted" | "rejected"
    test_rmse_z0: float  # held-out test RMSE [ADC] under the baseline z₀
    test_rmse_adapted: float  # held-out test RMSE [ADC] of what is served after the job
    mode: str  # the fit mode the job chose
    cv_z0: float | None  # the gate's leave-one-trial-out RMSE [ADC] of z₀ ...
    cv_fit: float | None  # ... and of the fit


def _gain(r: RegimeRow) -> str:
    if r.cv_z0 is None or r.cv_fit is None or r.cv_z0 <= 0:
        return "–"
    return f"{100 * (1 - r.cv_fit / r.cv_z0):+.0f}%"


def table(rows: list[RegimeRow]) -> Table:
    """Return the per-regime table (fits 80 columns; simulated data)."""
    from rich import box

    out = Table(title="Adaptation per regime (simulated data; RMSE in ADC)", box=box.SIMPLE,
                show_edge=False, pad_edge=False,
                caption="CV gain: the gate's leave-one-trial-out RMSE of the fit vs z₀ on "
                        "the 5 support trials. Test: held-out trials, z₀ and what is "
                        "served after the job (z₀ again when the gate rejected the fit).")
    for col, right in (("regime", False), ("fit", False), ("CV gain", True), ("gate", False),
                       ("test z₀", True), ("served", True)):
        out.add_column(col, justify="right" if right else "left", no_wrap=True)
    for r in rows:
        served = f"{r.test_rmse_adapted:.1f}"
        if r.decision == "accepted":
            good = r.test_rmse_adapted < r.test_rmse_z0
            served = f"[green]{served}[/green]" if good else f"[red]{served}[/red]"
        out.add_row(f"{r.surface}×{r.tool}", r.mode, _gain(r),
                    r.decision if r.decision == "accepted" else "[yellow]rejected[/yellow]",
                    f"{r.test_rmse_z0:.1f}", served)
    return out


def summary(rows: list[RegimeRow]) -> str:
    """Return the one-line verdict the issue measures (simulated data)."""
    better = sum(r.test_rmse_adapted < r.test_rmse_z0 for r in rows)
    accepted = [r for r in rows if r.decision == "accepted"]
    worse = [f"{r.surface}×{r.tool}" for r in accepted if r.test_rmse_adapted > r.test_rmse_z0]
    return (f"served context beats z₀ on the test trials in {better} of {len(rows)} regimes; "
            f"{len(accepted)} accepted, {len(worse)} of them worse than z₀"
            + (f" ({', '.join(worse)})" if worse else "") + " (simulated data)")


def write_json(rows: list[RegimeRow], path: Path) -> None:
    """Write the table as JSON: ``[{surface, tool, decision, test_rmse_z0, ...}]``."""
    keys = ("surface", "tool", "decision", "test_rmse_z0", "test_rmse_adapted")
    doc = [{k: asdict(r)[k] for k in keys} for r in rows]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2) + "\n")
