"""Prometheus metrics of the service (process-wide, on prometheus-client's registry).

Requests are labelled by route *template* (``/v2/models/{name}/infer``), never by the raw
path, and by a known method or ``other``; inference failures by a model name that resolved
to a version, or ``unknown``: label cardinality stays bounded whatever clients send.
"""

from __future__ import annotations

import atexit
import os
import time
from typing import Any

from prometheus_client import (
    CONTENT_TYPE_LATEST,
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    generate_latest,
    multiprocess,
)
from starlette.types import ASGIApp, Message, Receive, Scope, Send

REQUESTS = Counter("tipforce_http_requests_total", "HTTP requests by method, route and status.",
                   ["method", "route", "status"])
LATENCY = Histogram("tipforce_http_request_seconds", "HTTP request latency by route.",
                    ["method", "route"],
                    buckets=(0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.25, 0.5, 1,
                             2.5, 5, 10))
INFER = Counter("tipforce_inference_windows_total", "Windows inferred, by model version.",
                ["model", "version"])
INFER_FAILURES = Counter("tipforce_inference_failures_total",
                         "Inference requests that failed, by model and error code.",
                         ["model", "code"])
INFER_COMPUTE = Histogram("tipforce_inference_compute_seconds",
                          "ONNX Runtime time per inference request.", ["model"],
                          buckets=(0.0001, 0.0002, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.05,
                                   0.1, 1))
GRPC_REQUESTS = Counter("tipforce_grpc_requests_total",
                        "OIP gRPC calls by method and status code.", ["method", "code"])
GRPC_LATENCY = Histogram("tipforce_grpc_request_seconds", "OIP gRPC call latency by method.",
                         ["method"], buckets=(0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05,
                                              0.1, 0.25, 0.5, 1, 2.5, 5, 10))
JOB_EVENTS = Counter("tipforce_adaptation_jobs_total",
                     "Adaptation job state changes seen by this process, by new state.",
                     ["state"])
# multiprocess_mode: with `serve --workers N` the gauges are summed over live processes.
JOBS_ACTIVE = Gauge("tipforce_adaptation_jobs_running",
                    "Adaptation jobs running in this process now.", multiprocess_mode="livesum")
ACTIVE_STREAMS = Gauge("tipforce_active_streams", "Open inference streams (WebSocket).",
                       multiprocess_mode="livesum")


#: The request methods counted by name; any other (a client may send any token) is "other".
_METHODS = frozenset({"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"})


def job_event(state: str) -> None:
    """Count one job entering a state."""
    JOB_EVENTS.labels(state=state).inc()


def render() -> tuple[bytes, str]:
    """Return the exposition text and its content type (of all processes with --workers)."""
    if os.environ.get("PROMETHEUS_MULTIPROC_DIR"):  # `tipforce serve --workers N`
        registry = CollectorRegistry()
        multiprocess.MultiProcessCollector(registry)  # type: ignore[no-untyped-call]
        return generate_latest(registry), CONTENT_TYPE_LATEST
    return generate_latest(), CONTENT_TYPE_LATEST


if os.environ.get("PROMETHEUS_MULTIPROC_DIR"):  # a process leaving drops its live gauges
    atexit.register(lambda: multiprocess.mark_process_dead(os.getpid()))  # type: ignore[no-untyped-call]


class MetricsMiddleware:
    """Count and time every HTTP request by its route template."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = {"code": 500}

        async def send_wrapper(message: Message) -> None:
            if message["type"] == "http.response.start":
                status["code"] = int(message["status"])
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            route: Any = scope.get("route")
            template = getattr(route, "path", None) or "unmatched"
            method = scope.get("method", "")
            method = method if method in _METHODS else "other"  # clients choose any word
            REQUESTS.labels(method, template, str(status["code"])).inc()
            LATENCY.labels(method, template).observe(time.perf_counter() - start)
