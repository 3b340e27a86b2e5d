"""Library entry points: diagnose recordings against a lumped or swab nominal model."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from physics.discrepancy.diagnose import Diagnosis, diagnose_problem
from physics.discrepancy.nominal import lumped_problem, parse_nominal
from physics.discrepancy.problem import DiagnosisError, Recording
from physics.discrepancy.recordings import load_lumped
from physics.discrepancy.select import SelectConfig


def frame_recording(frame: pd.DataFrame, *, name: str, measured: str, motion: str,
                    time_col: str = "t") -> Recording:
    """Make a lumped recording from an in-memory frame."""
    cols = {c: frame[c].to_numpy(dtype=float) for c in frame.columns
            if pd.api.types.is_numeric_dtype(frame[c])}
    return Recording(name=name, t=cols[time_col], y=cols[measured], x=cols[motion], columns=cols)


def diagnose_recordings(recs: Sequence[Recording], nominal: str, *, holdout: float = 0.25,
                        inputs: tuple[str, ...] = (), measured: str = "y", motion: str = "x",
                        config: SelectConfig | None = None) -> Diagnosis:
    """Diagnose loaded recordings against a lumped nominal model."""
    kind, spec = parse_nominal(nominal)
    if kind != "lumped" or spec is None:
        raise DiagnosisError("diagnose_recordings takes a lumped nominal; use diagnose_files "
                             "for --nominal swab")
    prob = lumped_problem(list(recs), spec, holdout=holdout, inputs=inputs, measured=measured,
                          motion=motion)
    prob.spec = nominal
    return diagnose_problem(prob, config)


def diagnose_files(paths: Sequence[str | Path], nominal: str, *, measured: str | None = None,
                   motion: str | None = None, time_col: str | None = None,
                   rate: float | None = None, holdout: float = 0.25,
                   inputs: tuple[str, ...] = (), effects: str | None = None,
                   overrides: dict[str, float] | None = None,
                   config: SelectConfig | None = None) -> Diagnosis:
    """Diagnose recording files against ``lumped[:terms]`` or ``swab``."""
    if not paths:
        raise DiagnosisError("give at least one RECORDING file")
    kind, _ = parse_nominal(nominal)
    if kind == "swab":
        from physics.discrepancy.swab import diagnose_swab

        return diagnose_swab([Path(p) for p in paths], measured=measured or "fsr",
                             holdout=holdout, effects=effects, overrides=overrides or {},
                             config=config)
    if motion is None:
        raise DiagnosisError("--nominal lumped needs --motion COLUMN (the position-like signal)")
    if measured is None:
        raise DiagnosisError("--nominal lumped needs --measured COLUMN (the signal to explain)")
    recs = [load_lumped(p, measured=measured, motion=motion, time_col=time_col, rate=rate)
            for p in paths]
    return diagnose_recordings(recs, nominal, holdout=holdout, inputs=inputs, measured=measured,
                               motion=motion, config=config)
