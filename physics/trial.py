"""The trial format, as the simulator and older code import it (kept for every caller).

The format itself lives in ``signals.trial`` (columns by signal schema) and the swab
layout in ``signals.swab``; this module re-exports both and adds the swab's regime
helpers.

* swab columns in order ``t, q1..q6, dq1..dq6, tau1..tau6, fx, fy, fz, mx, my, mz, fsr``;
  ``fsr`` (ADC counts) may be absent or empty at deployment;
* extra ground-truth columns start with ``gt_`` and are never model inputs;
* metadata (surface, tool, trial id, seed, simulator version, parameters) lives in the
  Parquet key-value metadata under the key ``tipforce``, or for CSV in a sidecar
  ``<name>.json``.
"""

from __future__ import annotations

from signals.schema import GT_PREFIX
from signals.swab import (
    ADC_PER_NEWTON,
    BASELINE,
    COLUMNS,
    FEATURE_GROUPS,
    FEATURES,
    JOINT_POSITIONS,
    JOINT_TORQUES,
    JOINT_VELOCITIES,
    LABEL,
    SAMPLE_RATE_HZ,
    SURFACES,
    SWAB,
    TOOLS,
    UNITS,
    WRENCH,
)
from signals.trial import (
    METADATA_KEY,
    Format,
    Trial,
    TrialFormatError,
    check_columns,
    read_trial,
    sidecar_path,
    write_trial,
)

__all__ = [
    "ADC_PER_NEWTON", "BASELINE", "COLUMNS", "FEATURES", "FEATURE_GROUPS", "GT_PREFIX",
    "JOINT_POSITIONS", "JOINT_TORQUES", "JOINT_VELOCITIES", "LABEL", "METADATA_KEY",
    "SAMPLE_RATE_HZ", "SURFACES", "SWAB", "TOOLS", "UNITS", "WRENCH", "Format", "Trial",
    "TrialFormatError", "check_columns", "check_regime", "read_trial", "regime_name",
    "sidecar_path", "write_trial",
]


def regime_name(surface: str, tool: str) -> str:
    """Return the dataset folder name of a regime, e.g. ``wood__standard``."""
    return f"{surface}__{tool}"


def check_regime(surface: str, tool: str) -> None:
    """Raise ValueError naming the valid choices if surface or tool is unknown."""
    if surface not in SURFACES:
        raise ValueError(f"unknown surface {surface!r}; expected one of {', '.join(SURFACES)}")
    if tool not in TOOLS:
        raise ValueError(f"unknown tool {tool!r}; expected one of {', '.join(TOOLS)}")
