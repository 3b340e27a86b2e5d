"""Prometheus metrics of the stream endpoint (on prometheus-client's default registry)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from prometheus_client import Counter, Histogram

FRAMES = Counter("tipforce_stream_frames_total",
                 "Stream frames answered with estimates, by model version.", ["model"])
FRAME_ERRORS = Counter("tipforce_stream_frame_errors_total",
                       "Stream messages answered with an error (stream kept), by code.",
                       ["code"])
CLOSES = Counter("tipforce_stream_closes_total",
                 "Streams closed by the server, by close code.", ["code"])
FRAME_SECONDS = Histogram("tipforce_stream_frame_seconds",
                          "Server time per frame: taken from the socket → estimates written.",
                          buckets=(0.0002, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05,
                                   0.1, 0.25, 1))
TICK_ROWS = Histogram("tipforce_stream_tick_frames", "Frames stepped together per tick.",
                      buckets=(1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024))


def observe_many(hist: Histogram, values: NDArray[np.float64]) -> None:
    """Observe every value at once: what ``hist.observe`` does per value, in one pass.

    Written by hand because prometheus-client has no bulk observe, and a call per frame
    (a Python loop over the buckets, a lock per increment; an mmap write per increment
    in multiprocess mode) was one of the larger items of the stream's per-frame cost.
    It uses the histogram's own value objects (``_upper_bounds``, ``_buckets``,
    ``_sum``, as ``Histogram.observe`` does), so it works in multiprocess mode too;
    tests/app/test_stream_metrics.py checks the exposition equals per-value observes,
    so a change inside the library fails there, not silently.
    """
    if not len(values):
        return
    bounds = np.asarray(hist._upper_bounds, np.float64)
    # observe() counts a value in the first bucket whose bound is >= it
    counts = np.bincount(np.searchsorted(bounds, values, side="left"), minlength=len(bounds))
    hist._sum.inc(float(np.sum(values)))
    for i in np.flatnonzero(counts):
        hist._buckets[i].inc(int(counts[i]))
