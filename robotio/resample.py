"""Offline alignment and resampling of recorded streams onto the trial format's 300 Hz grid.

Every stream (a topic, or the RTDE log) keeps its own clock stamps. The importer

1. checks the stamps (finite, strictly increasing) and measures each stream's rate;
2. finds gaps (a step longer than ``gap_factor`` median periods) and keeps only the time
   intervals where *every* stream is continuous: gaps are reported, never bridged;
3. re-grids each stream uniformly near its own rate (linear interpolation between
   neighbouring samples, which only moves samples by their jitter), then changes the rate
   to 300 Hz with ``scipy.signal.resample_poly`` — a polyphase FIR with the anti-aliasing
   low-pass built in (500 → 300 Hz is up 3 / down 5). The output samples fall on one common
   grid ``t0 + k / 300`` shared by all streams, so they are aligned on their stamps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from robotio.errors import GapError, StampError, TooShortError

RATE_HZ = 300.0
#: A step longer than this many median sample periods is a gap.
GAP_FACTOR = 3.0
#: The largest up/down factor of the rational rate change (e.g. 500 → 300 is 3/5).
MAX_DENOMINATOR = 64


@dataclass(frozen=True)
class Series:
    """One recorded stream: stamps (s) and values, one row per message or log line."""

    name: str  # topic name, or "rtde" for a log
    t: np.ndarray  # (n,) seconds, strictly increasing
    values: np.ndarray  # (n, k)
    columns: tuple[str, ...]
    stamp_column: str | None = None  # a log's time column (errors name it, not a topic)

    @property
    def rate_hz(self) -> float:
        """The stream's rate from its median period (robust to jitter and gaps)."""
        return float(1.0 / np.median(np.diff(self.t)))


@dataclass(frozen=True)
class Gap:
    """A stretch with no samples on one stream."""

    stream: str
    start_s: float  # last stamp before the gap
    end_s: float  # first stamp after it

    def describe(self, origin: float = 0.0) -> str:
        return (f"{self.stream}: no sample for {self.end_s - self.start_s:.3f} s between "
                f"t = {self.start_s - origin:.3f} s and {self.end_s - origin:.3f} s")


@dataclass
class Segment:
    """A continuous stretch of every stream on the common 300 Hz grid."""

    t0: float  # absolute stamp of the first sample (the recording's clock)
    data: dict[str, np.ndarray]  # column → (n,)

    @property
    def n(self) -> int:
        return len(next(iter(self.data.values())))


@dataclass
class Alignment:
    """The import's result: the segments kept and what was left out, and why."""

    segments: list[Segment]
    gaps: list[Gap] = field(default_factory=list)
    dropped: list[str] = field(default_factory=list)  # too-short pieces, described
    rates_hz: dict[str, float] = field(default_factory=dict)
    origin: float = 0.0  # first stamp of the recording, for relative times in messages


def check_stamps(name: str, t: np.ndarray, *, source: str, min_samples: int = 2) -> None:
    """Raise StampError (naming the topic, the index and the time) unless t strictly increases."""
    if len(t) < min_samples:
        raise TooShortError(f"{len(t)} message(s); need at least {min_samples}", source=source,
                            topic=name)
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise StampError(f"stamp {bad[0]} is not a finite number", source=source, topic=name)
    steps = np.diff(t)
    back = np.flatnonzero(steps <= 0)
    if back.size:
        i = int(back[0]) + 1
        kind = "repeats" if steps[i - 1] == 0 else "goes back"
        raise StampError(
            f"stamps must increase: message {i} {kind} ({t[i] - t[0]:.6f} s after the first, "
            f"after {t[i - 1] - t[0]:.6f} s)", source=source, topic=name,
            time_s=float(t[i] - t[0]))


def find_gaps(series: Series, gap_factor: float = GAP_FACTOR) -> list[Gap]:
    """The steps of a stream longer than gap_factor median periods."""
    steps = np.diff(series.t)
    limit = gap_factor * float(np.median(steps))
    return [Gap(series.name, float(series.t[i]), float(series.t[i + 1]))
            for i in np.flatnonzero(steps > limit)]


def _intervals(series: Series, gaps: list[Gap]) -> list[tuple[float, float]]:
    edges = [float(series.t[0])]
    for g in gaps:
        edges += [g.start_s, g.end_s]
    edges.append(float(series.t[-1]))
    return [(edges[i], edges[i + 1]) for i in range(0, len(edges), 2)]


