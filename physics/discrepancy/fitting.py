"""Least squares with bounds, scored by time-blocked cross-validation from block Gram matrices.

Each block's Gram matrix AᵀA, AᵀY and YᵀY are formed once; a fold's fit and the held-out
squared error of every block then cost only p×p algebra, which is what makes it affordable
to score dozens of candidate effects with bootstrap resampling on 1 kHz recordings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve, solve_triangular
from scipy.optimize import lsq_linear

from physics.discrepancy.problem import I64, Problem
from physics.discrepancy.signals import F64

RIDGE = 1e-7  # relative to the (unit) diagonal of the standardised Gram matrix


@dataclass
class Design:
    """Columns of a linear model with per-column bounds, and the target they fit."""

    A: F64  # (N, p)
    target: F64  # (N,) measured minus the fixed part of the prediction
    offset: F64  # (N,) fixed part of the prediction (added back for predictions)
    lb: F64
    ub: F64
    labels: list[str]

    @property
    def p(self) -> int:
        return int(self.A.shape[1])


@dataclass
class Grams:
    """Per-block sufficient statistics of a design."""

    G: F64  # (B, p, p)
    g: F64  # (B, p)
    s: F64  # (B,)


def block_grams(design: Design, block: I64, n_blocks: int) -> Grams:
    """Return the Gram matrices of every block (blocks are contiguous runs of samples)."""
    A, y = design.A, design.target
    p = design.p
    G = np.zeros((n_blocks, p, p))
    g = np.zeros((n_blocks, p))
    s = np.zeros(n_blocks)
    edges = np.flatnonzero(np.diff(block)) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [len(block)]])
    for a, b in zip(starts, stops, strict=True):
        k = int(block[a])
        Ab, yb = A[a:b], y[a:b]
        G[k] = Ab.T @ Ab
        g[k] = Ab.T @ yb
        s[k] = yb @ yb
    return Grams(G=G, g=g, s=s)


def solve(G: F64, g: F64, lb: F64, ub: F64) -> F64:
    """Return argmin wᵀGw − 2gᵀw within the bounds (standardised, lightly ridged)."""
    p = len(g)
    if p == 0:
        return np.zeros(0)
    diag = np.diag(G)
    live = diag > 1e-24 * max(float(diag.max()), 1e-300)
    if not np.all(live):
        # A column that is zero up to round-off (a memory of a motion that never moves)
        # would be scaled up by the standardisation into a weight of 1e15: it is absent.
        w_live = solve(G[np.ix_(live, live)], g[live], lb[live], ub[live])
        out = np.zeros(p)
        out[live] = w_live
        return out
    d = np.sqrt(np.maximum(diag, 1e-300))
    Gs = G / np.outer(d, d) + RIDGE * np.eye(p)
    gs = g / d
    if np.all(np.isinf(lb)) and np.all(np.isinf(ub)):
        w: F64 = np.asarray(cho_solve(cho_factor(Gs), gs), dtype=np.float64)
        return w / d
    L = np.linalg.cholesky(Gs)
    rhs = solve_triangular(L, gs, lower=True)
    res = lsq_linear(L.T, rhs, bounds=(lb * d, ub * d), method="bvls")
    return np.asarray(res.x / d)


def block_sse(grams: Grams, w: F64, blocks: I64) -> F64:
    """Return the squared error of weights w on each listed block."""
    G, g, s = grams.G[blocks], grams.g[blocks], grams.s[blocks]
    quad: F64 = np.einsum("i,bij,j->b", w, G, w)
    return quad - 2.0 * g @ w + s


def cv_errors(grams: Grams, design: Design, train_blocks: I64, fold: I64) -> F64:
    """Return each training block's squared error when predicted by the fold that left it out."""
    out = np.zeros(len(train_blocks))
    for k in np.unique(fold):
        if k < 0:  # pinned blocks: always fitted, never scored (Problem.pin_event_blocks)
            continue
        test = fold == k
        fit_blocks = train_blocks[~test]
        w = solve(grams.G[fit_blocks].sum(0), grams.g[fit_blocks].sum(0), design.lb, design.ub)
        out[test] = block_sse(grams, w, train_blocks[test])
    return np.maximum(out, 0.0)


@dataclass
class Fit:
    """A design fitted on the training blocks, with its cross-validated block errors."""

    design: Design
    w: F64
    cv: F64  # (n_train_blocks,)
    prediction: F64  # (N,) on every sample

    @property
    def cv_total(self) -> float:
        return float(self.cv.sum())

    def coef(self) -> dict[str, float]:
        """Return the fitted weight of every column by label."""
        return {k: float(v) for k, v in zip(self.design.labels, self.w, strict=True)}


def fit_design(prob: Problem, design: Design) -> Fit:
    """Fit a design on all training blocks and cross-validate it on them."""
    n_blocks = int(prob.block.max()) + 1
    grams = block_grams(design, prob.block, n_blocks)
    cv = cv_errors(grams, design, prob.train_blocks, prob.fold)
    tb = prob.train_blocks
    w = solve(grams.G[tb].sum(0), grams.g[tb].sum(0), design.lb, design.ub)
    pred = design.offset + design.A @ w
    return Fit(design=design, w=w, cv=cv, prediction=pred)


@dataclass
class Base:
    """A design with its block Gram matrices, reused while candidate columns are added."""

    design: Design
    grams: Grams


def base_of(prob: Problem, design: Design) -> Base:
    """Return a design with its block Gram matrices computed once."""
    return Base(design=design, grams=block_grams(design, prob.block, int(prob.block.max()) + 1))


def fit_augmented(prob: Problem, base: Base, cols: F64, lb: F64, ub: F64,
                  labels: list[str]) -> Fit:
    """Fit the base design plus extra columns, computing only the new Gram blocks."""
    A0, y = base.design.A, base.design.target
    p0, q = base.design.p, cols.shape[1]
    n_blocks = base.grams.G.shape[0]
    G = np.zeros((n_blocks, p0 + q, p0 + q))
    g = np.zeros((n_blocks, p0 + q))
    G[:, :p0, :p0] = base.grams.G
    g[:, :p0] = base.grams.g
    edges = np.flatnonzero(np.diff(prob.block)) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [prob.n]])
    for a, b in zip(starts, stops, strict=True):
        k = int(prob.block[a])
        Vb = cols[a:b]
        cross = Vb.T @ A0[a:b]
        G[k, p0:, :p0] = cross
        G[k, :p0, p0:] = cross.T
        G[k, p0:, p0:] = Vb.T @ Vb
        g[k, p0:] = Vb.T @ y[a:b]
    grams = Grams(G=G, g=g, s=base.grams.s)
    design = Design(A=np.zeros((0, p0 + q)), target=y, offset=base.design.offset,
                    lb=np.concatenate([base.design.lb, lb]),
                    ub=np.concatenate([base.design.ub, ub]),
                    labels=[*base.design.labels, *labels])
    cv = cv_errors(grams, design, prob.train_blocks, prob.fold)
    tb = prob.train_blocks
    w = solve(G[tb].sum(0), g[tb].sum(0), design.lb, design.ub)
    pred = base.design.offset + A0 @ w[:p0] + cols @ w[p0:]
    return Fit(design=design, w=w, cv=cv, prediction=pred)
