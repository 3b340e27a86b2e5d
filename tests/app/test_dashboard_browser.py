"""The dashboard in a real browser: Playwright driving Debian's chromium.

Run as a script to refresh the screenshots in docs/results/::

    python tests/app/test_dashboard_browser.py

Never `playwright install`: the test uses /usr/bin/chromium
(`apt-get install -y chromium`) and is skipped when it is missing.
"""

from __future__ import annotations

import shutil
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
ROOT = Path(__file__).resolve().parents[2]


@contextmanager
def browser_page() -> Iterator[Any]:
    """Yield a Playwright page on Debian's chromium (1400×900, a laptop screen)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
        try:
            yield browser.new_page(viewport={"width": 1400, "height": 900})
        finally:
            browser.close()


@contextmanager
def robot_streaming(url: str, senv: Any, seconds: float) -> Iterator[None]:
    """Stream a synthetic signal with an FSR trace in the background (for the live panel)."""
    from client.stream import open_stream
    from tests.app.stream_helpers import raw_samples

    stop = threading.Event()

    def run() -> None:
        x = raw_samples(senv.runtime, 3000, seed=11)
        fsr = 240 + 200 * np.sin(np.arange(3000) / 40.0)
        with open_stream(url, "tiny", version="production", surface="steel", tool="hard",
                         label="robot-1") as s:
            k, end = 0, time.monotonic() + seconds
            while not stop.is_set() and time.monotonic() < end:
                lo = (k * 10) % 2990
                s.send(x[lo:lo + 10], fsr=fsr[lo:lo + 10])
                k += 1
                time.sleep(10 / 300)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=10)


def check_dashboard(url: str, senv: Any, out: Path) -> list[Path]:
    """Open the bank, find nine cells, open a cell's history, watch a live stream; save PNGs.

    Last, open the calibrations page (it must render with no calibration folders)."""
    shots = [out / "dashboard.png", out / "dashboard_context.png", out / "dashboard_live.png"]
    with browser_page() as page:
        page.goto(f"{url}/dashboard")
        cells = page.locator('[data-testid="cell"]')
        assert cells.count() == 9
        page.wait_for_selector("#pca .main-svg")  # plotly drew the PCA map
        page.screenshot(path=str(shots[0]), full_page=True)
        page.locator('[data-testid="cell"][data-surface="steel"][data-tool="soft"] a').click()
        page.wait_for_selector('[data-testid="history"]')
        assert "steel × soft" in page.locator('[data-testid="context-title"]').inner_text()
        assert page.locator('[data-testid="history"] tbody tr').count() >= 2
        page.wait_for_selector("#zchart .main-svg")
        page.screenshot(path=str(shots[1]), full_page=True)
        with robot_streaming(url, senv, seconds=30):
            page.goto(f"{url}/dashboard/live")
            page.wait_for_function(
                "document.querySelector('#stream-pick').options.length > 1", timeout=15000)
            page.wait_for_function(
                "document.getElementById('live').data[0].x.length > 100", timeout=15000)
            page.screenshot(path=str(shots[2]), full_page=True)
        page.goto(f"{url}/dashboard/calibrations")  # renders (no calibration folders here)
        assert page.locator('[data-testid="calibrations"]').count() == 1
    return shots


@pytest.mark.skipif(not Path(CHROMIUM).exists(),
                    reason=f"{CHROMIUM} is missing: apt-get install -y chromium")
def test_dashboard_in_chromium(database: Any, tmp_path: Path, backbone_dir: Path) -> None:
    pytest.importorskip("playwright", reason="pip install playwright (never `playwright "
                                             "install`: the test uses Debian's chromium)")
    from tests.app.stream_helpers import build, serving

    senv = build(database, tmp_path, backbone_dir, revisions=2)
    with serving(senv.app) as url:
        shots = check_dashboard(url, senv, tmp_path)
    assert all(p.stat().st_size > 10_000 for p in shots)


def demo_extras(senv: Any, backbone: Path) -> None:
    """Make the screenshot look like a lab's bank: varied revisions, jobs, a second version."""
    import hashlib

    from registry.artifacts import LocalArtifactStore
    from registry.contexts.entities import NewRevision
    from registry.contexts.service import add_revision
    from registry.jobs.service import claim_next_job, complete_job, enqueue_job, fail_job
    from registry.models.aliases import set_alias
    from tests.app.conftest import register_tiny

    rng = np.random.default_rng(3)
    with senv.db.write() as session:
        for i, (surface, tool) in enumerate(sorted(senv.contexts)):
            if (surface, tool) == ("wood", "standard"):
                continue  # the baseline regime keeps its pretrained context
            k = int(rng.integers(3, 9))
            before = float(rng.uniform(35, 70))
            z = senv.zs[(surface, tool)] + 0.2 * rng.standard_normal(len(senv.zs[(surface, tool)]))
            add_revision(session=session, model_version_id=1, surface=surface, tool=tool,
                         created_by="demo", new=NewRevision(
                             z=tuple(map(float, z)), rmse_before=before,
                             rmse_after=before * float(rng.uniform(0.3, 0.6)),
                             support_digests=tuple(hashlib.sha256(f"{i}-{j}".encode())
                                                   .hexdigest() for j in range(k)),
                             note=f"adapted from {k} support trials"))
        for surface, tool in (("steel", "hard"), ("composite", "soft"), ("wood", "soft"),
                              ("steel", "soft")):
            enqueue_job(session=session, model_version_id=1, surface=surface, tool=tool,
                        inputs={"k": 5, "mode": "z"}, created_by="demo")
        for outcome in ("succeeded", "succeeded", "failed"):
            job = claim_next_job(session=session, worker="demo-worker")
            assert job is not None
            if outcome == "failed":
                fail_job(session=session, job_id=job.id, error="InvalidError: trial t3.csv: "
                         "column fz has NaN at row 812")
            else:
                complete_job(session=session, job_id=job.id, result={
                    "rmse_before": float(rng.uniform(40, 60)),
                    "rmse_after": float(rng.uniform(15, 25))})
    register_tiny(senv.db, LocalArtifactStore(senv.settings.registry.artifacts_dir), backbone)
    with senv.db.write() as session:
        set_alias(session=session, name="tiny", alias="production", version=1,
                  moved_by="demo", note="rolled back: v2 is only a candidate")
        set_alias(session=session, name="tiny", alias="staging", version=2, moved_by="demo",
                  note="candidate backbone")


def main() -> None:
    """Build a demo-like registry (tiny model, nine contexts), open it, save screenshots."""
    import tempfile

    sys.path.insert(0, str(ROOT))
    from registry import migrate
    from registry.config import sqlite_url
    from registry.db import Database
    from tests.app.builders import export_tiny_backbone
    from tests.app.stream_helpers import build, serving

    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        backbone = export_tiny_backbone(tmp_path / "backbone")
        db_path = tmp_path / "tipforce.db"
        db = Database.from_url(sqlite_url(db_path))
        migrate.upgrade(db.engine)
        senv = build(db, tmp_path, backbone, revisions=2)
        demo_extras(senv, backbone)
        out = ROOT / "docs" / "results"
        out.mkdir(parents=True, exist_ok=True)
        with serving(senv.app) as url:
            shots = check_dashboard(url, senv, Path(tmp))
        for shot in shots:
            shutil.copy(shot, out / shot.name)
            print(f"wrote {out / shot.name}")
        db.dispose()


if __name__ == "__main__":
    main()
