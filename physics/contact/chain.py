"""The series chain stem + sponge + surface, solved per sample (compiled).

At every sample the commanded penetration p (plus the texture height) is shared by the
three elements, and the normal force F is the same through them:

    g(F) = x_sponge(F) + sin θ · δ⊥_stem(F · sin θ) + x_surface(F) − p = 0

Each element's deflection is increasing in F (see :mod:`physics.contact.element`), so g
is too: a bracketed Newton solve on F finds the root. If g(0) ≥ 0 the chain is not in
contact: F = 0 and every element sits at its free (possibly still recovering) shape.
After the solve the elements' history states are committed; then the impact pulse is
added, the sponge's squeezed-out buffer updated and the friction step taken.
"""

from __future__ import annotations

import math

import numpy as np

from physics.contact import element as el
from physics.contact import friction as fr
from physics.contact._jit import njit

# sp: chain scalars layout
STIFFENING, DOSE, SHEAR, STEM_ON, SURF_ON, IMPEDANCE, IMPACT_TAU, REARM = range(8)
SP_SIZE = 8
# out columns
(O_FN, O_FCHAIN, O_FX, O_FY, O_XS, O_STEM_LAT, O_STEM_N, O_XSURF, O_BUFFER, O_STUCK,
 O_IMPACT) = range(11)
OUT_SIZE = 11


@njit
def _gap(f: float, p: float, st: float, stem_on: bool, surf_on: bool,
         eps: np.ndarray, ess: np.ndarray, cos_: np.ndarray, scale_s: float,
         ept: np.ndarray, est: np.ndarray, cot: np.ndarray,
         epc: np.ndarray, esc: np.ndarray,
         coc: np.ndarray) -> tuple[float, float, float, float, float]:
    """Return g(F), dg/dF and the three deflections (sponge, stem across, surface)."""
    xs, cs = el.inverse(eps, ess, cos_, f, scale_s)
    gap = xs - p
    slope = cs
    xt = 0.0
    xc = 0.0
    if stem_on:
        xt, ct = el.inverse(ept, est, cot, f * st, 1.0)
        gap += st * xt
        slope += st * st * ct
    if surf_on:
        xc, cc = el.inverse(epc, esc, coc, f, 1.0)
        gap += xc
        slope += cc
    return gap, slope, xs, xt, xc


@njit
def _solve(p: float, f_guess: float, st: float, stem_on: bool, surf_on: bool,
           eps: np.ndarray, ess: np.ndarray, cos_: np.ndarray, scale_s: float,
           ept: np.ndarray, est: np.ndarray, cot: np.ndarray,
           epc: np.ndarray, esc: np.ndarray,
           coc: np.ndarray) -> tuple[float, float, float, float]:
    """Return (F, x_sponge, δ⊥_stem, x_surface) closing the chain at penetration p.

    F = 0 when the chain does not reach the surface. g is increasing in F, so a Newton
    iteration from the previous sample's force, kept inside the bracket [lo, hi] of signs
    seen so far (bisection when a step leaves it), converges in a few steps.
    """
    if p <= 0.0:  # elements cannot pull, so there is no contact above the surface
        g, _, xs, xt, xc = _gap(0.0, p, st, stem_on, surf_on, eps, ess, cos_, scale_s,
                                ept, est, cot, epc, esc, coc)
        return 0.0, xs, xt, xc
    lo = 0.0
    hi = math.inf
    f = f_guess
    if f <= 0.0:
        g, _, xs, xt, xc = _gap(0.0, p, st, stem_on, surf_on, eps, ess, cos_, scale_s,
                                ept, est, cot, epc, esc, coc)
        if g >= 0.0:
            return 0.0, xs, xt, xc
        f = p * scale_s * eps[el.A1]  # linear first guess
    for _ in range(100):
        g, dg, xs, xt, xc = _gap(f, p, st, stem_on, surf_on, eps, ess, cos_, scale_s,
                                 ept, est, cot, epc, esc, coc)
        if abs(g) < 1e-11:
            return f, xs, xt, xc
        if g > 0.0:
            hi = f
        else:
            lo = f
        nxt = f - g / dg if dg > 0.0 else -1.0
        if nxt <= lo or nxt >= hi:
            if lo == 0.0 and nxt <= 0.0:
                g0, _, x0s, x0t, x0c = _gap(0.0, p, st, stem_on, surf_on, eps, ess, cos_,
                                            scale_s, ept, est, cot, epc, esc, coc)
                if g0 >= 0.0:
                    return 0.0, x0s, x0t, x0c
            nxt = 0.5 * (lo + hi) if hi < math.inf else 2.0 * f + 1.0
        if hi - lo < 1e-12 * (1.0 + f):
            return f, xs, xt, xc
        f = nxt
    return f, xs, xt, xc