def _intersect(a: list[tuple[float, float]], b: list[tuple[float, float]]
               ) -> list[tuple[float, float]]:
    out = []
    for a0, a1 in a:
        for b0, b1 in b:
            lo, hi = max(a0, b0), min(a1, b1)
            if hi > lo:
                out.append((lo, hi))
    return out


def resample_series(series: Series, t0: float, n: int, rate_hz: float = RATE_HZ) -> np.ndarray:
    """Values of a stream at ``t0 + k / rate_hz`` (k < n), anti-aliased; shape (n, k).

    ``[t0, t0 + (n - 1) / rate_hz]`` must lie inside the stream's stamps.
    """
    from scipy.signal import resample_poly

    ratio = Fraction(rate_hz / series.rate_hz).limit_denominator(MAX_DENOMINATOR)
    up, down = ratio.numerator, ratio.denominator
    grid_rate = rate_hz * down / up  # near the native rate, exactly up/down of the output
    span = (n - 1) / rate_hz
    m = int(np.floor(span * grid_rate + 1e-9)) + 1
    t_grid = t0 + np.arange(m) / grid_rate
    t_grid = np.minimum(t_grid, series.t[-1])  # float round-off at the end
    regrid = np.column_stack([np.interp(t_grid, series.t, series.values[:, j])
                              for j in range(series.values.shape[1])])
    if up == down:
        out = regrid
    else:
        # The polyphase branches' DC gains differ by ~1e-4, which rippled large offsets
        # (q ≈ ±1.57 rad, FSR ≈ 300 counts): resample around the mean, add it back exact.
        # padtype="line": extend the ends along their trend, not with zeros (no edge dip).
        mean = regrid.mean(axis=0)
        out = resample_poly(regrid - mean, up, down, axis=0, padtype="line") + mean
    if len(out) < n:  # the last output sample can fall just past the re-grid
        out = np.vstack([out, np.repeat(out[-1:], n - len(out), axis=0)])
    return np.asarray(out[:n], dtype=np.float64)


def align(streams: list[Series], *, source: str, rate_hz: float = RATE_HZ,
          gap_factor: float = GAP_FACTOR, min_seconds: float = 1.0,
          split_gaps: bool = True) -> Alignment:
    """Cut the recording into stretches where every stream is continuous, each on 300 Hz.

    With ``split_gaps=False`` the first gap raises GapError (topic and time). Pieces shorter
    than ``min_seconds`` are dropped and listed; if nothing is left, TooShortError.
    """
    for s in streams:
        check_stamps(s.name, s.t, source=source)
    origin = min(float(s.t[0]) for s in streams)
    gaps = [g for s in streams for g in find_gaps(s, gap_factor)]
    gaps.sort(key=lambda g: g.start_s)
    if gaps and not split_gaps:
        g = gaps[0]
        column = next(s.stamp_column for s in streams if s.name == g.stream)
        raise GapError(f"{g.describe(origin)} (more than {gap_factor:g} sample periods); "
                       f"import with gap splitting to keep the continuous pieces",
                       source=source, topic=None if column else g.stream, column=column,
                       time_s=g.start_s - origin)
    common = _intervals(streams[0], [g for g in gaps if g.stream == streams[0].name])
    for s in streams[1:]:
        common = _intersect(common, _intervals(s, [g for g in gaps if g.stream == s.name]))
    result = Alignment(segments=[], gaps=gaps, rates_hz={s.name: s.rate_hz for s in streams},
                       origin=origin)
    for lo, hi in common:
        n = int(np.floor((hi - lo) * rate_hz + 1e-9)) + 1
        if n < min_seconds * rate_hz:
            result.dropped.append(f"{lo - origin:.3f}–{hi - origin:.3f} s ({n} samples at "
                                  f"{rate_hz:g} Hz, shorter than {min_seconds:g} s)")
            continue
        data: dict[str, np.ndarray] = {}
        for s in streams:
            values = resample_series(s, lo, n, rate_hz)
            data.update({c: values[:, j] for j, c in enumerate(s.columns)})
        result.segments.append(Segment(t0=lo, data=data))
    if not result.segments:
        spans = ", ".join(f"{lo - origin:.3f}–{hi - origin:.3f} s" for lo, hi in common)
        raise TooShortError(
            f"no stretch where every stream is continuous for {min_seconds:g} s "
            f"(continuous overlaps: {spans or 'none'}; streams: "
            + ", ".join(f"{s.name} {s.t[0] - origin:.3f}–{s.t[-1] - origin:.3f} s"
                        for s in streams) + ")", source=source)
    return result
