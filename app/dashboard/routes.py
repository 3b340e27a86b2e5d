"""``/dashboard``: the context bank, models, jobs, live streams and calibration reports.

Every asset ships with the package: the templates and CSS/JS here, and plotly's own
bundled ``plotly.min.js`` from the ``plotly`` pip package (no CDN).
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Depends, Form, Query, Request
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse
from fastapi.security import HTTPAuthorizationCredentials
from fastapi.templating import Jinja2Templates

from app.dashboard import calibrations, data
from app.deps import Credentials, Principal, RegistryDep, ServicesDep, authorise_async
from app.streaming.hub import hub_of
from registry.errors import AuthenticationError, NotFoundError, PermissionDeniedError

HERE = Path(__file__).parent
STATIC = HERE / "static"
templates = Jinja2Templates(directory=HERE / "templates")
templates.env.filters["tojson_compact"] = lambda v: json.dumps(v, separators=(",", ":"))
router = APIRouter(prefix="/dashboard", tags=["dashboard"], include_in_schema=False)
_CACHE = {"Cache-Control": "public, max-age=86400"}
# A browser cannot add an Authorization header to a page load, so when reads need a key
# (TIPFORCE_READ_REQUIRES_KEY) the dashboard takes it once from a sign-in form and keeps
# it in an HttpOnly, SameSite=Strict cookie; the header still works for scripts.
KEY_COOKIE = "tipforce_key"


def _token(request: Request, credentials: HTTPAuthorizationCredentials | None
           ) -> HTTPAuthorizationCredentials | None:
    cookie = request.cookies.get(KEY_COOKIE)
    if credentials is None and cookie:
        return HTTPAuthorizationCredentials(scheme="Bearer", credentials=cookie)
    return credentials


async def _api_access(request: Request, services: ServicesDep,
                      credentials: Credentials) -> Principal:
    return await authorise_async(services, _token(request, credentials), "read")


async def _page_access(request: Request, services: ServicesDep,
                       credentials: Credentials) -> Principal | None:
    """Return who reads the page, or None when a sign-in is needed (the page shows it)."""
    try:
        return await authorise_async(services, _token(request, credentials), "read")
    except (AuthenticationError, PermissionDeniedError):
        return None


ApiAccess = Annotated[Principal, Depends(_api_access)]
PageAccess = Annotated[Principal | None, Depends(_page_access)]


def _sign_in(request: Request, error: str | None = None) -> HTMLResponse:
    return templates.TemplateResponse(request, "login.html", {"page": "login", "error": error},
                                      status_code=401)


@cache
def plotly_js() -> Path:
    """Return the path of plotly's bundled JS inside the installed plotly package."""
    import plotly

    path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    if not path.exists():
        raise NotFoundError(f"{path} is missing: reinstall the plotly package "
                            "(`pip install plotly`)")
    return path


@router.get("/static/plotly.min.js", name="dashboard_plotly")
def plotly_asset() -> FileResponse:
    """Serve plotly's bundled JS."""
    return FileResponse(plotly_js(), media_type="text/javascript", headers=_CACHE)


@router.get("/static/{name}", name="dashboard_asset")
def asset(name: str) -> FileResponse:
    """Serve one of the dashboard's own assets."""
    path = STATIC / name
    if name not in {p.name for p in STATIC.iterdir()}:  # never a path outside STATIC
        raise NotFoundError(f"no dashboard asset {name!r}")
    media = "text/css" if name.endswith(".css") else "text/javascript"
    return FileResponse(path, media_type=media)


@router.get("", response_class=HTMLResponse, name="dashboard")
def index(request: Request, registry: RegistryDep, who: PageAccess,
          model: str | None = None, version: str | None = None) -> HTMLResponse:
    """Render the context bank matrix, the PCA map, models and jobs."""
    if who is None:
        return _sign_in(request)
    picked = data.pick_version(registry, model, version)
    bank = data.bank(registry, picked) if picked else None
    return templates.TemplateResponse(request, "index.html", {
        "bank": bank, "models": data.models(registry), "jobs": data.jobs(registry),
        "version": picked, "page": "bank"})


@router.get("/contexts/{context_id}", response_class=HTMLResponse,
            name="dashboard_context")
def context(request: Request, context_id: int, registry: RegistryDep,
            who: PageAccess) -> HTMLResponse:
    """Render one context's revision history and z."""
    if who is None:
        return _sign_in(request)
    page = data.context_page(registry, context_id)
    return templates.TemplateResponse(request, "context.html",
                                      {"ctx": page.context, "page_data": page, "page": "bank"})


@router.get("/live", response_class=HTMLResponse, name="dashboard_live")
def live(request: Request, who: PageAccess) -> HTMLResponse:
    """Render the live panel (it polls the streams API)."""
    if who is None:
        return _sign_in(request)
    return templates.TemplateResponse(request, "live.html", {"page": "live"})


