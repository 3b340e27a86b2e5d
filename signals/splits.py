"""Trial-level splits stratified over an experiment grid (e.g. speed × load).

A recording campaign is often a grid: every drive speed at every load level. A random
hold-out can leave a whole load level out of training, or test only slow sweeps; a
stratified one holds out trials so that every speed and every load level keeps its share.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def stratified_holdout(cells: Sequence[tuple[int, int]], fraction: float, seed: int
                       ) -> list[int]:
    """Return the indices of ⌈fraction·n⌉ trials to hold out, spread over a 2-D grid.

    ``cells`` gives each trial's (row, column) on the grid, e.g. (speed, load). Held-out
    trials are taken round-robin over the rows in a seeded order, each time from the
    column that has been held out least so far (ties broken by a seeded permutation), so
    the held-out set covers the rows evenly and the columns as evenly as the grid allows.
    """
    n = len(cells)
    if not 0 < fraction < 1:
        raise ValueError(f"hold-out fraction must be in (0, 1), got {fraction}")
    if n < 2:
        raise ValueError(f"a hold-out needs at least 2 trials, got {n}")
    m = min(n - 1, max(1, math.ceil(fraction * n - 1e-9)))
    rng = np.random.default_rng([seed, 0x5A17])
    rows = sorted({r for r, _ in cells})
    cols = sorted({c for _, c in cells})
    col_rank = {c: int(k) for c, k in zip(cols, rng.permutation(len(cols)), strict=True)}
    row_order = [rows[i] for i in rng.permutation(len(rows))]
    used: dict[int, int] = dict.fromkeys(cols, 0)
    free = set(range(n))
    out: list[int] = []
    while len(out) < m:
        progressed = False
        for r in row_order:
            if len(out) >= m:
                break
            options = [i for i in free if cells[i][0] == r]
            if not options:
                continue
            best = min(options, key=lambda i: (used[cells[i][1]], col_rank[cells[i][1]], i))
            out.append(best)
            free.discard(best)
            used[cells[best][1]] += 1
            progressed = True
        if not progressed:
            break
    return sorted(out)
