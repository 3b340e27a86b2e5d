"""One compliant element of the chain: nonlinear backbone, play hysteresis, Prony relaxation.

The sponge, the bending stem and the viscoelastic composite are all instances of

    E(x)  = scale · P(x) · (1 + h·s(x)),         P(x) = a1·x + a2·x² + a3·x³
    F(t)  = (1 − R1 − R2)·E(t) + Σᵢ Rᵢ·hᵢ(t),     hᵢ(t) = ∫ exp(−(t−u)/τᵢ) dE(u)

``s(x) ∈ [−1, 1]`` is a weighted sum of normalised stop operators (the complement of play
operators) of widths rⱼ: it depends only on the path of x, never on its rate, so the loop
it opens is rate-independent; its area grows with h. The second line is quasi-linear
viscoelasticity (Fung) in Prony form: an instantaneous response E, relaxing by the fraction
Rᵢ with time constant τᵢ. The hᵢ are updated exactly for x linear within a step::

    hᵢ ← αᵢ·hᵢ + βᵢ·(E − E_prev),  αᵢ = exp(−Δt/τᵢ),  βᵢ = τᵢ/Δt · (1 − αᵢ)

so over one step F = A·E(x) + B is affine in E with A > 0, and E is increasing in x: each
element can be inverted (force → deflection) by a bracketed Newton solve.

Arrays, for numba: ``ep`` parameters (EP_SIZE), ``es`` state (ES_SIZE), ``co`` the per-step
coefficients (CO_SIZE) from :func:`prepare`.
"""

from __future__ import annotations

import math

import numpy as np

from physics.contact._jit import njit

N_PLAY = 3
# ep: parameter vector layout
A1, A2, A3, HYST = 0, 1, 2, 3
W0 = 4  # play weights, N_PLAY entries (sum to 1)
RW0 = W0 + N_PLAY  # play widths (in units of x), N_PLAY entries
R1, TAU1, R2, TAU2 = RW0 + N_PLAY, RW0 + N_PLAY + 1, RW0 + N_PLAY + 2, RW0 + N_PLAY + 3
EP_SIZE = TAU2 + 1
# es: state vector layout
U0 = 0  # stop-operator states, N_PLAY entries
XPREV, EPREV, H1, H2 = N_PLAY, N_PLAY + 1, N_PLAY + 2, N_PLAY + 3
ES_SIZE = H2 + 1
# co: per-step coefficients
CA, CB, ALPHA1, BETA1, ALPHA2, BETA2 = 0, 1, 2, 3, 4, 5
CO_SIZE = 6


