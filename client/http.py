"""The Python client of the tipforce service, sync and async, on httpx.

::

    from client.http import Client

    with Client("http://127.0.0.1:8000", api_key="tfk_…") as tf:
        job = tf.adapt(["t1.parquet", "t2.parquet"], model="tipforce-lstm@production",
                       surface="steel", tool="hard")           # waits for the job
        force = tf.infer("tipforce-lstm", windows, surface="steel", tool="hard")
        force.newton                                           # numpy array (B,)
        # a version of another signal schema: name the context by its labels
        tf.infer("mis-tool", windows, context={"instrument": "Tool_4_Maryland", "jaw": "L",
                                               "condition": "Pitch_2"}).outputs["tau_jaw"]

``AsyncClient`` has the same methods as coroutines. Every non-2xx answer raises
``ApiError`` with the server's error ``code`` (``not_found``, ``invalid_upload``, …), the
HTTP ``status`` and its message.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import httpx
from numpy.typing import NDArray

from client.protocol import (
    ApiError,
    Force,
    JobFailedError,
    adaptation_form,
    encode_body,
    infer_body,
    infer_path,
    parse_force,
    raise_for_status,
    upload_files,
)
from client.stream import (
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

FINAL_STATES = ("succeeded", "rejected", "failed", "cancelled")
# A rejected job ran to the end: its validation gate kept the context as it was. Its body
# says why (``decision``, ``reason``, ``validation``), so waiting returns it, not an error.
DONE_STATES = ("succeeded", "rejected")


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
        raise_for_status(r)
        return r.json()

    def ready(self) -> bool:
        """Return whether the server is ready (database reachable and migrated)."""
        return self._http.get("/v2/health/ready").status_code == 200

    def infer(self, model: str, windows: NDArray[Any], *, version: str | int | None = None,
              surface: str | None = None, tool: str | None = None,
              context_id: int | None = None,
              context: Mapping[str, str] | None = None, strict: bool = False) -> Force:
        """Estimate for raw windows (B, T, F) or one (T, F) under a context.

        ``context``: the version's context labels (``surface``/``tool`` for the swab). A
        regime without a context is answered with z₀ (``Force.parameters`` say so and why)
        unless ``strict``, which raises the 404 instead.
        """
        body = encode_body(infer_body(windows, surface, tool, context_id, context, strict))
        return parse_force(self._json("POST", infer_path(model, version), **body))

    def models(self) -> list[dict[str, Any]]:
        """List registered models."""
        out: list[dict[str, Any]] = self._json("GET", "/models")
        return out

    def model(self, ref: str) -> dict[str, Any]:
        """Show a version (``name``, ``name@3`` or ``name@alias``)."""
        out: dict[str, Any] = self._json("GET", f"/models/{ref}")
        return out

    def set_alias(self, name: str, alias: str, version: int, note: str = "", *,
                  readapt: bool = False, force: bool = False) -> dict[str, Any]:
        """Point ``name@alias`` at a version (needs an admin key).

        Refused (409, the missing contexts listed) when the version lacks contexts the
        alias's version serves, unless ``readapt`` rebuilds them first or ``force``.
        """
        out: dict[str, Any] = self._json("PUT", f"/models/{name}/aliases/{alias}",
                                         json={"version": version, "note": note,
                                               "readapt": readapt, "force": force})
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
                          model: str, surface: str | None = None, tool: str | None = None,
                          mode: str = "auto", context: Mapping[str, str] | None = None
                          ) -> dict[str, Any]:
        """Upload support trials; return the queued job (202) without waiting.

        The context is ``context`` (the version's labels) or the swab's surface and tool.
        """
        out: dict[str, Any] = self._json(
            "POST", "/adaptations", files=upload_files(trials),
            data=adaptation_form(model=model, mode=mode, surface=surface, tool=tool,
                                 context=context))
        return out

    def job(self, job_id: str) -> dict[str, Any]:
        """Return an adaptation job."""
        out: dict[str, Any] = self._json("GET", f"/adaptations/{job_id}")
        return out

    def wait(self, job_id: str, *, timeout_s: float = 300.0, poll_s: float = 0.2
             ) -> dict[str, Any]:
        """Poll a job until it succeeds or is rejected by its gate; raise JobFailedError
        (failed, cancelled) or TimeoutError otherwise."""
        deadline = time.monotonic() + timeout_s
        while True:
            job = self.job(job_id)
            if job["state"] in FINAL_STATES:
                if job["state"] not in DONE_STATES:
                    raise JobFailedError(job)
                return job
            if time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} still {job['state']} after {timeout_s} s")
            time.sleep(poll_s)

    def adapt(self, trials: Sequence[str | Path | tuple[str, bytes]], *, model: str,
              surface: str | None = None, tool: str | None = None, mode: str = "auto",
              timeout_s: float = 300.0, context: Mapping[str, str] | None = None
              ) -> dict[str, Any]:
        """Upload support trials and wait for the new context; return the finished job."""
        job = self.submit_adaptation(trials, model=model, surface=surface, tool=tool,
                                     mode=mode, context=context)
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
        raise_for_status(r)
        return r.json()

    async def ready(self) -> bool:
        """Return whether the server is ready."""
        return (await self._http.get("/v2/health/ready")).status_code == 200

    async def infer(self, model: str, windows: NDArray[Any], *,
                    version: str | int | None = None, surface: str | None = None,
                    tool: str | None = None, context_id: int | None = None,
                    context: Mapping[str, str] | None = None, strict: bool = False) -> Force:
        """Estimate for raw windows under a context (``context``: its labels; see Client)."""
        body = encode_body(infer_body(windows, surface, tool, context_id, context, strict))
        return parse_force(await self._json("POST", infer_path(model, version), **body))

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
                                model: str, surface: str | None = None,
                                tool: str | None = None, mode: str = "auto",
                                context: Mapping[str, str] | None = None) -> dict[str, Any]:
        """Upload support trials; return the queued job."""
        out: dict[str, Any] = await self._json(
            "POST", "/adaptations", files=upload_files(trials),
            data=adaptation_form(model=model, mode=mode, surface=surface, tool=tool,
                                 context=context))
        return out

    async def job(self, job_id: str) -> dict[str, Any]:
        """Return an adaptation job."""
        out: dict[str, Any] = await self._json("GET", f"/adaptations/{job_id}")
        return out

    async def wait(self, job_id: str, *, timeout_s: float = 300.0, poll_s: float = 0.2
                   ) -> dict[str, Any]:
        """Poll a job until it succeeds or is rejected by its gate; raise JobFailedError
        (failed, cancelled) or TimeoutError otherwise."""
        deadline = time.monotonic() + timeout_s
        while True:
            job = await self.job(job_id)
            if job["state"] in FINAL_STATES:
                if job["state"] not in DONE_STATES:
                    raise JobFailedError(job)
                return job
            if time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} still {job['state']} after {timeout_s} s")
            await asyncio.sleep(poll_s)

    async def adapt(self, trials: Sequence[str | Path | tuple[str, bytes]], *, model: str,
                    surface: str | None = None, tool: str | None = None,
                    mode: str = "auto", timeout_s: float = 300.0,
                    context: Mapping[str, str] | None = None) -> dict[str, Any]:
        """Upload support trials and wait for the new context."""
        job = await self.submit_adaptation(trials, model=model, surface=surface, tool=tool,
                                           mode=mode, context=context)
        return await self.wait(job["id"], timeout_s=timeout_s)
