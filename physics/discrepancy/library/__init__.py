"""The effect library: every module here defines one ``EFFECT`` (see ``base.Effect``).

Adding an effect is adding a module; the registry below finds it, orders it by
``Effect.order`` and the engine asks the objects, never their names.
"""

from __future__ import annotations

import importlib
import pkgutil

from physics.discrepancy.library.base import Context, Effect, Form, Variant

__all__ = ["EFFECTS", "Context", "Effect", "Form", "Variant", "experiment", "get"]


def _discover() -> dict[str, Effect]:
    found: list[Effect] = []
    for info in pkgutil.iter_modules(__path__):
        if info.name == "base":
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        effect = getattr(module, "EFFECT", None)
        if isinstance(effect, Effect):
            found.append(effect)
    return {e.name: e for e in sorted(found, key=lambda e: e.order)}


#: Every effect of the vocabulary, in vocabulary order.
EFFECTS: dict[str, Effect] = _discover()


def get(name: str) -> Effect:
    """Return the effect object of a vocabulary name."""
    return EFFECTS[name]


def experiment(a: str, b: str) -> str:
    """Return the experiment that tells effect a from effect b (either may know it)."""
    ea, eb = EFFECTS.get(a), EFFECTS.get(b)
    for one, other in ((ea, b), (eb, a)):
        if one is not None and other in one.tells_apart:
            return one.tells_apart[other]
    sa = ea.signature if ea is not None else a
    sb = eb.signature if eb is not None else b
    return f"{sa} versus {sb}"