@router.get("/calibrations", response_class=HTMLResponse, name="dashboard_calibrations")
def calibration_list(request: Request, services: ServicesDep, who: PageAccess) -> HTMLResponse:
    """Render the calibration folders of TIPFORCE_CALIBRATIONS_DIR, newest first."""
    if who is None:
        return _sign_in(request)
    root = services.settings.calibrations_dir
    return templates.TemplateResponse(request, "calibrations.html", {
        "calibrations": calibrations.list_calibrations(root), "root": root,
        "page": "calibrations"})


@router.get("/calibrations/{name}", response_class=HTMLResponse, name="dashboard_calibration")
def calibration(request: Request, name: str, services: ServicesDep,
                who: PageAccess) -> HTMLResponse:
    """Render one calibration's report (404 for a name that is not a folder there)."""
    if who is None:
        return _sign_in(request)
    cal = calibrations.find(services.settings.calibrations_dir, name)
    return templates.TemplateResponse(request, "calibration.html", {
        "cal": cal, "baseline": calibrations.BASELINE, "page": "calibrations"})


@router.get("/calibrations/{name}/heldout_trial.png", name="dashboard_calibration_plot")
def calibration_plot(name: str, services: ServicesDep, _: ApiAccess) -> FileResponse:
    """Serve a calibration's held-out plot: only that file, inside that folder."""
    path = calibrations.plot_path(services.settings.calibrations_dir, name)
    return FileResponse(path, media_type="image/png")


@router.get("/api/streams", name="dashboard_streams")
def streams(request: Request, _: ApiAccess) -> JSONResponse:
    """Return the live streams and the engines' counters (of every server process)."""
    return JSONResponse(hub_of(request.app).overview())


@router.get("/api/streams/{stream_id}", name="dashboard_stream")
def stream_samples(request: Request, stream_id: str, _: ApiAccess,
                   after: int = Query(0, ge=0)) -> JSONResponse:
    """Return a stream's estimates (and FSR) in newton after sample index ``after``."""
    hub = hub_of(request.app)
    s = hub.live.get(stream_id)
    if s is None and hub.shared is not None:  # --workers: the stream may live elsewhere
        remote = hub.shared.remote_samples(stream_id, after)
        if remote is not None:
            return JSONResponse(_remote_body(remote, after))
    if s is None:
        raise NotFoundError(f"no live stream {stream_id!r} (it closed or timed out)")
    first, est, fsr = s.since(after)
    rate = s.rate_hz
    body: dict[str, Any] = {**s.summary(), "first": first, "next": first + len(est),
                            "t": [round((first + i) / rate, 4) for i in range(len(est))],
                            "estimate_n": _clean(est), "fsr_n": _clean(fsr)}
    return JSONResponse(body)


def _remote_body(body: dict[str, Any], after: int) -> dict[str, Any]:
    """Shape another process's published samples like a local answer."""
    if body.get("pending"):  # its owner publishes from the next half second on
        return {"id": None, "first": after, "next": after, "t": [], "estimate_n": [],
                "fsr_n": [], "pending": True}
    rate = float(body.get("rate_hz", 300.0))
    first, n = int(body["first"]), len(body["estimate_n"])
    return {**body, "next": first + n, "t": [round((first + i) / rate, 4) for i in range(n)]}


def _clean(values: np.ndarray) -> list[float | None]:
    return [None if np.isnan(v) else round(float(v), 4) for v in values]


@router.post("/login", response_class=HTMLResponse, name="dashboard_login", response_model=None)
async def login(request: Request, services: ServicesDep,
                key: Annotated[str, Form()] = "") -> HTMLResponse | RedirectResponse:
    """Check an API key with scope ``read`` and keep it in a cookie for the dashboard."""
    if not key.strip():
        return _sign_in(request, "enter an API key (tfk_…)")
    creds = HTTPAuthorizationCredentials(scheme="Bearer", credentials=key.strip())
    try:
        await authorise_async(services, creds, "read")
    except (AuthenticationError, PermissionDeniedError) as exc:
        return _sign_in(request, exc.message)
    target = request.url_for("dashboard").path
    response = RedirectResponse(target, status_code=303)
    response.set_cookie(KEY_COOKIE, key.strip(), httponly=True, samesite="strict",
                        secure=request.url.scheme == "https", path="/dashboard")
    return response


@router.get("/logout", name="dashboard_logout")
def logout(request: Request) -> RedirectResponse:
    """Forget the dashboard's key cookie."""
    response = RedirectResponse(request.url_for("dashboard").path, status_code=303)
    response.delete_cookie(KEY_COOKIE, path="/dashboard")
    return response
