"""Sim-versus-real discrepancy engine: locate the mismatch, name the missing physics, model it.

``diagnose_files(paths, "lumped:mass,damper,offset", motion=..., measured=...)`` or
``diagnose_files(paths, "swab")`` returns a :class:`Diagnosis`; ``to_report`` turns it into
the ``tipforce.diagnosis/1`` REPORT.json document. See docs/results/discrepancy.md.
"""

from physics.discrepancy.api import diagnose_files, diagnose_recordings, frame_recording
from physics.discrepancy.diagnose import Diagnosis, Finding
from physics.discrepancy.effects import VOCABULARY
from physics.discrepancy.problem import DiagnosisError, Recording
from physics.discrepancy.report import SCHEMA, summary, to_report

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
