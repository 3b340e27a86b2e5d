"""The dashboard pages and APIs over HTTP (the browser test is test_dashboard_browser.py)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest

from app.dashboard.data import pca_2d
from client.stream import open_stream
from registry.db import Database
from tests.app.stream_helpers import StreamEnv, build, raw_samples, serving


@pytest.fixture
def served(database: Database, tmp_path: Path, backbone_dir: Path
           ) -> Iterator[tuple[StreamEnv, httpx.Client]]:
    """A served app with nine contexts (two revisions each)."""
    senv = build(database, tmp_path, backbone_dir, revisions=2)
    with serving(senv.app) as url, httpx.Client(base_url=url, timeout=30) as client:
        yield senv, client


def test_bank_matrix_has_nine_cells_with_revision_and_rmse(
        served: tuple[StreamEnv, httpx.Client]) -> None:
    _, client = served
    r = client.get("/dashboard")
    assert r.status_code == 200
    html = r.text
    assert len(re.findall(r'data-testid="cell"', html)) == 9
    assert html.count(">r2<") == 9  # the current revision of every cell
    assert "39.0" in html
    assert "19.0" in html
    assert 'src="/dashboard/static/plotly.min.js"' in html
    assert "cdn" not in html.lower()


def test_assets_ship_with_the_package(served: tuple[StreamEnv, httpx.Client]) -> None:
    _, client = served
    js = client.get("/dashboard/static/plotly.min.js")
    assert js.status_code == 200
    assert len(js.content) > 1_000_000
    assert client.get("/dashboard/static/app.css").status_code == 200
    assert client.get("/dashboard/static/dashboard.js").status_code == 200
    assert client.get("/dashboard/static/..%2Fdata.py").status_code == 404


def test_context_page_lists_its_revisions(served: tuple[StreamEnv, httpx.Client]) -> None:
    senv, client = served
    cid = senv.contexts[("steel", "soft")]
    html = client.get(f"/dashboard/contexts/{cid}").text
    assert "steel × soft" in html
    assert "revision 1" in html
    assert "revision 2" in html
    assert client.get("/dashboard/contexts/999999").status_code == 404


def test_live_api_follows_an_open_stream(served: tuple[StreamEnv, httpx.Client]) -> None:
    senv, client = served
    x = raw_samples(senv.runtime, 20)
    fsr = np.linspace(0, 240, 20)
    with open_stream(str(client.base_url), "tiny", surface="wood", tool="hard",
                     label="robot-1") as s:
        s.send(x[:10], fsr=fsr[:10])
        s.send(x[10:], fsr=fsr[10:])
        listing = client.get("/dashboard/api/streams").json()
        assert [st["label"] for st in listing["streams"]] == ["robot-1"]
        sid = listing["streams"][0]["id"]
        body = client.get(f"/dashboard/api/streams/{sid}", params={"after": 5}).json()
        assert body["first"] == 5
        assert len(body["estimate_n"]) == 15
        np.testing.assert_allclose(body["fsr_n"], fsr[5:] / 120, atol=1e-3)
    assert client.get("/dashboard/api/streams").json()["streams"] == []
    assert client.get(f"/dashboard/api/streams/{sid}").status_code == 404


def test_pca_is_stable_and_explains_the_variance() -> None:
    rng = np.random.default_rng(0)
    z = rng.standard_normal((12, 8)) * np.array([5, 2, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
    coords, ratio = pca_2d(z)
    assert coords.shape == (12, 2)
    assert ratio[0] > ratio[1] > 0
    assert sum(ratio) > 0.95
    again, _ = pca_2d(z[::-1])
    np.testing.assert_allclose(again[::-1], coords, atol=1e-9)
    assert pca_2d(z[:1])[0].shape == (1, 2)


def test_dashboard_signs_in_with_a_key_when_reads_need_one(database: Database, tmp_path: Path,
                                                           backbone_dir: Path) -> None:
    from registry.keys.service import create_api_key

    senv = build(database, tmp_path, backbone_dir, read_requires_key=True)
    with database.write() as session:
        _, reader = create_api_key(session=session, name="lab", scopes=["read"],
                                   created_by="tests")
    with serving(senv.app) as url, httpx.Client(base_url=url, timeout=30) as client:
        page = client.get("/dashboard")
        assert page.status_code == 401
        assert 'data-testid="login"' in page.text
        assert client.get("/dashboard/api/streams").status_code == 401
        wrong = client.post("/dashboard/login", data={"key": "tfk_not-a-key"})
        assert wrong.status_code == 401
        assert "role=\"alert\"" in wrong.text
        assert "tipforce_key" not in client.cookies
        ok = client.post("/dashboard/login", data={"key": reader})
        assert ok.status_code == 303
        assert client.cookies.get("tipforce_key") == reader
        page = client.get("/dashboard")
        assert page.status_code == 200
        assert len(re.findall(r'data-testid="cell"', page.text)) == 9
        assert client.get("/dashboard/api/streams").status_code == 200
        client.get("/dashboard/logout")
        assert client.get("/dashboard").status_code == 401
        # Scripts keep using the header.
        headers = {"Authorization": f"Bearer {reader}"}
        assert client.get("/dashboard", headers=headers).status_code == 200


def test_sign_in_without_a_key_says_so(served: tuple[StreamEnv, httpx.Client]) -> None:
    _, client = served
    r = client.post("/dashboard/login", data={"key": "  "})
    assert r.status_code == 401
    assert "enter an API key" in r.text
    assert "tipforce_key" not in client.cookies
