"""FiLM projectors + regression head in numpy, with analytic gradients (no torch).

The adaptation runs on cached LSTM features from the ONNX encoder, so only this small
map has to be evaluated and differentiated: z → (γ, β) → γ ⊙ h + β → Linear(128,32) →
LayerNorm → ReLU → readout. Everything runs in float64 (the optimiser's line searches
need smooth values); predictions match the float32 graphs to ~1e-6 relative.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

_KEYS = ("gamma_w1", "gamma_b1", "gamma_w2", "gamma_b2", "beta_w1", "beta_b1", "beta_w2",
         "beta_b2", "fc_w", "fc_b", "ln_g", "ln_b", "readout_w")


@dataclass(frozen=True)
class FilmHead:
    """Weights of the shared FiLM projectors and head, as exported (read-only arrays)."""

    gamma_w1: F64  # (64, d_z)
    gamma_b1: F64
    gamma_w2: F64  # (128, 64)
    gamma_b2: F64
    beta_w1: F64
    beta_b1: F64
    beta_w2: F64
    beta_b2: F64
    fc_w: F64  # (32, 128)
    fc_b: F64
    ln_g: F64
    ln_b: F64
    readout_w: F64  # (32,) the shared readout
    readout_b: float
    ln_eps: float
    y_mean: float
    y_std: float
    z0: F64  # (d_z,) the baseline context

    @property
    def d_z(self) -> int:
        return int(self.gamma_w1.shape[1])

    @classmethod
    def load(cls, path: str | Path) -> FilmHead:
        """Read ``film_head.npz`` written by training/export.py."""
        with np.load(path) as f:
            arrs: dict[str, Any] = {k: _frozen(f[k]) for k in (*_KEYS, "z0")}
            arrs.update({k: float(f[k]) for k in ("readout_b", "ln_eps", "y_mean", "y_std")})
        return cls(**arrs)

    def save(self, path: str | Path) -> None:
        """Write the weights as ``film_head.npz`` (float32 arrays, like the graphs)."""
        np.savez(path, **{k: getattr(self, k).astype(np.float32) for k in (*_KEYS, "z0")},
                 readout_b=np.float32(self.readout_b), ln_eps=np.float32(self.ln_eps),
                 y_mean=np.float64(self.y_mean), y_std=np.float64(self.y_std))

    def gamma_beta(self, z: F64) -> tuple[F64, F64]:
        """Return (γ(z), β(z)) for one context (d_z,) → two (128,) arrays."""
        g = self.gamma_w2 @ np.maximum(self.gamma_w1 @ z + self.gamma_b1, 0) + self.gamma_b2
        b = self.beta_w2 @ np.maximum(self.beta_w1 @ z + self.beta_b1, 0) + self.beta_b2
        return g, b

    def trunk(self, feats: F64, gamma: F64, beta: F64) -> F64:
        """Return the readout's input relu(LN(fc(γ ⊙ h + β))), (N, 32)."""
        return _trunk(self, feats, gamma, beta)[0]

    def predict(self, feats: F64, z: F64, readout: tuple[F64, float] | None = None) -> F64:
        """Return force in ADC counts (N,) for features (N,128) under context z."""
        g, b = self.gamma_beta(np.asarray(z, dtype=np.float64))
        w, c = readout if readout is not None else (self.readout_w, self.readout_b)
        yn = self.trunk(np.asarray(feats, dtype=np.float64), g, b) @ w + c
        out: F64 = yn * self.y_std + self.y_mean
        return out

    def with_readout(self, w: F64, b: float) -> FilmHead:
        """Return a copy whose shared readout is (w, b) (used by the `z+readout` mode)."""
        return replace(self, readout_w=_frozen(w), readout_b=float(b))


def _frozen(a: NDArray[np.floating]) -> F64:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)  # a readout copy must never alias and mutate shared weights
    return out


