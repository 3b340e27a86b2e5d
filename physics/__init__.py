"""The swabbing simulator and the trial format (numpy/scipy; no torch).

Public API (everything else is internal and may change)::

    from physics import simulate_trial, replay_trial, write_benchmark, load_regime
    from physics import Trial, read_trial, write_trial

* ``simulate_trial(surface, tool, *, seed, overrides=None, effects=None) -> Trial`` —
  one simulated trial; the same seed gives the same bytes.
* ``replay_trial(trial, *, overrides=None, effects=None, seed=None) -> Trial`` — the sensor
  channels the simulator predicts for a recorded trial's joint trajectory (with the
  trial's recorded parameters, switches and seed: a simulated trial comes back exactly).
* ``write_benchmark(out, *, seed=0, oracle=0, fmt="parquet") -> Path`` — the nine-regime
  benchmark with its ``manifest.json`` (read it with ``physics.dataset.Dataset``).
* ``load_regime(surface, tool, *, overrides=None, effects=None) -> RegimeParams``.
* ``Trial``, ``read_trial``, ``write_trial`` — the trial format (``physics.trial``).

Names are imported lazily so ``import physics.trial`` stays light for the serving path.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "simulate_trial": "physics.simulate",
    "replay_trial": "physics.replay",
    "write_benchmark": "physics.benchmark",
    "load_regime": "physics.params",
    "Trial": "physics.trial",
    "read_trial": "physics.trial",
    "write_trial": "physics.trial",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'physics' has no attribute {name!r}")
