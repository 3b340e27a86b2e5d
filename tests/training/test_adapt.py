"""z-only / z+readout adaptation from the exported artifacts: lowers the loss on a
shifted synthetic regime and never touches a shared byte."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from physics.dataset import Dataset
from runtime.adapt import AdaptConfig, adapt, encode
from runtime.onnx_runtime import Runtime
from tests.training.film_fixtures import random_film_model, random_norm, write_synthetic_dataset
from training.data import load_splits
from training.export import export_artifacts
from training.film_train import film_recipe, pretrain_film


@pytest.fixture(scope="module")
def pretrained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Runtime, Dataset]:
    root = write_synthetic_dataset(tmp_path_factory.mktemp("ds"), n_train=4, n_val=1,
                                   n_support=5, n_test=2)
    splits = load_splits(root)
    cfg = film_recipe(formulation="tbptt", max_epochs=6, patience=6, stream_batch=2, lr=5e-3,
                      chunk=120, burn_in=50, threads=1)
    model, _ = pretrain_film(splits, cfg)
    art = tmp_path_factory.mktemp("art")
    export_artifacts(model, splits.norm, art, window=50, feature_names=splits.features)
    return Runtime(art), Dataset(root)


def digests(root: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.iterdir())}


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def test_adaptation_lowers_loss_on_a_shifted_regime(pretrained: tuple[Runtime, Dataset]
                                                    ) -> None:
    rt, ds = pretrained
    support = ds.load(ds.select(surface="composite", tool="soft", split="support"))
    test = ds.load(ds.select(surface="composite", tool="soft", split="test"))
    z_only = adapt(rt, support, AdaptConfig(k=5, mode="z"))
    assert z_only.support_rmse < 0.97 * z_only.support_rmse_start
    assert z_only.z.shape == (8,)
    assert z_only.readout is None
    # The fit generalises to held-out trials of the regime: better than z = 0 there.
    held = encode(rt, test, AdaptConfig())
    start = rmse(rt.head.predict(held.features, np.zeros(8)), held.y_adc)
    assert rmse(rt.head.predict(held.features, z_only.z), held.y_adc) < start
    # A readout copy adds 33 free numbers: it fits the support set at least as well.
    with_ro = adapt(rt, support, AdaptConfig(k=5, mode="z+readout"))
    assert with_ro.readout is not None
    assert with_ro.support_rmse <= z_only.support_rmse * 1.001


def test_adaptation_leaves_every_shared_byte_unchanged(tmp_path: Path) -> None:
    model = random_film_model(seed=5)
    export_artifacts(model, random_norm(), tmp_path, window=20)
    before = digests(tmp_path)
    rt = Runtime(tmp_path)
    head_before = {k: np.array(v, copy=True) for k, v in vars(rt.head).items()}
    ds_root = write_synthetic_dataset(tmp_path.parent / f"{tmp_path.name}_ds", n_train=1,
                                      n_val=1, n_support=2, n_test=0)
    ds = Dataset(ds_root)
    trials = ds.load(ds.select(surface="steel", tool="hard", split="support"))
    for mode in ("z", "z+readout"):
        res = adapt(rt, trials, AdaptConfig(k=2, mode=mode, max_iter=20))  # type: ignore[arg-type]
        if res.readout is not None:
            assert not np.shares_memory(res.readout[0], rt.head.readout_w)
            assert not np.array_equal(res.readout[0], rt.head.readout_w)
    assert digests(tmp_path) == before
    for k, v in vars(rt.head).items():
        np.testing.assert_array_equal(v, head_before[k], err_msg=k)


def test_window_encoding_matches_the_window_graph(pretrained: tuple[Runtime, Dataset]) -> None:
    rt, ds = pretrained
    trial = ds.load(ds.select(surface="steel", tool="hard", split="test"))[:1]
    sup = encode(rt, trial, AdaptConfig(encoding="window", window=30, max_rows=0))
    x = trial[0].frame.loc[:, list(rt.spec.feature_names)].to_numpy(np.float32)
    t = 100
    win = x[t - 29:t + 1][None]
    np.testing.assert_allclose(rt.head.predict(sup.features[t:t + 1], rt.head.z0),
                               rt.predict(win, rt.baseline()), rtol=1e-4)


def test_too_few_support_trials_is_a_clear_error(pretrained: tuple[Runtime, Dataset]) -> None:
    rt, ds = pretrained
    one = ds.load(ds.select(surface="steel", tool="hard", split="support"))[:1]
    with pytest.raises(ValueError, match="k=5 support trials"):
        adapt(rt, one, AdaptConfig(k=5))
