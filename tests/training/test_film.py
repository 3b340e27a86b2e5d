"""FiLM modulation: identity at initialisation, shapes, and the numpy head's gradients."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from runtime.head_np import loss_and_grad
from tests.training.film_fixtures import random_film_model, random_norm
from training.export import film_head_from_model


def test_gamma_is_identity_and_beta_zero_at_init() -> None:
    model = random_film_model(seed=1)
    assert torch.all(model.film.gamma.fc2.bias == 1.0)
    assert torch.all(model.film.beta.fc2.bias == 0.0)
    with torch.no_grad():
        gamma, beta = model.film(torch.zeros(model.cfg.d_z))
    assert float((gamma - 1).abs().max()) < 0.05
    assert float(beta.abs().max()) < 0.05
    assert torch.all(model.z0 == 0)


def test_unit_modulation_reproduces_the_backbone_exactly() -> None:
    model = random_film_model(seed=2)
    x = torch.randn(3, 11, 24)
    feats, _ = model.features(x)
    h = feats[:, -1]
    ones, zeros = torch.ones(128), torch.zeros(128)
    with torch.no_grad():
        assert torch.equal(model.backbone.head(model.modulate(h, ones, zeros)),
                           model.backbone.head(h))
        # At init the modulated model is close to the plain backbone.
        assert torch.allclose(model(x), model.backbone(x), atol=0.1)


def test_per_row_contexts_and_sequence_output_shapes() -> None:
    model = random_film_model()
    x = torch.randn(4, 7, 24)
    with torch.no_grad():
        assert model(x, torch.randn(4, 8)).shape == (4,)
        y, state = model.forward_seq(x)
    assert y.shape == (4, 7)
    assert state[0][0].shape == (1, 4, 64)


def test_freeze_shared_freezes_every_parameter() -> None:
    model = random_film_model()
    model.freeze_shared()
    assert not any(p.requires_grad for p in model.parameters())


def test_numpy_head_matches_torch_and_its_gradient_matches_autograd() -> None:
    model = random_film_model(seed=3)
    norm = random_norm()
    head = film_head_from_model(model, norm)
    rng = np.random.default_rng(0)
    feats = rng.normal(size=(50, 128))
    z = rng.normal(size=8) * 0.5
    y = rng.normal(size=50)
    zt = torch.tensor(z, dtype=torch.float64, requires_grad=True)
    m64 = model.double()
    pred_t = m64.head_with(torch.tensor(feats), zt)
    np.testing.assert_allclose(head.predict(feats, z), pred_t.detach().numpy() * 60 + 150,
                               rtol=1e-9)
    loss_t = ((pred_t - torch.tensor(y)) ** 2).mean()
    loss_t.backward()
    loss, dz, dw, dc = loss_and_grad(head, feats, y, z, head.readout_w, head.readout_b)
    assert loss == pytest.approx(float(loss_t.detach()), rel=1e-10)
    assert zt.grad is not None
    np.testing.assert_allclose(dz, zt.grad.numpy(), rtol=1e-7, atol=1e-12)
    ro = m64.backbone.readout[3]
    np.testing.assert_allclose(dw, ro.weight.grad[0].numpy(), rtol=1e-7, atol=1e-12)
    assert dc == pytest.approx(float(ro.bias.grad[0]), rel=1e-7)


def test_projected_readout_gradient_matches_finite_differences() -> None:
    from runtime.head_np import loss_and_grad_projected

    head = film_head_from_model(random_film_model(seed=7), random_norm())
    rng = np.random.default_rng(1)
    feats, y = rng.normal(size=(80, 128)), rng.normal(size=80)
    z = rng.normal(size=8) * 0.3
    loss, dz, w, _ = loss_and_grad_projected(head, feats, y, z, 1e-2)
    eps = 1e-6
    num = np.array([(loss_and_grad_projected(head, feats, y, z + eps * e, 1e-2)[0]
                     - loss_and_grad_projected(head, feats, y, z - eps * e, 1e-2)[0]) / (2 * eps)
                    for e in np.eye(8)])
    np.testing.assert_allclose(dz, num, rtol=1e-5, atol=1e-8)
    # The solved readout is the ridge minimiser: the loss is its value, a nudge raises it.
    c = loss_and_grad_projected(head, feats, y, z, 1e-2)[3]

    def ridge(w_: np.ndarray, c_: float) -> float:
        dev = np.concatenate([w_ - head.readout_w, [c_ - head.readout_b]])
        return loss_and_grad(head, feats, y, z, w_, c_)[0] + 1e-2 * float(dev @ dev)

    assert loss == pytest.approx(ridge(w, c), rel=1e-10)
    assert ridge(w + 1e-3 * rng.normal(size=32), c) > loss
