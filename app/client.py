"""The Python client of the tipforce service, sync and async, on httpx.

::

    from app.client import Client

    with Client("http://127.0.0.1:8000", api_key="tfk_…") as tf:
        job = tf.adapt(["t1.parquet", "t2.parquet"], model="tipforce-lstm@production",
                       surface="steel", tool="hard")           # waits for the job
        force = tf.infer("tipforce-lstm", windows, surface="steel", tool="hard")
        force.newton                                           # numpy array (B,)

``AsyncClient`` has the same methods as coroutines. Every non-2xx answer raises
``ApiError`` with the server's error ``code`` (``not_found``, ``invalid_upload``, …), the
HTTP ``status`` and its message.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from numpy.typing import NDArray

from app.stream_client import (
    AsyncStream,
    Stream,
    StreamClosed,
    StreamError,
    open_async_stream,
    open_stream,
)

__all__ = [
    "ApiError",
    "AsyncClient",
    "AsyncStream",
    "Client",
    "Force",
    "JobFailedError",
    "Stream",
    "StreamClosed",
    "StreamError",
    "open_async_stream",
    "open_stream",
]

FINAL_STATES = ("succeeded", "failed", "cancelled")


class ApiError(Exception):
    """The server answered an error; ``code`` is stable, ``message`` says what to do."""

    def __init__(self, status: int, code: str, message: str,
                 details: dict[str, Any] | None = None) -> None:
        super().__init__(f"[{status} {code}] {message}")
        self.status, self.code, self.message = status, code, message
        self.details = details or {}


class JobFailedError(Exception):
    """An adaptation job ended in ``failed`` or ``cancelled``."""

    def __init__(self, job: dict[str, Any]) -> None:
        super().__init__(f"adaptation job {job['id']} {job['state']}: {job.get('error')}")
        self.job = job


@dataclass(frozen=True)
class Force:
    """Estimated tip force at the last sample of each window, and the context used."""

    adc: NDArray[np.float32]
    newton: NDArray[np.float32]
    model: str
    version: str
    parameters: dict[str, Any]


def _raise_for(r: httpx.Response) -> None:
    if r.is_success:
        return
    try:
        body = r.json()
    except ValueError:
        raise ApiError(r.status_code, "http_error", r.text[:500]) from None
    err = body.get("error") if isinstance(body, dict) else None
    if isinstance(err, dict):
        raise ApiError(r.status_code, str(err.get("code")), str(err.get("message")),
                       err.get("details"))
    code = {400: "invalid", 401: "unauthorized", 403: "forbidden", 404: "not_found",
            413: "payload_too_large", 429: "rate_limited", 503: "unavailable"}.get(
                r.status_code, "http_error")
    raise ApiError(r.status_code, code, str(err if err is not None else body))


def _infer_body(windows: NDArray[Any], surface: str | None, tool: str | None,
                context_id: int | None) -> dict[str, Any]:
    x = np.asarray(windows, dtype=np.float32)
    if x.ndim == 2:
        x = x[None]
    params: dict[str, Any] = {}
    if context_id is not None:
        params["context_id"] = int(context_id)
    if surface is not None or tool is not None:
        params.update(surface=surface, tool=tool)
    body: dict[str, Any] = {"inputs": [{"name": "window", "shape": list(x.shape),
                                        "datatype": "FP32", "data": x.reshape(-1).tolist()}]}
    if params:
        body["parameters"] = params
    return body


def _force(body: dict[str, Any]) -> Force:
    outs = {o["name"]: np.asarray(o["data"], dtype=np.float32) for o in body["outputs"]}
    return Force(adc=outs["force_adc"], newton=outs["force_n"], model=body["model_name"],
                 version=body["model_version"], parameters=body.get("parameters", {}))


def _encode(body: dict[str, Any]) -> dict[str, Any]:
    """Return httpx arguments sending a JSON body (pydantic-core: ~7× faster than json)."""
    from pydantic_core import to_json

    return {"content": to_json(body), "headers": {"Content-Type": "application/json"}}


def _infer_path(model: str, version: str | int | None) -> str:
    if version is None:
        return f"/v2/models/{model}/infer"
    return f"/v2/models/{model}/versions/{version}/infer"


def _files(trials: Sequence[str | Path | tuple[str, bytes]]) -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for t in trials:
        if isinstance(t, tuple):
            name, data = t
        else:
            path = Path(t)
            name, data = path.name, path.read_bytes()
        out.append(("trials", (name, data, "application/octet-stream")))
    return out


class Client:
    """A synchronous client; use it as a context manager or call ``close()``."""

    def __init__(self, base_url: str, *, api_key: str | None = None, timeout: float = 30.0,
                 transport: httpx.BaseTransport | None = None) -> None:
        headers = {"Authorization": f"Bearer {api_key}"} if api_key else {}
        self._http = httpx.Client(base_url=base_url, headers=headers, timeout=timeout,
                                  transport=transport)

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the connection pool."""
        self._http.close()

    def _json(self, method: str, path: str, **kwargs: Any) -> Any:
        r = self._http.request(method, path, **kwargs)
        _raise_for(r)
        return r.json()

    def ready(self) -> bool:
        """Return whether the server is ready (database reachable and migrated)."""
        return self._http.get("/v2/health/ready").status_code == 200

    def infer(self, model: str, windows: NDArray[Any], *, version: str | int | None = None,
              surface: str | None = None, tool: str | None = None,
              context_id: int | None = None) -> Force:
        """Estimate force for raw windows (B, T, 24) or one (T, 24) under a context."""
        return _force(self._json("POST", _infer_path(model, version),
                                 **_encode(_infer_body(windows, surface, tool, context_id))))

    def models(self) -> list[dict[str, Any]]:
        """List registered models."""
        out: list[dict[str, Any]] = self._json("GET", "/models")
        return out

    def model(self, ref: str) -> dict[str, Any]:
        """Show a version (``name``, ``name@3`` or ``name@alias``)."""
        out: dict[str, Any] = self._json("GET", f"/models/{ref}")
        return out

    def set_alias(self, name: str, alias: str, version: int, note: str = "") -> dict[str, Any]:
        """Point ``name@alias`` at a version (needs an admin key)."""
        out: dict[str, Any] = self._json("PUT", f"/models/{name}/aliases/{alias}",
                                         json={"version": version, "note": note})
        return out

    def contexts(self, model: str | None = None) -> list[dict[str, Any]]:
        """List active contexts (of one model version, or all)."""
        out: list[dict[str, Any]] = self._json(
            "GET", "/contexts", params={"model": model} if model else None)
        return out

    def context(self, context_id: int) -> dict[str, Any]:
        """Show a context with its current revision."""
        out: dict[str, Any] = self._json("GET", f"/contexts/{context_id}")
        return out

    def context_history(self, context_id: int) -> list[dict[str, Any]]:
        """Return a context's revisions."""
        out: list[dict[str, Any]] = self._json("GET", f"/contexts/{context_id}/history")
        return out

    def submit_adaptation(self, trials: Sequence[str | Path | tuple[str, bytes]], *,
                          model: str, surface: str, tool: str, mode: str = "z"
                          ) -> dict[str, Any]:
        """Upload support trials; return the queued job (202) without waiting."""
        out: dict[str, Any] = self._json(
            "POST", "/adaptations", files=_files(trials),
            data={"model": model, "surface": surface, "tool": tool, "mode": mode})
        return out

    def job(self, job_id: str) -> dict[str, Any]:
        """Return an adaptation job."""
        out: dict[str, Any] = self._json("GET", f"/adaptations/{job_id}")
        return out

    def wait(self, job_id: str, *, timeout_s: float = 300.0, poll_s: float = 0.2
             ) -> dict[str, Any]:
        """Poll a job until it succeeds; raise JobFailedError or TimeoutError otherwise."""
        deadline = time.monotonic() + timeout_s
        while True:
            job = self.job(job_id)
            if job["state"] in FINAL_STATES:
                if job["state"] != "succeeded":
                    raise JobFailedError(job)
                return job
            if time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} still {job['state']} after {timeout_s} s")
            time.sleep(poll_s)

    def adapt(self, trials: Sequence[str | Path | tuple[str, bytes]], *, model: str,
              surface: str, tool: str, mode: str = "z", timeout_s: float = 300.0
              ) -> dict[str, Any]:
        """Upload support trials and wait for the new context; return the finished job."""
        job = self.submit_adaptation(trials, model=model, surface=surface, tool=tool,
                                     mode=mode)
        return self.wait(job["id"], timeout_s=timeout_s)


