"""Trial-to-trial latent variation: one hidden cause moves several per-trial parameters together.

A real rig's trials differ for reasons nobody logs: how much water the sponge holds when
the trial starts, how worn it is after a session. Each such cause is a ``[latent.NAME]``
table of ``physics/data/regimes.toml``: an effect switch (off by default) and the
parameters it moves, each with a correlation ρ ∈ [−1, 1]::

    [latent.water]
    effect = "latent_water"
    couplings = { "sponge.k1" = -0.7, "fsr.moisture" = 0.7 }

Per trial, each enabled latent draws ℓ ~ N(0, 1). A coupled parameter keeps its own
independent draw u ∈ [0, 1] (its position in its range, as ``RegimeParams.draw`` made
it) and is moved by a Gaussian copula::

    x = Σᵢ ρᵢ·ℓᵢ + √(1 − Σᵢ ρᵢ²) · Φ⁻¹(u)        value = lo + Φ(x) · (hi − lo)

so its marginal stays uniform over the same physical range (no latent can push a
parameter out of it, or change how often a value occurs) and only the correlations are
new. A coupled parameter that is not ``per_trial`` (e.g. ``fsr.moisture``, neutral at 1.0
when its latent is off) gets its independent part from the trial's parameter stream, after
every other draw, so turning the latents off leaves every trial bit-identical.

The point for the estimator (issue #29): the latent is observable only through its traces
in many channels over time (a wetter sponge presses softer for the same depth *and* reads
higher on the FSR), so a model with a short window cannot infer it and one with memory can.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from scipy.special import ndtr, ndtri


class Spec(Protocol):
    """What a latent reads of a parameter (``physics.params.ParamSpec`` has it; this module
    does not import that one, which imports this)."""

    @property
    def value(self) -> float: ...

    @property
    def lo(self) -> float | None: ...

    @property
    def hi(self) -> float | None: ...

    @property
    def per_trial(self) -> bool: ...

#: Keeps Φ⁻¹(u) finite at a draw exactly on the range's end.
_EDGE = 1e-12


class LatentError(ValueError):
    """A ``[latent.*]`` table that cannot be used (unknown parameter, |ρ| > 1, Σρ² > 1)."""


@dataclass(frozen=True)
class Latent:
    """One hidden cause: its switch and the parameters it moves (correlation each)."""

    name: str
    effect: str
    couplings: Mapping[str, float]
    note: str = ""

    @classmethod
    def parse(cls, name: str, raw: Any) -> Latent:
        if not isinstance(raw, Mapping) or "effect" not in raw or "couplings" not in raw:
            raise LatentError(f"latent {name!r}: expected a table with 'effect' and 'couplings'")
        couplings = {str(k): float(v) for k, v in dict(raw["couplings"]).items()}
        for key, rho in couplings.items():
            if not -1.0 <= rho <= 1.0:
                raise LatentError(f"latent {name!r}: correlation of {key!r} is {rho}, "
                                  "expected -1 … 1")
        return cls(name=name, effect=str(raw["effect"]), couplings=couplings,
                   note=str(raw.get("note", "")))


def parse_latents(tables: Mapping[str, Any]) -> dict[str, Latent]:
    """Parse the ``[latent.*]`` tables of the regimes file."""
    return {name: Latent.parse(name, raw) for name, raw in sorted(tables.items())}


def check_latents(latents: Mapping[str, Latent], specs: Mapping[str, Spec],
                  effects: Mapping[str, bool]) -> None:
    """Refuse a latent that names an unknown switch or parameter, or overfills a parameter.

    Every coupled parameter needs a range, and the squared correlations of the latents
    that can be on together must sum to at most 1 (else the copula's own part is
    imaginary).
    """
    load: dict[str, float] = {}
    for lat in latents.values():
        if lat.effect not in effects:
            raise LatentError(f"latent {lat.name!r}: unknown effect {lat.effect!r} "
                              "(add it to [effects])")
        for key, rho in lat.couplings.items():
            spec = specs.get(key)
            if spec is None:
                raise LatentError(f"latent {lat.name!r}: unknown parameter {key!r}")
            if spec.lo is None or spec.hi is None:
                raise LatentError(f"latent {lat.name!r}: parameter {key!r} has no range "
                                  "to move in")
            load[key] = load.get(key, 0.0) + rho * rho
    over = {k: v for k, v in load.items() if v > 1.0 + 1e-12}
    if over:
        worst = ", ".join(f"{k} (Σρ² = {v:.2f})" for k, v in sorted(over.items()))
        raise LatentError(f"latent correlations overfill {worst}; they must sum to ≤ 1")


def couple(specs: Mapping[str, Spec], latents: Mapping[str, Latent],
           effects: Mapping[str, bool], fixed: Mapping[str, float],
           rng: np.random.Generator) -> tuple[dict[str, float], dict[str, float]]:
    """Return the coupled parameters' new values and each enabled latent's ℓ.

    ``fixed`` (``--set``) parameters are not moved. Nothing is drawn when no latent is on.
    """
    on = [lat for _, lat in sorted(latents.items()) if effects.get(lat.effect, False)]
    if not on:
        return {}, {}
    ell = {lat.name: float(rng.standard_normal()) for lat in on}
    weights: dict[str, list[tuple[float, float]]] = {}
    for lat in on:
        for key, rho in lat.couplings.items():
            if key not in fixed:
                weights.setdefault(key, []).append((rho, ell[lat.name]))
    moved: dict[str, float] = {}
    for key in sorted(weights):
        spec = specs[key]
        lo, hi = float(spec.lo or 0.0), float(spec.hi or 0.0)  # both set: checked on load
        if spec.per_trial and hi > lo:
            u = min(max((spec.value - lo) / (hi - lo), _EDGE), 1.0 - _EDGE)
            own = float(ndtri(u))
        else:
            own = float(rng.standard_normal())
        shared = sum(rho * e for rho, e in weights[key])
        rest = max(0.0, 1.0 - sum(rho * rho for rho, _ in weights[key]))
        x = shared + math.sqrt(rest) * own
        moved[key] = lo + float(ndtr(x)) * (hi - lo)
    return moved, ell
