"""What the Python client sends and reads: request bodies, answers and errors of the API.

``client.http`` (``Client``, ``AsyncClient``) builds on these; they hold no connection.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from numpy.typing import NDArray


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
    """The estimate at the last sample of each window, and the context used.

    A swab version answers ``adc`` and ``newton``; a version of another schema answers one
    output named after its label (``outputs``), in the label's unit, which ``adc`` and
    ``newton`` then both hold.
    """

    adc: NDArray[np.float32]
    newton: NDArray[np.float32]
    model: str
    version: str
    parameters: dict[str, Any]
    outputs: dict[str, NDArray[np.float32]] = field(default_factory=dict)

    @property
    def value(self) -> NDArray[np.float32]:
        """Return the served estimate (newton for the swab, else the label in its unit).

        The same name as a stream's ``Estimates.value``, so one line reads both.
        """
        return self.newton


def raise_for_status(r: httpx.Response) -> None:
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


def infer_body(windows: NDArray[Any], surface: str | None, tool: str | None,
                context_id: int | None, context: Mapping[str, str] | None = None,
                strict: bool = False) -> dict[str, Any]:
    x = np.asarray(windows, dtype=np.float32)
    if x.ndim == 2:
        x = x[None]
    params: dict[str, Any] = {}
    if context_id is not None:
        params["context_id"] = int(context_id)
    if surface is not None or tool is not None:
        params.update(surface=surface, tool=tool)
    if context is not None:  # each context label is a request parameter
        params.update({str(k): str(v) for k, v in context.items()})
    if strict:  # a regime without a context is a 404, not z₀
        params["strict"] = True
    body: dict[str, Any] = {"inputs": [{"name": "window", "shape": list(x.shape),
                                        "datatype": "FP32", "data": x.reshape(-1).tolist()}]}
    if params:
        body["parameters"] = params
    return body


def parse_force(body: dict[str, Any]) -> Force:
    outs = {o["name"]: np.asarray(o["data"], dtype=np.float32) for o in body["outputs"]}
    if "force_adc" in outs:
        adc, newton = outs["force_adc"], outs["force_n"]
    else:  # another schema: one output, the label in its unit
        adc = newton = next(iter(outs.values()))
    return Force(adc=adc, newton=newton, model=body["model_name"],
                 version=body["model_version"], parameters=body.get("parameters", {}),
                 outputs=outs)


def context_field(context: Mapping[str, str]) -> str:
    """Return context labels as the ``context`` form field (``label=value,label=value``)."""
    return ",".join(f"{k}={v}" for k, v in context.items())


def adaptation_form(*, model: str, mode: str, surface: str | None, tool: str | None,
                    context: Mapping[str, str] | None) -> dict[str, str]:
    """Return the form fields of ``POST /adaptations`` (labels, or surface and tool)."""
    data = {"model": model, "mode": mode}
    if surface is not None:
        data["surface"] = surface
    if tool is not None:
        data["tool"] = tool
    if context is not None:
        data["context"] = context_field(context)
    return data


def encode_body(body: dict[str, Any]) -> dict[str, Any]:
    """Return httpx arguments sending a JSON body (pydantic-core: ~7× faster than json)."""
    from pydantic_core import to_json

    return {"content": to_json(body), "headers": {"Content-Type": "application/json"}}


def infer_path(model: str, version: str | int | None) -> str:
    if version is None:
        return f"/v2/models/{model}/infer"
    return f"/v2/models/{model}/versions/{version}/infer"


def upload_files(trials: Sequence[str | Path | tuple[str, bytes]]) -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for t in trials:
        if isinstance(t, tuple):
            name, data = t
        else:
            path = Path(t)
            name, data = path.name, path.read_bytes()
        out.append(("trials", (name, data, "application/octet-stream")))
    return out
