"""/docs (Swagger UI) and /redoc render in a real browser with the network cut (issue 31).

Every request that leaves the served app is aborted, so a page that needed a CDN would stay
blank; the assets come from fastapi-offline's package. Debian's chromium, as in
test_dashboard_browser.py (skipped when it is missing; never `playwright install`).
"""

from __future__ import annotations

import shutil

import pytest

from tests.app.conftest import Env
from tests.app.test_dashboard_browser import CHROMIUM, browser_page

pytestmark = pytest.mark.skipif(shutil.which(CHROMIUM) is None,
                                reason=f"{CHROMIUM} is not installed (apt-get install chromium)")


def test_swagger_ui_and_redoc_render_offline(env: Env) -> None:
    pytest.importorskip("playwright")
    left: list[str] = []
    with browser_page() as page:
        def only_the_app(route: object) -> None:
            url = route.request.url  # type: ignore[attr-defined]
            if url.startswith(env.url):
                route.continue_()  # type: ignore[attr-defined]
            else:  # the network is cut: anything else fails, as it would offline
                left.append(url)
                route.abort()  # type: ignore[attr-defined]

        page.route("**/*", only_the_app)
        page.goto(f"{env.url}/docs")
        page.wait_for_selector(".swagger-ui .info .title", timeout=30_000)
        assert "tipforce" in page.inner_text(".swagger-ui .info .title")
        page.wait_for_selector(".opblock", timeout=30_000)
        assert page.locator(".opblock").count() > 20  # every operation is listed
        assert "/v2/models/{name}/infer" in page.inner_text(".swagger-ui")
        page.goto(f"{env.url}/redoc")
        page.wait_for_selector("h1", timeout=30_000)
        assert "tipforce" in page.inner_text("h1")
        assert page.locator("text=Open Inference Protocol").count() >= 1
    # Nothing the pages need comes from outside the app; ReDoc's bundle only asks for its
    # "powered by" logo, an image whose absence changes nothing.
    assert [u for u in left if "redoc.ly/redoc/logo" not in u] == [], left
