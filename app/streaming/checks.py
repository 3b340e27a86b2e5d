"""Checks of a stream frame, and how a stream names its context: pure functions."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from client.wire import Frame, FrameError
from registry.services import Context


def check_frame(f: Frame, *, last_seq: int, features: Sequence[Any], max_rows: int,
                window_t: int | None) -> None:
    """Raise a FrameError naming what is wrong with ``f`` (the state stays untouched).

    ``features`` are the model's inputs in order (objects with a ``name``); ``window_t``
    is the window length of a window-mode stream, None for a stateful one.
    """
    if f.seq <= last_seq:
        raise FrameError("out_of_order", f"seq {f.seq} is not after the last accepted "
                         f"seq {last_seq}: duplicate or out of order, frame ignored", f.seq)
    rows, width = f.rows.shape
    if width != len(features):
        names = ", ".join(str(c.name) for c in features)
        raise FrameError("bad_width", f"samples have {width} values, expected "
                         f"{len(features)} (the model's inputs in order: {names})", f.seq)
    if rows == 0 or rows > max_rows:
        raise FrameError("bad_rows", f"frame has {rows} samples; send 1 to {max_rows}", f.seq)
    if window_t is not None and rows % window_t:
        raise FrameError("bad_rows", f"window mode: {rows} rows are not whole windows of "
                         f"{window_t} samples", f.seq)
    if not np.isfinite(f.rows).all():
        r, c = (int(i[0]) for i in np.nonzero(~np.isfinite(f.rows)))
        raise FrameError("not_finite", f"NaN or infinite value at sample {r}, feature "
                         f"{features[c].name!r}; frame ignored", f.seq)


def half_width_of(ctx: Context | None) -> float | None:
    """Return a context's conformal interval half-width (ADC), if its revision stores one."""
    readout = ctx.current.readout if ctx is not None else None
    return None if readout is None else readout.interval_adc


def label(ctx: Context | None) -> str:
    """Return a context's short label for the live board (its label values)."""
    if ctx is None:
        return "baseline"
    return f"{'×'.join(ctx.labels.values())} r{ctx.current_revision}"


def describe(ctx: Context | None) -> dict[str, Any] | None:
    """Return what a client is told about a context (None: the baseline z₀).

    ``labels`` name it by the version's context labels; a swab context keeps ``surface``
    and ``tool`` beside them.
    """
    if ctx is None:
        return None
    out: dict[str, Any] = {"id": ctx.id, "labels": dict(ctx.labels),
                           "context_key": ctx.context_key, "revision": ctx.current_revision}
    if ctx.surface is not None or ctx.tool is not None:
        out.update(surface=ctx.surface, tool=ctx.tool)
    return out
