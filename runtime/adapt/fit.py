"""Fitting one context on cached support features: z (and a readout copy) by L-BFGS.

Loss: mean squared error in normalised units plus a small L2 pull (z towards 0, the
readout copy towards the shared readout) that keeps K = 1 fits from running off; the
gradient is the analytic one of runtime/head_np.py.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from physics.trial import Trial
from runtime.adapt.modes import FIT_MODES, AdaptationError, AdaptConfig
from runtime.adapt.support import Support, encode
from runtime.head_np import F64, FilmHead, loss_and_grad, loss_and_grad_projected
from runtime.onnx_runtime import Runtime

log = logging.getLogger(__name__)


@dataclass
class AdaptResult:
    """A fitted context: z, its own readout (mode z+readout) and how the fit went."""

    z: F64
    readout: tuple[F64, float] | None
    mode: str
    k: int
    support_rmse_start: float  # ADC, at the initial context
    support_rmse: float  # ADC, after the fit
    n_rows: int
    n_iter: int
    fit_seconds: float
    encode_seconds: float
    residuals: F64 = field(default_factory=lambda: np.zeros(0))  # support, ADC (y − ŷ)

    @property
    def seconds(self) -> float:
        """Wall-clock of the whole adaptation (encoding + fit)."""
        return self.fit_seconds + self.encode_seconds


def fit_context(head: FilmHead, support: Support, cfg: AdaptConfig) -> AdaptResult:
    """Optimise z (and a readout copy in mode z+readout) on cached support features."""
    if cfg.mode not in FIT_MODES:
        raise AdaptationError(f"unknown adaptation mode {cfg.mode!r}; expected one of {FIT_MODES}")
    if len(support.y_norm) == 0:
        raise AdaptationError("no labelled support samples: adaptation needs trials with the "
                         "model's label column")
    start = time.perf_counter()
    d_z, w0, c0 = head.d_z, head.readout_w, head.readout_b
    z_init = np.zeros(d_z) if cfg.init == "zero" else np.array(head.z0)
    with_readout = cfg.mode == "z+readout"
    h, yn = support.features, support.y_norm

    def objective(z: F64) -> tuple[float, F64]:
        if with_readout:
            loss, dz, _, _ = loss_and_grad_projected(head, h, yn, z, cfg.l2_readout)
        else:
            loss, dz, _, _ = loss_and_grad(head, h, yn, z, w0, c0)
        return loss + cfg.l2_z * float(z @ z), dz + 2 * cfg.l2_z * z

    rmse0 = _rmse_adc(head, support, z_init, None)
    # Multi-threaded BLAS on these small products spins against other work on a shared
    # machine (measured 10-50x slower); one thread is fastest here.
    with threadpool_limits(limits=1, user_api="blas"):
        res = minimize(objective, z_init, jac=True, method="L-BFGS-B",
                       options={"maxiter": cfg.max_iter, "ftol": cfg.tol, "gtol": 1e-7})
        z = np.asarray(res.x, dtype=np.float64)
        w, c = (loss_and_grad_projected(head, h, yn, z, cfg.l2_readout)[2:] if with_readout
                else (w0, c0))
    readout = (w.copy(), c) if with_readout else None
    pred = head.predict(h, z, readout)
    resid = support.y_adc - pred
    out = AdaptResult(z=z.copy(), readout=readout, mode=cfg.mode, k=cfg.k,
                      support_rmse_start=rmse0, support_rmse=float(np.sqrt(np.mean(resid ** 2))),
                      n_rows=len(yn), n_iter=int(res.nit), fit_seconds=time.perf_counter() - start,
                      encode_seconds=support.encode_seconds, residuals=resid)
    log.debug("adapted %s on %d rows: support RMSE %.2f → %.2f ADC in %d iterations, %.3f s",
             cfg.mode, out.n_rows, rmse0, out.support_rmse, out.n_iter, out.seconds)
    return out


def _rmse_adc(head: FilmHead, support: Support, z: F64,
              readout: tuple[F64, float] | None) -> float:
    pred = head.predict(support.features, z, readout)
    return float(np.sqrt(np.mean((support.y_adc - pred) ** 2)))


def adapt(rt: Runtime, trials: Sequence[Trial], cfg: AdaptConfig | None = None) -> AdaptResult:
    """Adapt a new context from the first ``cfg.k`` labelled support trials."""
    cfg = cfg or AdaptConfig()
    if len(trials) < cfg.k:
        raise AdaptationError(f"adaptation needs k={cfg.k} support trials, got {len(trials)}")
    return fit_context(rt.head, encode(rt, trials[: cfg.k], cfg), cfg)
