"""The trial format round-trips through Parquet and CSV and rejects malformed files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from physics.trial import COLUMNS, Trial, TrialFormatError, read_trial, write_trial


def make_trial(n: int = 30) -> Trial:
    rng = np.random.default_rng(0)
    frame = pd.DataFrame(rng.normal(size=(n, len(COLUMNS))), columns=list(COLUMNS))
    frame["t"] = np.arange(n) / 300.0
    frame["gt_tip_force"] = rng.normal(size=n)
    return Trial(frame=frame, meta={"surface": "wood", "tool": "standard", "seed": 3})


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_round_trip_keeps_columns_values_and_metadata(tmp_path: Path, suffix: str) -> None:
    trial = make_trial()
    path = write_trial(trial, tmp_path / f"trial_0000{suffix}")
    back = read_trial(path)
    assert list(back.frame.columns) == [*COLUMNS, "gt_tip_force"]
    np.testing.assert_allclose(back.frame.to_numpy(), trial.frame.to_numpy(), rtol=1e-8)
    assert back.meta == trial.meta
    assert back.features().shape == (30, 24)


def test_parquet_bytes_are_deterministic(tmp_path: Path) -> None:
    a = write_trial(make_trial(), tmp_path / "a.parquet").read_bytes()
    b = write_trial(make_trial(), tmp_path / "b.parquet").read_bytes()
    assert a == b


def test_misordered_columns_are_named(tmp_path: Path) -> None:
    trial = make_trial()
    cols = list(trial.frame.columns)
    cols[1], cols[2] = cols[2], cols[1]
    trial.frame.loc[:, cols].to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(TrialFormatError, match=r"column 2 is 'q2', expected 'q1'"):
        read_trial(tmp_path / "bad.csv")


def test_unknown_extra_column_is_refused(tmp_path: Path) -> None:
    trial = make_trial()
    trial.frame["temperature"] = 1.0
    trial.frame.to_csv(tmp_path / "extra.csv", index=False)
    with pytest.raises(TrialFormatError, match="temperature"):
        read_trial(tmp_path / "extra.csv")
