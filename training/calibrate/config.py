"""What a calibration is asked for (``CalibrateConfig``) and what it gives (``Calibration``)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from signals.errors import TipforceError


class CalibrationError(TipforceError, ValueError):
    """The recordings or the settings cannot give a calibration (too few, mixed regimes)."""


@dataclass
class CalibrateConfig:
    """What `tipforce calibrate` does; the defaults fit one regime in about 10 min on 2 cores."""

    real_dir: Path
    out: Path
    model: Path  # the served backbone: an exported ONNX artifact set
    k: int = 5  # real support trials
    seed: int = 0  # the support draw and the training seeds
    protocol: str = "paper"  # the served backbone's benchmark protocol
    bench_seed: int = 0  # … and its seed (the paper protocol's shared plan)
    twin: int = 5  # nominal twin trials (the nominal's own spread)
    train_trials: int = 40  # calibrated benchmark
    val_trials: int = 10
    epochs: int = 12  # of each backbone trained (≈ 3 min on 2 cores for 40 trials)
    window: int = 150
    real_only: bool = True  # train the K-trial baseline as well
    nominal_mix: bool = False  # ablation: the calibrated rows' recipe on the nominal simulator

    def record(self) -> dict[str, Any]:
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(self).items()}


@dataclass
class Calibration:
    """A finished calibration: the simulator's, the rows and where the files are."""

    config: CalibrateConfig
    simulator: Any  # physics.discrepancy.calibrate.SimulatorCalibration
    rows: list[Any]  # estimators.Scored
    support: list[str]
    test: list[str]
    seconds: dict[str, float] = field(default_factory=dict)
    training: dict[str, Any] = field(default_factory=dict)
