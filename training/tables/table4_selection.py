"""Table IV's label-free context selection: pick a stored context from raw inputs alone.

Every regime's support trials make one bank entry of segment descriptors
(``runtime/context_select.py``); test segments are matched against the bank, and each
regime in turn is held out to score the out-of-distribution flag (AUROC).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from physics.trial import Trial
from runtime.adapt import trial_arrays
from runtime.context_select import Selector, auroc, segment_descriptors
from runtime.onnx_runtime import Runtime

__all__ = ["desc", "desc_each", "selection"]


def desc(rt: Runtime, trials: list[Trial], cfg: Any) -> np.ndarray:
    """Return the descriptors of all trials' segments, stacked (cfg: a Table4Config)."""
    return np.concatenate(desc_each(rt, trials, cfg))


def desc_each(rt: Runtime, trials: list[Trial], cfg: Any) -> list[np.ndarray]:
    """Return each trial's segment descriptors (cfg: a Table4Config)."""
    xs = [trial_arrays(t, rt.spec.feature_names)[0] for t in trials]
    return segment_descriptors(rt, xs, seconds=cfg.selection_seconds, kind=cfg.selection_kind)


def selection(bank: dict[str, np.ndarray], queries: dict[str, list[np.ndarray]]
               ) -> dict[str, Any]:
    """Selection accuracy (per 2 s segment and per trial) and OOD AUROC per held-out regime."""
    names = sorted(bank)
    sel = Selector.fit(bank)
    seg_hits, trial_hits = [], []
    for name in names:
        for d in queries[name]:
            if len(d):
                seg_hits += [s == name for s in sel.select(d)]
                trial_hits.append(sel.rank(d)[0] == name)
    ood: dict[str, float] = {}
    for held in names:
        if len(names) < 3:
            break
        sub = Selector.fit({n: bank[n] for n in names if n != held})
        pos = np.concatenate([sub.ood_score(d) for d in queries[held] if len(d)])
        neg = np.concatenate([sub.ood_score(d) for n in names if n != held
                              for d in queries[n] if len(d)])
        ood[held] = auroc(pos, neg)
    return {"segment_accuracy": float(np.mean(seg_hits)) if seg_hits else float("nan"),
            "trial_accuracy": float(np.mean(trial_hits)) if trial_hits else float("nan"),
            "n_segments": len(seg_hits), "n_trials": len(trial_hits), "ood_auroc": ood}