def element_vector(*, a1: float, a2: float = 0.0, a3: float = 0.0, hysteresis: float = 0.0,
                   play_widths: tuple[float, ...] = (1.0, 1.0, 1.0),
                   play_weights: tuple[float, ...] = (1.0, 0.0, 0.0),
                   relax: tuple[float, float] = (0.0, 0.0),
                   tau: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """Pack element parameters into the vector the compiled chain reads."""
    if a1 < 0 or a2 < 0 or a3 < 0:
        raise ValueError(f"element stiffness coefficients must be ≥ 0, got {a1}, {a2}, {a3}")
    if not 0.0 <= hysteresis < 1.0:
        raise ValueError(f"hysteresis amplitude must be in [0, 1), got {hysteresis}")
    if sum(relax) >= 1.0 or min(relax) < 0.0:
        raise ValueError(f"relaxed fractions must be ≥ 0 and sum below 1, got {relax}")
    if len(play_widths) != N_PLAY or len(play_weights) != N_PLAY or min(play_widths) <= 0:
        raise ValueError(f"need {N_PLAY} positive play widths and {N_PLAY} weights")
    ep = np.zeros(EP_SIZE)
    ep[A1], ep[A2], ep[A3], ep[HYST] = a1, a2, a3, hysteresis
    total = sum(play_weights)
    for j in range(N_PLAY):
        ep[W0 + j] = play_weights[j] / total if total > 0 else 0.0
        ep[RW0 + j] = play_widths[j]
    ep[R1], ep[TAU1], ep[R2], ep[TAU2] = relax[0], max(tau[0], 1e-6), relax[1], max(tau[1], 1e-6)
    return ep


def new_state() -> np.ndarray:
    """Return the state of an undeformed element at rest."""
    return np.zeros(ES_SIZE)


@njit
def prepare(ep: np.ndarray, es: np.ndarray, dt: float, co: np.ndarray) -> None:
    """Compute this step's Prony coefficients and the affine map F = A·E + B."""
    a1 = math.exp(-dt / ep[TAU1])
    a2 = math.exp(-dt / ep[TAU2])
    b1 = ep[TAU1] / dt * (1.0 - a1) if dt > 0 else 1.0
    b2 = ep[TAU2] / dt * (1.0 - a2) if dt > 0 else 1.0
    co[ALPHA1], co[BETA1], co[ALPHA2], co[BETA2] = a1, b1, a2, b2
    co[CA] = (1.0 - ep[R1] - ep[R2]) + ep[R1] * b1 + ep[R2] * b2
    co[CB] = (ep[R1] * (a1 * es[H1] - b1 * es[EPREV])
              + ep[R2] * (a2 * es[H2] - b2 * es[EPREV]))


@njit
def backbone(ep: np.ndarray, es: np.ndarray, x: float, scale: float) -> tuple[float, float]:
    """Return the instantaneous elastic force E(x) and its slope dE/dx."""
    s = 0.0
    ds = 0.0
    dx = x - es[XPREV]
    for j in range(N_PLAY):
        w = ep[W0 + j]
        if w == 0.0:
            continue
        r = ep[RW0 + j]
        u = es[U0 + j] + dx / r
        if u >= 1.0:
            u = 1.0
        elif u <= -1.0:
            u = -1.0
        else:
            ds += w / r
        s += w * u
    h = ep[HYST]
    p = x * (ep[A1] + x * (ep[A2] + x * ep[A3]))
    dp = ep[A1] + x * (2.0 * ep[A2] + 3.0 * x * ep[A3])
    return scale * p * (1.0 + h * s), scale * (dp * (1.0 + h * s) + p * h * ds)


@njit
def force(ep: np.ndarray, es: np.ndarray, co: np.ndarray, x: float, scale: float) -> float:
    """Return the element force at deflection x this step (may be < 0: it would pull)."""
    e, _ = backbone(ep, es, x, scale)
    return float(co[CA] * e + co[CB])


@njit
def inverse(ep: np.ndarray, es: np.ndarray, co: np.ndarray, f: float,
            scale: float) -> tuple[float, float]:
    """Return the deflection x ≥ 0 carrying force f this step and its compliance dx/df."""
    target = (f - co[CB]) / co[CA]
    k0 = scale * ep[A1]
    if target <= 0.0:
        # The element cannot pull: it sits at its free shape and only the others deform.
        return 0.0, 1.0 / (co[CA] * k0 * (1.0 - ep[HYST]))
    lo = 0.0
    hi = target / (k0 * (1.0 - ep[HYST]))
    x = es[XPREV] if es[XPREV] > 0.0 else target / k0  # warm start: last sample's x
    if x > hi:
        x = hi
    de = k0
    for _ in range(60):
        e, de = backbone(ep, es, x, scale)
        r = e - target
        if abs(r) <= 1e-10 * (1.0 + target):
            break
        if r > 0.0:
            hi = x
        else:
            lo = x
        step = x - r / de if de > 0.0 else -1.0
        x = step if lo < step < hi else 0.5 * (lo + hi)
        if hi - lo < 1e-15:
            break
    return x, 1.0 / (co[CA] * max(de, 1e-12))


@njit
def commit(ep: np.ndarray, es: np.ndarray, co: np.ndarray, x: float, scale: float) -> float:
    """Accept deflection x for this step: update the play and Prony states; return E."""
    e, _ = backbone(ep, es, x, scale)
    dx = x - es[XPREV]
    for j in range(N_PLAY):
        u = es[U0 + j] + dx / ep[RW0 + j]
        es[U0 + j] = min(1.0, max(-1.0, u))
    de = e - es[EPREV]
    es[H1] = co[ALPHA1] * es[H1] + co[BETA1] * de
    es[H2] = co[ALPHA2] * es[H2] + co[BETA2] * de
    es[EPREV] = e
    es[XPREV] = x
    return e