@njit
def run(t: np.ndarray, pen: np.ndarray, tilt: np.ndarray, bx: np.ndarray, by: np.ndarray,
        speed: np.ndarray, vz: np.ndarray, c_stem_t: np.ndarray, eps: np.ndarray,
        ept: np.ndarray, epc: np.ndarray, sp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """Run the chain over a trial; return the (N, OUT_SIZE) table of forces and deflections."""
    n = t.shape[0]
    out = np.zeros((n, OUT_SIZE))
    ess = np.zeros(el.ES_SIZE)
    est = np.zeros(el.ES_SIZE)
    esc = np.zeros(el.ES_SIZE)
    cos_ = np.zeros(el.CO_SIZE)
    cot = np.zeros(el.CO_SIZE)
    coc = np.zeros(el.CO_SIZE)
    fs = np.zeros(fr.FS_SIZE)
    stem_on = sp[STEM_ON] > 0.5
    surf_on = sp[SURF_ON] > 0.5
    buffer = 0.0
    f_prev = 0.0
    imp_amp = 0.0
    imp_t = 0.0
    off_time = 1e9  # long out of contact before the trial: the first touch is an impact
    for i in range(n):
        dt = t[i] - t[i - 1] if i > 0 else t[1] - t[0] if n > 1 else 1.0 / 300.0
        st = math.sin(tilt[i])
        scale_s = 1.0 + sp[STIFFENING] * buffer
        el.prepare(eps, ess, dt, cos_)
        el.prepare(ept, est, dt, cot)
        el.prepare(epc, esc, dt, coc)
        use_stem = stem_on and st > 1e-9
        f, xs, xt, xc = _solve(pen[i], f_prev, st, use_stem, surf_on, eps, ess, cos_,
                               scale_s, ept, est, cot, epc, esc, coc)
        el.commit(eps, ess, cos_, xs, scale_s)
        el.commit(ept, est, cot, xt, 1.0)
        el.commit(epc, esc, coc, xc, 1.0)
        # Impact: a pulse of peak Z·v_approach from each touch-down after a real lift.
        if f > 0.0:
            if off_time > sp[REARM]:
                imp_amp = sp[IMPEDANCE] * max(-vz[i], 0.0)
                imp_t = 0.0
            else:
                imp_t += dt
            off_time = 0.0
        else:
            off_time += dt
            imp_amp = 0.0
        q = imp_t / sp[IMPACT_TAU]
        f_imp = imp_amp * q * math.exp(1.0 - q) if imp_amp > 0.0 else 0.0
        fn = f + f_imp
        # The water buffer squeezed out so far (irreversible within a trial).
        buffer = 1.0 - (1.0 - buffer) * math.exp(-f * dt / sp[DOSE])
        kt = 1.0 / (c_stem_t[i] + 1.0 / (sp[SHEAR] * eps[el.A1] * scale_s))
        fx, fy = fr.step(fp, fs, bx[i], by[i], fn, kt, speed[i], dt)
        out[i, O_FN] = fn
        out[i, O_FCHAIN] = f
        out[i, O_FX] = fx
        out[i, O_FY] = fy
        out[i, O_XS] = xs
        out[i, O_STEM_LAT] = xt
        out[i, O_STEM_N] = st * xt
        out[i, O_XSURF] = xc
        out[i, O_BUFFER] = buffer
        out[i, O_STUCK] = fs[fr.STUCK]
        out[i, O_IMPACT] = f_imp
        f_prev = f
    return out
