"""The ONNX artifact set matches PyTorch at several (B, T), streams like a window, and
pairs h/c by the explicit table in artifacts.json, never by name order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from runtime.artifacts import ArtifactError, StateNames, load_spec
from runtime.onnx_runtime import Runtime, context_params
from tests.training.film_fixtures import random_film_model, random_norm
from training.export import export_artifacts
from training.film import FiLMModel

SHAPES = [(1, 1), (1, 37), (3, 5), (8, 64), (2, 300)]
# Names chosen so sorted(inputs) and sorted(outputs) give different layer/kind orders.
TRICKY = StateNames(h_in=("zeta_hidden_1", "alpha_hidden_2"), c_in=("beta_cell_1", "y_cell_2"),
                    h_out=("a_next_h1", "q_next_h2"), c_out=("z_next_c1", "b_next_c2"))


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> tuple[FiLMModel, Runtime]:
    model = random_film_model(seed=4)
    with torch.no_grad():
        model.z0.copy_(torch.linspace(-1, 1, 8))
    root = tmp_path_factory.mktemp("artifacts")
    export_artifacts(model, random_norm(), root, window=50, state_names=TRICKY)
    return model, Runtime(root)


def torch_window(model: FiLMModel, x: np.ndarray, z: torch.Tensor | None = None) -> np.ndarray:
    norm = random_norm()
    with torch.no_grad():
        y = model(torch.from_numpy(norm.x(x)), z)
    out: np.ndarray = y.numpy() * norm.y_std + norm.y_mean
    return out


def close(a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-4 * float(np.abs(b).max()))


@pytest.mark.parametrize(("B", "T"), SHAPES)
def test_window_graphs_match_pytorch(exported: tuple[FiLMModel, Runtime], B: int,
                                     T: int) -> None:
    model, rt = exported
    x = np.random.default_rng(B * 1000 + T).normal(size=(B, T, 24)).astype(np.float32)
    ref = torch_window(model, x)
    close(rt.predict(x, rt.baseline()), ref)
    z = np.tile(rt.head.z0, (B, 1)).astype(np.float32)
    close(rt.session("window_z").run(None, {"x": x, "z": z})[0], ref)
    feats = rt.encode(x)
    with torch.no_grad():
        ref_feats = model.features(torch.from_numpy(random_norm().x(x)))[0][:, -1].numpy()
    close(feats, ref_feats)
    head_in = {"features": feats, **rt.baseline().rows(B)}
    close(rt.session("head").run(None, head_in)[0], ref)


def test_per_row_contexts_mix_in_one_batch(exported: tuple[FiLMModel, Runtime]) -> None:
    model, rt = exported
    x = np.random.default_rng(0).normal(size=(4, 20, 24)).astype(np.float32)
    zs = np.random.default_rng(1).normal(size=(4, 8))
    ref = torch_window(model, x, torch.tensor(zs, dtype=torch.float32))
    gb = rt.session("film").run(None, {"z": zs.astype(np.float32)})
    ctx = [context_params(rt.head, z) for z in zs]
    np.testing.assert_allclose(gb[0], np.stack([c.gamma for c in ctx]), rtol=1e-5, atol=1e-6)
    feeds = {"x": x, "gamma": gb[0], "beta": gb[1],
             "readout_w": np.stack([c.readout_w for c in ctx]).astype(np.float32),
             "readout_b": np.array([c.readout_b for c in ctx], np.float32)}
    close(rt.session("window").run(None, feeds)[0], ref)


def test_one_step_calls_carrying_state_equal_one_window(
        exported: tuple[FiLMModel, Runtime]) -> None:
    model, rt = exported
    n = 40
    x = np.random.default_rng(2).normal(size=(3, n, 24)).astype(np.float32)
    ref = torch_window(model, x)
    state = rt.zero_state(3)
    for i in range(n):
        y, state = rt.step(x[:, i:i + 1], state, rt.baseline())
    close(y[:, 0], ref)
    # A whole chunk through the step graph gives the per-sample stream at once.
    y_all, _ = rt.step(x, rt.zero_state(3), rt.baseline())
    close(y_all[:, -1], ref)
    _, st = rt.encode_stream(x[:, :25])
    feats2, _ = rt.encode_stream(x[:, 25:], st)
    close(feats2[:, -1], rt.encode(x))


def test_state_pairing_follows_the_table_not_name_order(
        exported: tuple[FiLMModel, Runtime]) -> None:
    _, rt = exported
    pairs = {(p.layer, p.kind): (p.input, p.output) for p in rt.spec.state_pairs}
    assert pairs[(1, "h")] == ("zeta_hidden_1", "a_next_h1")
    assert pairs[(2, "c")] == ("y_cell_2", "b_next_c2")
    ins, outs = TRICKY.inputs(), TRICKY.outputs()
    by_sort = dict(zip(sorted(outs), sorted(ins), strict=True))
    assert any(by_sort[o] != i for i, o in zip(ins, outs, strict=True))  # sorting would break
    # Feeding states paired by sorted name order must give a different (wrong) answer.
    x = np.random.default_rng(3).normal(size=(1, 12, 24)).astype(np.float32)
    good = rt.zero_state(1)
    bad = {k: v.copy() for k, v in good.items()}
    sess = rt.session("step")
    names = rt.spec.graphs["step"].output_names()
    for i in range(12):
        y_good, good = rt.step(x[:, i:i + 1], good, rt.baseline())
        outs_bad = dict(zip(names, sess.run(names, {"x": x[:, i:i + 1], **bad,
                                                    **rt.baseline().rows(1)}), strict=True))
        bad = {by_sort[o]: outs_bad[o] for o in outs}
    # float32 resolution at ~200 ADC is ~1e-5; a swapped pairing moves the output far more.
    assert float(np.abs(y_good - outs_bad["force"]).max()) > 1e-2
    close(y_good[:, 0], rt.predict(x, rt.baseline()))


def test_altered_artifact_fails_closed(tmp_path: Path) -> None:
    export_artifacts(random_film_model(), random_norm(), tmp_path, window=10)
    load_spec(tmp_path)
    head = tmp_path / "head.onnx"
    head.write_bytes(head.read_bytes() + b"\0")
    with pytest.raises(ArtifactError, match="sha256"):
        load_spec(tmp_path)


def test_film_checkpoint_exports_to_a_loadable_artifact_set(tmp_path: Path) -> None:
    from types import SimpleNamespace

    from training.film_train import film_recipe, save_film_checkpoint
    from training.tables.table4_cli import export_film

    model = random_film_model(seed=6)
    splits = SimpleNamespace(norm=random_norm(), features=[f"f{i}" for i in range(24)],
                             digest="d" * 64)
    ckpt = save_film_checkpoint(tmp_path / "film.pt", model, splits,  # type: ignore[arg-type]
                                film_recipe())
    export_film(ckpt, tmp_path / "art", window=30)
    rt = Runtime(tmp_path / "art")
    assert rt.spec.window == 30
    assert rt.spec.feature_names[0] == "f0"
    x = np.random.default_rng(5).normal(size=(2, 9, 24)).astype(np.float32)
    close(rt.predict(x, rt.baseline()), torch_window(model, x))
