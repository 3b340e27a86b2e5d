"""Derivatives are chosen per recording, and every candidate is also run from the input alone.

Two recordings of one hardening spring (simulated): a lightly damped oscillator driven by
broadband force, whose sampled displacement makes smoothed derivatives biased (it needs
the prefilter), and the same spring driven slowly along a known displacement (smoothed
derivatives are sound). Diagnosed together, each keeps its own estimate.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from physics.discrepancy.api import diagnose_recordings, frame_recording
from physics.discrepancy.report import to_report
from physics.discrepancy.suite2 import ISSUE_CASES, simulate2

NOMINAL = "lumped:mass,damper,spring,offset"


def _slow(fs: float = 100.0, T: float = 30.0) -> pd.DataFrame:
    rng = np.random.default_rng(3)
    t = np.arange(round(T * fs)) / fs
    x = 0.02 * np.sin(2 * np.pi * 0.4 * t) + 0.01 * np.sin(2 * np.pi * 0.9 * t + 1.0)
    v, a = np.gradient(x, t), np.gradient(np.gradient(x, t), t)
    k = (2 * np.pi * 10.0) ** 2
    force = a + 2 * 0.02 * np.sqrt(k) * v + k * x + 0.3 * k * x**3 / 0.015**2
    return pd.DataFrame({"t": t, "x": x, "force": force + rng.normal(0, 0.01 * force.std(),
                                                                     len(t))})


def test_each_recording_keeps_its_own_derivatives() -> None:
    rec = simulate2(ISSUE_CASES["hardening oscillator"])
    a = frame_recording(rec.frame, name="oscillator.csv", measured="force", motion="x")
    b = frame_recording(_slow(), name="slow.csv", measured="force", motion="x")
    d = diagnose_recordings([a, b], NOMINAL, measured="force", motion="x")
    per_file = {f["file"]: f["method"] for f in d.derivatives["per_file"]}  # type: ignore[union-attr]
    assert per_file == {"oscillator.csv": "prefilter", "slow.csv": "savgol"}, d.derivatives
    assert d.derivatives["method"] == "mixed"
    assert d.findings[0].effect == "nonlinear_stiffness", [f.effect for f in d.findings]
    report = to_report(d)
    assert report["model"]["built"]["cutoffs_hz"][1] is None
    step = report["scoring"][0]
    assert step["free_run_holdout_rmse"], step
    assert all(np.isfinite(v) for v in step["free_run_holdout_rmse"].values())
    assert step["decided_by"] in ("equation error", "equation error and free run", "free run")
