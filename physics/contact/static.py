"""``static_penetration``: the commanded depth that gives a quasi-static normal force."""

from __future__ import annotations

import math

from scipy.optimize import brentq

from physics.contact.model import ChainParams
from physics.params import RegimeParams


def static_penetration(force_n: float, tilt: float, params: RegimeParams, *,
                       relaxed: bool = False) -> float:
    """Return the commanded depth (m) at which the chain carries ``force_n`` at ``tilt`` (rad).

    Quasi-static means the loading branch of a fresh sponge (hysteresis on its loading
    side, nothing squeezed out yet) with no relaxation yet (``relaxed=False``, what a
    press shows when it reaches its depth) or fully relaxed (``relaxed=True``, what it
    settles to under a long hold). Texture and impact transients are left out.
    """
    if not math.isfinite(force_n) or force_n < 0.0:
        raise ValueError(f"force_n must be a finite force ≥ 0 N, got {force_n}")
    if not math.isfinite(tilt) or abs(tilt) > math.pi / 2:
        raise ValueError(f"tilt must be in radians within ±π/2, got {tilt} (degrees passed?)")
    if force_n == 0.0:
        return 0.0
    cp = ChainParams.from_params(params)
    sponge = cp.sponge

    def residual(x: float) -> float:
        return sponge.elastic_force(x, relaxed=relaxed) - force_n

    # The elastic force grows at least linearly, so this bracket always holds the root.
    low_k = sponge.k1 * (1.0 + sponge.hysteresis) * (
        1.0 - sponge.relax_fast - sponge.relax_slow if relaxed else 1.0)
    x_sponge = float(brentq(residual, 0.0, force_n / low_k * 1.0001 + 1e-12, xtol=1e-13))
    x_stem = force_n * cp.stem.normal_compliance(tilt, relaxed=relaxed)
    x_surface = force_n * cp.surface.compliance(relaxed=relaxed)
    return x_sponge + x_stem + x_surface
