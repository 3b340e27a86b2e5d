"""A small non-swab signal schema and trials of it, shared by the signals tests."""

from __future__ import annotations

import numpy as np
import pandas as pd

from signals.schema import Channel, SignalSchema
from signals.trial import Trial

RIG = SignalSchema(
    name="rig",
    channels=(Channel("u", "V", "drive"), Channel("v", "V", "drive"),
              Channel("w", "A", "sense")),
    label=Channel("force", "N", description="the load cell"),
    sample_rate_hz=100.0,
    context_labels=("robot", "peg"),
    description="a test rig",
)


def rig_trial(n: int = 20, *, robot: str = "ur5", peg: str = "p1", seed: int = 0,
              label: bool = True) -> Trial:
    """Return a trial of RIG with known values: u = i, v = 2i, w = -i, force = i / 10."""
    i = np.arange(n, dtype=np.float64)
    cols: dict[str, np.ndarray] = {"t": i / RIG.sample_rate_hz, "u": i, "v": 2 * i, "w": -i}
    if label:
        cols["force"] = i / 10
    cols["gt_truth"] = i + 0.5
    frame = pd.DataFrame(cols)
    meta = {"signal_schema": RIG.to_dict(), "context": {"robot": robot, "peg": peg},
            "seed": seed}
    return Trial(frame=frame, meta=meta)
