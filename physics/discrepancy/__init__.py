"""Sim-versus-real discrepancy engine: locate the mismatch, name the missing physics, model it.

``diagnose_files(paths, "lumped:mass,damper,offset", motion=..., measured=...)`` or
``diagnose_files(paths, "swab")`` returns a :class:`Diagnosis`; ``to_report`` turns it into
the ``tipforce.diagnosis/1`` REPORT.json document. See docs/results/discrepancy.md.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from physics.discrepancy.api import diagnose_files, diagnose_recordings, frame_recording
    from physics.discrepancy.diagnose import Diagnosis, Finding
    from physics.discrepancy.effects import VOCABULARY
    from physics.discrepancy.problem import DiagnosisError, Recording
    from physics.discrepancy.report import SCHEMA, summary, to_report

# Lazy exports (PEP 562): `tipforce --help` imports physics.discrepancy.cli, which runs this
# file; importing the engine here pulled scipy.signal and pandas into every CLI start.
_LAZY = {
    "diagnose_files": "api", "diagnose_recordings": "api", "frame_recording": "api",
    "Diagnosis": "diagnose", "Finding": "diagnose", "VOCABULARY": "effects",
    "DiagnosisError": "problem", "Recording": "problem",
    "SCHEMA": "report", "summary": "report", "to_report": "report",
}


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)

__all__ = [
    "SCHEMA",
    "VOCABULARY",
    "Diagnosis",
    "DiagnosisError",
    "Finding",
    "Recording",
    "diagnose_files",
    "diagnose_recordings",
    "frame_recording",
    "summary",
    "to_report",
]