def _trunk(m: FilmHead, feats: F64, gamma: F64, beta: F64) -> tuple[F64, F64, F64, F64]:
    """Forward through fc → LN → ReLU; return (s, q, n, inv_sigma) for the backward."""
    # (h ⊙ γ + β)·Aᵀ = h·(A diag γ)ᵀ + A·β: one (N,128)×(128,32) product, no (N,128) temps.
    p = feats @ (m.fc_w * gamma).T + (m.fc_w @ beta + m.fc_b)  # (N, 32)
    mu = p.mean(axis=1, keepdims=True)
    d = p - mu
    inv = 1.0 / np.sqrt((d * d).mean(axis=1, keepdims=True) + m.ln_eps)
    n = d * inv
    q = n * m.ln_g + m.ln_b
    return np.maximum(q, 0.0), q, n, inv


def loss_and_grad(m: FilmHead, feats: F64, y_norm: F64, z: F64, w: F64, c: float
                  ) -> tuple[float, F64, F64, float]:
    """Mean squared error (normalised units) and its gradients w.r.t. z, readout w and c."""
    gamma, beta = m.gamma_beta(z)
    fwd = _trunk(m, feats, gamma, beta)
    return _loss_grad(m, feats, y_norm, z, w, c, fwd)


def loss_and_grad_projected(m: FilmHead, feats: F64, y_norm: F64, z: F64, lam: float
                            ) -> tuple[float, F64, F64, float]:
    """Loss and z-gradient with the readout (w, c) solved exactly for this z.

    Variable projection: for fixed z the readout is a ridge regression (pulled towards the
    shared readout with weight ``lam``), solved in closed form; by the envelope theorem the
    gradient of the projected loss is the partial z-gradient at the optimal readout. The
    optimiser then searches only d_z numbers. Returns (loss incl. the ridge term, dz, w, c).
    """
    gamma, beta = m.gamma_beta(z)
    fwd = _trunk(m, feats, gamma, beta)
    s1 = np.concatenate([fwd[0], np.ones((len(feats), 1))], axis=1)  # (N, 33)
    n = len(feats)
    theta0 = np.concatenate([m.readout_w, [m.readout_b]])
    a = s1.T @ s1 / n + lam * np.eye(s1.shape[1])
    theta = np.linalg.solve(a, s1.T @ y_norm / n + lam * theta0)
    w, c = theta[:-1], float(theta[-1])
    loss, dz, _, _ = _loss_grad(m, feats, y_norm, z, w, c, fwd)
    dev = theta - theta0
    return loss + lam * float(dev @ dev), dz, w, c


def _loss_grad(m: FilmHead, feats: F64, y_norm: F64, z: F64, w: F64, c: float,
               fwd: tuple[F64, F64, F64, F64]) -> tuple[float, F64, F64, float]:
    s, q, n, inv = fwd
    r = s @ w + c - y_norm  # (N,)
    N = r.shape[0]
    loss = float(r @ r / N)
    dy = 2.0 * r / N
    dw = s.T @ dy
    dc = float(dy.sum())
    dn = np.outer(dy, w * m.ln_g) * (q > 0)
    # LayerNorm backward: (1/σ)(dn − mean(dn) − n·mean(dn·n)).
    dp = inv * (dn - dn.mean(axis=1, keepdims=True) - n * (dn * n).mean(axis=1, keepdims=True))
    # dγ_k = Σ_n Σ_j dp[n,j]·A[j,k]·h[n,k] = Σ_j A[j,k]·(dpᵀH)[j,k]; dβ = Aᵀ·Σ_n dp[n].
    dgamma = (m.fc_w * (dp.T @ feats)).sum(axis=0)
    dbeta = m.fc_w.T @ dp.sum(axis=0)
    dz = _proj_grad(m.gamma_w1, m.gamma_b1, m.gamma_w2, z, dgamma)
    dz += _proj_grad(m.beta_w1, m.beta_b1, m.beta_w2, z, dbeta)
    return loss, dz, dw, dc


def _proj_grad(w1: F64, b1: F64, w2: F64, z: F64, dout: F64) -> F64:
    """Back-propagate d(out) through out = W2 relu(W1 z + b1) + b2 to z."""
    active = (w1 @ z + b1) > 0
    out: F64 = w1.T @ ((w2.T @ dout) * active)
    return out