class AsyncClient:
    """The same API as ``Client``, as coroutines (``async with AsyncClient(...) as tf``)."""

    def __init__(self, base_url: str, *, api_key: str | None = None, timeout: float = 30.0,
                 transport: httpx.AsyncBaseTransport | None = None) -> None:
        headers = {"Authorization": f"Bearer {api_key}"} if api_key else {}
        self._http = httpx.AsyncClient(base_url=base_url, headers=headers, timeout=timeout,
                                       transport=transport)

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        """Close the connection pool."""
        await self._http.aclose()

    async def _json(self, method: str, path: str, **kwargs: Any) -> Any:
        r = await self._http.request(method, path, **kwargs)
        _raise_for(r)
        return r.json()

    async def ready(self) -> bool:
        """Return whether the server is ready."""
        return (await self._http.get("/v2/health/ready")).status_code == 200

    async def infer(self, model: str, windows: NDArray[Any], *,
                    version: str | int | None = None, surface: str | None = None,
                    tool: str | None = None, context_id: int | None = None) -> Force:
        """Estimate force for raw windows under a context."""
        return _force(await self._json("POST", _infer_path(model, version),
                                       **_encode(_infer_body(windows, surface, tool, context_id))))

    async def models(self) -> list[dict[str, Any]]:
        """List registered models."""
        out: list[dict[str, Any]] = await self._json("GET", "/models")
        return out

    async def model(self, ref: str) -> dict[str, Any]:
        """Show a version."""
        out: dict[str, Any] = await self._json("GET", f"/models/{ref}")
        return out

    async def contexts(self, model: str | None = None) -> list[dict[str, Any]]:
        """List active contexts."""
        out: list[dict[str, Any]] = await self._json(
            "GET", "/contexts", params={"model": model} if model else None)
        return out

    async def context(self, context_id: int) -> dict[str, Any]:
        """Show a context."""
        out: dict[str, Any] = await self._json("GET", f"/contexts/{context_id}")
        return out

    async def submit_adaptation(self, trials: Sequence[str | Path | tuple[str, bytes]], *,
                                model: str, surface: str, tool: str, mode: str = "z"
                                ) -> dict[str, Any]:
        """Upload support trials; return the queued job."""
        out: dict[str, Any] = await self._json(
            "POST", "/adaptations", files=_files(trials),
            data={"model": model, "surface": surface, "tool": tool, "mode": mode})
        return out

    async def job(self, job_id: str) -> dict[str, Any]:
        """Return an adaptation job."""
        out: dict[str, Any] = await self._json("GET", f"/adaptations/{job_id}")
        return out

    async def wait(self, job_id: str, *, timeout_s: float = 300.0, poll_s: float = 0.2
                   ) -> dict[str, Any]:
        """Poll a job until it succeeds; raise JobFailedError or TimeoutError otherwise."""
        deadline = time.monotonic() + timeout_s
        while True:
            job = await self.job(job_id)
            if job["state"] in FINAL_STATES:
                if job["state"] != "succeeded":
                    raise JobFailedError(job)
                return job
            if time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} still {job['state']} after {timeout_s} s")
            await asyncio.sleep(poll_s)

    async def adapt(self, trials: Sequence[str | Path | tuple[str, bytes]], *, model: str,
                    surface: str, tool: str, mode: str = "z", timeout_s: float = 300.0
                    ) -> dict[str, Any]:
        """Upload support trials and wait for the new context."""
        job = await self.submit_adaptation(trials, model=model, surface=surface, tool=tool,
                                           mode=mode)
        return await self.wait(job["id"], timeout_s=timeout_s)
