"""Builders for the service tests of a version of another signal schema than the swab's.

``RIG`` is a small made-up instrument rig (three channels, a torque label, two context
labels with mixed-case values); its trials are synthetic (a lagged, context-scaled
function of the cable tension), and its backbone is trained the way a user trains one
(``train_film`` with a one-epoch budget, then ``export_film``), in a few seconds.
"""

from __future__ import annotations

import io
import tempfile
from pathlib import Path

import httpx
import numpy as np
import pandas as pd

from runtime.artifacts import SPEC_FILE, load_spec
from signals import Channel, SignalSchema, Trial, write_trial
from signals.dataset import entry_for, file_digest, write_manifest
from signals.trial import CONTEXT_META, SCHEMA_META

RIG = SignalSchema(
    name="test-rig",
    channels=(Channel("jaw_angle", "rad", "kinematics"), Channel("motor_current", "A", "motor"),
              Channel("cable_tension", "N", "motor")),
    label=Channel("grip_torque", "mN·m"), sample_rate_hz=100.0,
    context_labels=("instrument", "condition"))
BASE = {"instrument": "Tool_A", "condition": "Base"}
SHIFTED = {"instrument": "Tool_A", "condition": "Pitch_2"}
KEY_SHIFTED = "instrument=Tool_A,condition=Pitch_2"  # SHIFTED as the canonical key
WINDOW = 20
N_SAMPLES = 400
#: Label gain and lag per condition: the shifted one is stiffer and faster.
REGIMES = {"Base": (1.0, 6.0), "Pitch_2": (1.6, 3.0)}


def rig_trial(seed: int, context: dict[str, str] | None = None, n: int = N_SAMPLES) -> Trial:
    """Return a synthetic rig trial of a regime (its schema and context in the metadata)."""
    context = dict(context or SHIFTED)
    gain, tau = REGIMES[context["condition"]]
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RIG.sample_rate_hz
    angle = 0.5 * np.sin(2 * np.pi * rng.uniform(0.2, 0.6) * t + rng.uniform(0, 6))
    current = 0.3 * np.cos(2 * np.pi * rng.uniform(0.2, 0.6) * t) + 0.02 * rng.normal(size=n)
    tension = np.clip(np.sin(np.pi * t / t[-1]) * rng.uniform(2, 6), 0, None)
    lag = np.zeros(n)
    for i in range(1, n):  # first-order lag: a history dependence the LSTM must carry
        lag[i] = lag[i - 1] + (tension[i] - lag[i - 1]) / tau
    frame = pd.DataFrame({"t": t, "jaw_angle": angle, "motor_current": current,
                          "cable_tension": tension,
                          "grip_torque": 40.0 * gain * lag + rng.normal(scale=0.5, size=n)})
    return Trial(frame=frame, meta={SCHEMA_META: RIG.to_dict(), CONTEXT_META: context,
                                    "seed": seed})


def rig_bytes(trial: Trial, fmt: str = "parquet") -> bytes:
    """Return a rig trial file's bytes (Parquet with its metadata, or a bare CSV)."""
    if fmt == "csv":
        buf = io.StringIO()
        trial.frame.to_csv(buf, index=False, float_format="%.9g", lineterminator="\n")
        return buf.getvalue().encode()
    with tempfile.TemporaryDirectory() as tmp:
        return write_trial(trial, Path(tmp) / "trial.parquet").read_bytes()


def write_rig_dataset(root: Path) -> Path:
    """Write a small rig dataset: the base regime's train/val, the shifted one's support."""
    entries = []
    seed = 0
    for context, splits in ((BASE, {"train": 4, "val": 2}), (SHIFTED, {"support": 3})):
        for split, count in splits.items():
            for _ in range(count):
                rel = f"{RIG.regime_name(context)}/trial_{seed:04d}.parquet"
                path = write_trial(rig_trial(seed, context), root / rel)
                entries.append(entry_for(file=rel, context=context, split=split, seed=seed,
                                         sha256=file_digest(path), schema=RIG))
                seed += 1
    write_manifest(root, entries, {"generator": "tests/app/rig.py (synthetic)"}, schema=RIG)
    return root


def export_rig_backbone(out: Path) -> Path:
    """Train a rig backbone for one epoch (as `tipforce train` would) and export it."""
    from training.tables.table4_cli import export_film, train_film

    with tempfile.TemporaryDirectory() as tmp:
        data = write_rig_dataset(Path(tmp) / "data")
        checkpoint = train_film(data=data, out=Path(tmp) / "rig.pt", max_epochs=1, overrides={
            "windows_per_epoch": 64, "T": WINDOW, "labels_per_window": 10,
            "window_batch": 16})
        export_film(checkpoint, out, window=WINDOW)
    return out


def upload_version(client: httpx.Client, admin: dict[str, str], backbone: Path,
                   name: str = "rig", alias: str = "production") -> dict[str, object]:
    """Register an exported folder through ``POST /models/{name}/versions``; return it."""
    spec = load_spec(backbone)
    names = [SPEC_FILE, spec.head_file, *(g.file for g in spec.graphs.values())]
    files = [("files", (n, (backbone / n).read_bytes(), "application/octet-stream"))
             for n in names]
    r = client.post(f"/models/{name}/versions", headers=admin, files=files,
                    data={"alias": alias, "metadata": "{}"})
    assert r.status_code == 201, r.text
    body: dict[str, object] = r.json()
    return body
