"""Prometheus metrics of the stream endpoint (on prometheus-client's default registry)."""

from __future__ import annotations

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
