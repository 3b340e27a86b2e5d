"""Checkpoints: plain dicts that rebuild the same model; clear errors otherwise."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from training.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from training.data import Normalisation
from training.models import build_model
from training.models.tcn import TCNConfig


@pytest.mark.parametrize("arch", ["lstm", "tcn", "transformer"])
def test_round_trip_gives_identical_predictions(tmp_path: Path, arch: str) -> None:
    torch.manual_seed(0)
    model = build_model(arch).eval()
    norm = Normalisation.fit([torch.randn(50, 24).numpy()], [torch.randn(50).numpy()])
    path = save_checkpoint(tmp_path / "m.pt", model=model, arch=arch, config=model.config,
                           normalisation=norm, features=[f"f{i}" for i in range(24)], T=100,
                           data_digest="abc", metrics={"rmse": 1.0})
    raw = torch.load(path, weights_only=True)  # no pickled module inside
    assert {"state_dict", "config", "arch", "normalisation", "features", "T", "data_digest",
            "code_version"} <= set(raw)
    ck = load_checkpoint(path)
    x = torch.randn(2, 100, 24)
    with torch.no_grad():
        torch.testing.assert_close(ck.model(x), model(x))
    assert ck.T == 100
    assert ck.data_digest == "abc"
    assert ck.extra["metrics"] == {"rmse": 1.0}
    assert ck.code_version.startswith("0.")


def test_list_fields_survive(tmp_path: Path) -> None:
    model = build_model("tcn", TCNConfig(dilations=[1, 2]))
    norm = Normalisation.fit([torch.randn(5, 24).numpy()], [torch.randn(5).numpy()])
    save_checkpoint(tmp_path / "t.pt", model=model, arch="tcn", config=model.config,
                    normalisation=norm, features=[], T=10, data_digest="")
    assert load_checkpoint(tmp_path / "t.pt").config.dilations == [1, 2]


def test_bad_files_are_explained(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        load_checkpoint(tmp_path / "none.pt")
    torch.save({"state_dict": {}}, tmp_path / "partial.pt")
    with pytest.raises(CheckpointError, match="lacks"):
        load_checkpoint(tmp_path / "partial.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        load_checkpoint(tmp_path / "junk.pt")
