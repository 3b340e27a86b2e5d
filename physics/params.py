"""Regime parameters: one readable TOML data file, per-regime overrides, ``--set`` and effects.

``physics/data/regimes.toml`` holds every parameter once, with its range and whether it
is published (``pub``) or an engineering estimate (``est``)::

    [common.sponge]
    k1 = { value = 1.5e3, range = [1.0e3, 2.0e3], unit = "N/m", source = "est" }
    [surface.steel.surface]
    mu = { value = 0.3, range = [0.2, 0.4], source = "est" }

Keys are dotted, ``group.name`` (``sponge.k1``). Resolution order: ``common`` →
``surface.<surface>`` → ``tool.<tool>`` → ``--set key=value``. A parameter with
``per_trial = true`` is drawn uniformly from its range for every trial (the way manual
swabbing varies); the others keep their value. ``[effects]`` lists every switchable
effect with its default; ``--effects +name,-name`` turns them on or off.
"""

from __future__ import annotations

import copy
import functools
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from typing import Any

import numpy as np

from physics.latent import Latent, LatentError, check_latents, couple, parse_latents
from physics.trial import check_regime
from signals.errors import TipforceError


class ParameterError(TipforceError, ValueError):
    """An unknown parameter or effect, or a value that cannot be used."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: its value, the range it may take, and where the number comes from."""

    value: float
    lo: float | None = None
    hi: float | None = None
    unit: str = ""
    source: str = "est"
    per_trial: bool = False
    note: str = ""

    @classmethod
    def parse(cls, key: str, raw: Any) -> ParamSpec:
        if isinstance(raw, bool):
            return cls(value=float(raw))
        if isinstance(raw, int | float):
            return cls(value=float(raw))
        if not isinstance(raw, Mapping) or "value" not in raw:
            raise ParameterError(f"parameter {key!r}: expected a number or a table with 'value'")
        lo, hi = raw.get("range", (None, None))
        spec = cls(
            value=float(raw["value"]),
            lo=None if lo is None else float(lo),
            hi=None if hi is None else float(hi),
            unit=str(raw.get("unit", "")),
            source=str(raw.get("source", "est")),
            per_trial=bool(raw.get("per_trial", False)),
            note=str(raw.get("note", "")),
        )
        if spec.per_trial and (spec.lo is None or spec.hi is None):
            raise ParameterError(f"parameter {key!r}: per_trial needs a range")
        return spec


def _flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, raw in tree.items():
        key = f"{prefix}{name}"
        if isinstance(raw, Mapping) and "value" not in raw:
            out.update(_flatten(raw, key + "."))
        else:
            out[key] = raw
    return out


@functools.lru_cache(maxsize=4)
def _parse(text: str) -> dict[str, Any]:
    return tomllib.loads(text)


def _load_document() -> dict[str, Any]:
    # Parsing the file costs ~10 ms, a visible share of one simulated trial; the text is
    # re-read every time so edits still count, and callers get their own copy.
    text = resources.files("physics").joinpath("data/regimes.toml").read_text()
    return copy.deepcopy(_parse(text))


@dataclass(frozen=True)
class RegimeParams:
    """The resolved parameters and effect switches of one surface × tool regime."""

    surface: str
    tool: str
    specs: Mapping[str, ParamSpec]
    effects: Mapping[str, bool]
    overrides: Mapping[str, float] = field(default_factory=dict)
    latents: Mapping[str, Latent] = field(default_factory=dict)
    latent_values: Mapping[str, float] = field(default_factory=dict)  # ℓ of a drawn trial

    def __getitem__(self, key: str) -> float:
        try:
            return self.specs[key].value
        except KeyError:
            raise ParameterError(_unknown("parameter", key, self.specs)) from None

    def enabled(self, effect: str) -> bool:
        """Return whether the named effect is switched on."""
        try:
            return self.effects[effect]
        except KeyError:
            raise ParameterError(_unknown("effect", effect, self.effects)) from None

    def draw(self, rng: np.random.Generator) -> RegimeParams:
        """Return a copy with every ``per_trial`` parameter drawn uniformly from its range.

        Parameters fixed with ``--set`` are not redrawn. Keys are drawn in sorted order so
        the same seed gives the same trial whatever the file's layout. Then the enabled
        latents (``physics/latent.py``) move the parameters they couple, after every
        other draw: with them off, the trial is what it was without them.
        """
        specs = dict(self.specs)
        for key in sorted(specs):
            spec = specs[key]
            if spec.per_trial and key not in self.overrides \
                    and spec.lo is not None and spec.hi is not None:
                specs[key] = replace(spec, value=float(rng.uniform(spec.lo, spec.hi)))
        moved, ell = couple(specs, self.latents, self.effects, self.overrides, rng)
        for key, value in moved.items():
            specs[key] = replace(specs[key], value=value)
        return replace(self, specs=specs, latent_values=ell)

    def values(self) -> dict[str, float]:
        """Return ``{key: value}`` for the trial metadata."""
        return {k: self.specs[k].value for k in sorted(self.specs)}


def _unknown(kind: str, key: str, known: Iterable[str]) -> str:
    names = sorted(known)
    close = [n for n in names if key.split(".")[-1] in n][:5]
    hint = f"; did you mean {', '.join(close)}?" if close else f"; known: {', '.join(names)}"
    return f"unknown {kind} {key!r}{hint}"


def parse_set(items: Iterable[str]) -> dict[str, float]:
    """Parse ``--set key=value`` strings into a mapping of floats."""
    out: dict[str, float] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ParameterError(f"--set {item!r}: expected key=value, e.g. sponge.k1=1500")
        try:
            out[key.strip()] = float(value)
        except ValueError:
            raise ParameterError(f"--set {item!r}: value {value!r} is not a number") from None
    return out


def parse_effects(spec: str | None) -> dict[str, bool]:
    """Parse ``+name,-name`` (a bare name means on) into ``{name: enabled}``."""
    out: dict[str, bool] = {}
    for token in (spec or "").split(","):
        token = token.strip()
        if not token:
            continue
        on = not token.startswith("-")
        out[token.lstrip("+-")] = on
    return out


def load_regime(surface: str, tool: str, *, overrides: Mapping[str, float] | None = None,
                effects: Mapping[str, bool] | None = None) -> RegimeParams:
    """Resolve the parameters of a regime from the data file, overrides and effect switches."""
    check_regime(surface, tool)
    doc = _load_document()
    raw: dict[str, Any] = {}
    raw.update(_flatten(doc.get("common", {})))
    raw.update(_flatten(doc.get("surface", {}).get(surface, {})))
    raw.update(_flatten(doc.get("tool", {}).get(tool, {})))
    specs = {key: ParamSpec.parse(key, value) for key, value in raw.items()}
    overrides = dict(overrides or {})
    for key, value in overrides.items():
        if key not in specs:
            raise ParameterError(_unknown("parameter", key, specs))
        specs[key] = replace(specs[key], value=value, per_trial=False)
    switches = {str(k): bool(v) for k, v in doc.get("effects", {}).items()}
    for name, on in (effects or {}).items():
        if name not in switches:
            raise ParameterError(_unknown("effect", name, switches))
        switches[name] = on
    latents = parse_latents(doc.get("latent", {}))
    try:
        check_latents(latents, specs, switches)
    except LatentError as exc:
        raise ParameterError(str(exc)) from None
    return RegimeParams(surface=surface, tool=tool, specs=specs, effects=switches,
                        overrides=overrides, latents=latents)
