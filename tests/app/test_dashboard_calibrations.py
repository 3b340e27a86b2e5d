"""The dashboard's calibration pages over HTTP, on fake `tipforce calibrate` folders.

Each folder is what the command writes (report.json, report.md, heldout_trial.png); the
pages read the JSON only, and a bad report is listed with its reason, never a 500.
"""

from __future__ import annotations

import html
import json
import os
import re
import struct
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
import pytest

from app.background import running
from app.dashboard import calibrations
from app.main import create_app
from app.settings import Settings
from registry.db import Database
from registry.errors import NotFoundError
from tests.app.conftest import make_settings

ROWS = [("nominal_z0", 19.7, "z₀"), ("nominal_adapted", 15.0, "nominal simulator, adapted"),
        ("calibrated_z0", 12.3456, "z₀ on the calibrated simulator"),
        ("calibrated_adapted", 9.0, "calibrated simulator, adapted"),
        ("real_only", 11.1, "trained on the support recordings only"),
        ("calibrated_z_z0", 13.0, "z₀"), ("calibrated_z_adapted", 9.5, "adapted")]


def tiny_png() -> bytes:
    """Return a valid 1×1 grey PNG."""
    def chunk(kind: bytes, body: bytes) -> bytes:
        return (struct.pack(">I", len(body)) + kind + body
                + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF))

    header = struct.pack(">IIBBBBB", 1, 1, 8, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(b"\x00\x80")) + chunk(b"IEND", b""))


def report(surface: str = "steel", tool: str = "standard") -> dict[str, Any]:
    """Return a report.json document as `tipforce calibrate` writes it."""
    return {
        "schema": "tipforce.calibration/1",
        "data": "real recordings (as given); every other figure is on the calibrated "
                "simulator's trials",
        "regime": {"surface": surface, "tool": tool}, "k_support": 5,
        "support": [f"rec{i}" for i in range(1, 6)], "test": ["rec6", "rec7", "rec8"],
        "effects": [{"effect": "sensor_lag", "model": "first-order lag",
                     "parameters": {"tau_s": 0.1234567}, "evidence": "the FSR trails fz",
                     "confidence": 0.9, "decided_by": "free run"}],
        "twin_effects": ["tare_drift"],
        "parameters": [
            {"name": "sponge.k1", "nominal": 1500.0, "calibrated": 929.2, "kept": True,
             "gain": 0.24, "outside_range": True, "range": [1000, 2000],
             "source": "parameter fit"},
            {"name": "sponge.c", "nominal": 3.0, "calibrated": 3.0, "kept": False,
             "gain": 0.001, "outside_range": False, "range": [1, 5],
             "source": "parameter fit"},
            {"name": "fsr.lag", "nominal": None, "calibrated": 0.1, "kept": True,
             "source": "simulator patch"}],
        "simulator": {"set": {"fsr.lag": 0.1}, "effects": {"sensor_lag": True},
                      "dropped": [{"name": "fsr.offset", "value": 2.0, "twin": 2.0}],
                      "replay_holdout_rmse": {"nominal": 30.0}},
        "rows": [{"name": n, "test_rmse": v, "per_trial_rmse": [v - 1, v, v + 1], "how": how,
                  "seconds": 1.2} for n, v, how in ROWS],
        "training": {"epochs": 3},
        "seconds": {"total": 412.7, "simulate": 100.0, "train": 300.0},
        "config": {"k": 5},
    }


def write(root: Path, name: str, doc: dict[str, Any] | str, mtime: float,
          plot: bool = True) -> Path:
    """Write one calibration folder under root with its report.json dated mtime."""
    folder = root / name
    folder.mkdir(parents=True)
    text = doc if isinstance(doc, str) else json.dumps(doc, indent=2)
    (folder / "report.json").write_text(text)
    (folder / "report.md").write_text("# Calibration\n")
    if plot:
        (folder / "heldout_trial.png").write_bytes(tiny_png())
    os.utime(folder / "report.json", (mtime, mtime))
    return folder


@pytest.fixture
def cal_root(tmp_path: Path) -> Path:
    """A calibrations folder: two good reports, a malformed one, one of another schema."""
    root = tmp_path / "data" / "calibrations"
    write(root, "steel-2024", report(), mtime=1_700_000_000)
    write(root, "wood-newest", report("wood", "soft"), mtime=1_700_000_300)
    write(root, "broken", '{"schema": "tipforce.calibration/1", "rows": [', mtime=1_700_000_200)
    write(root, "foreign", {"schema": "tipforce.diagnosis/2", "rows": []}, mtime=1_700_000_100)
    (root / "not-a-calibration").mkdir()  # no report.json: not listed
    (tmp_path / "data" / "secret.png").write_bytes(tiny_png())  # beside the root
    return root


@contextmanager
def _client(database: Database, tmp_path: Path, **overrides: object
            ) -> Iterator[tuple[Settings, httpx.Client]]:
    settings = make_settings(tmp_path, database, **overrides)
    with running(create_app(settings, db=database)) as url, \
            httpx.Client(base_url=url, timeout=30) as client:
        yield settings, client


@pytest.fixture
def client(database: Database, tmp_path: Path, cal_root: Path) -> Iterator[httpx.Client]:
    """A served app whose calibrations_dir is the default, data_dir/calibrations."""
    with _client(database, tmp_path) as (settings, c):
        assert settings.calibrations_dir == cal_root
        yield c


def _text(page: str) -> str:
    return " ".join(html.unescape(re.sub(r"<[^>]+>", " ", page)).split())


def test_list_page_shows_calibrations_newest_first_and_errors(client: httpx.Client) -> None:
    r = client.get("/dashboard/calibrations")
    assert r.status_code == 200, r.text
    page = r.text
    names = re.findall(r'data-testid="calibration(?:-error)?" data-name="([^"]+)"', page)
    assert names == ["wood-newest", "broken", "foreign", "steel-2024"]
    assert "not-a-calibration" not in page
    text = _text(page)
    assert "wood × soft" in text
    assert "steel × standard" in text
    assert "15.00" in text  # nominal_adapted
    assert "9.00 (0.60×)" in text  # calibrated_adapted and its ratio to nominal_adapted
    assert "calibrated_adapted 9.00" in text  # the best row
    assert "413 s" in text
    assert "held-out real recordings" in text
    broken = re.search(r'data-testid="calibration-error" data-name="broken">(.*?)</tr>', page,
                       re.S)
    assert broken is not None
    assert "not valid JSON" in broken.group(1)
    assert "tipforce.diagnosis/2" in _text(page)
    assert 'href="/dashboard/calibrations"' in client.get("/dashboard/live").text  # the nav


def test_detail_page_shows_rows_effects_parameters_and_time(client: httpx.Client) -> None:
    r = client.get("/dashboard/calibrations/steel-2024")
    assert r.status_code == 200, r.text
    page = r.text
    text = _text(page)
    assert "Calibration: steel × standard" in text
    assert "surface steel , tool standard" in text
    assert "K = 5 support recordings" in text
    assert "Scores on 3 held-out real recordings" in text
    rows = re.findall(r'data-testid="calibration-row" data-row="([^"]+)"', page)
    assert rows == [n for n, _, _ in ROWS]
    assert "nominal_z0 19.70 1.31×" in text
    assert "nominal_adapted 15.00 1.00×" in text
    assert "calibrated_z0 12.35 0.82×" in text
    assert "18.7 · 19.7 · 20.7" in text  # per held-out trial
    assert "sensor_lag first-order lag tau_s=0.1235 0.90 free run the FSR trails fz" in text
    assert "tare_drift" in text
    assert "fsr.offset" in text  # a dropped patch step
    sponge = re.search(r'data-name="sponge.k1">(.*?)</tr>', page, re.S)
    assert sponge is not None
    assert "1500 → 929.2" in _text(sponge.group(1))
    assert 'data-testid="outside-range"' in sponge.group(1)
    assert "1000 – 2000" in _text(sponge.group(1))
    kept_not = re.search(r'data-name="sponge.c">(.*?)</tr>', page, re.S)
    assert kept_not is not None
    assert "3 → 3 no 1 – 5" in _text(kept_not.group(1))
    assert 'data-testid="outside-range"' not in kept_not.group(1)
    assert "fsr.lag – → 0.1 yes" in text
    assert "total 412.7 s" in text
    assert 'src="/dashboard/calibrations/steel-2024/heldout_trial.png"' in page


def test_plot_is_served_as_png(client: httpx.Client) -> None:
    r = client.get("/dashboard/calibrations/steel-2024/heldout_trial.png")
    assert r.status_code == 200
    assert r.headers["content-type"] == "image/png"
    assert r.content == tiny_png()


@pytest.mark.parametrize("path", [
    "/dashboard/calibrations/%2E%2E/heldout_trial.png",
    "/dashboard/calibrations/..%2Fsecret.png",
    "/dashboard/calibrations/..%2F..%2Fdata/heldout_trial.png",
    "/dashboard/calibrations/steel-2024%2F..%2Fwood-newest",
    "/dashboard/calibrations/%2E%2E",
    "/dashboard/calibrations/.hidden",
    "/dashboard/calibrations/not-a-calibration",
    "/dashboard/calibrations/not-a-calibration/heldout_trial.png",
    "/dashboard/calibrations/nothing-here",
])
def test_names_outside_the_calibrations_are_404(client: httpx.Client, path: str) -> None:
    assert client.get(path).status_code == 404


def test_folder_refuses_traversal(cal_root: Path) -> None:
    for name in ("", ".", "..", "../secret.png", "steel-2024/../wood-newest", "a\\b", ".x"):
        with pytest.raises(NotFoundError):
            calibrations.folder(cal_root, name)
    assert calibrations.folder(cal_root, "steel-2024") == cal_root / "steel-2024"
    (cal_root / "wood-newest" / "heldout_trial.png").unlink()
    with pytest.raises(NotFoundError):
        calibrations.plot_path(cal_root, "wood-newest")


def test_malformed_report_shows_its_error_not_a_500(client: httpx.Client,
                                                    cal_root: Path) -> None:
    write(cal_root, "wrong-shapes", {**report(), "rows": {"a": 1}}, mtime=1_700_000_400)
    write(cal_root, "bad-row", {**report(), "rows": [{"test_rmse": 3}]}, mtime=1_700_000_500)
    write(cal_root, "a-list", "[1, 2]", mtime=1_700_000_600)
    assert "rows is not a list" in _text(client.get("/dashboard/calibrations").text)
    for name, why in (("broken", "not valid JSON"), ("foreign", "tipforce.diagnosis/2"),
                      ("wrong-shapes", "rows is not a list"), ("bad-row", "KeyError"),
                      ("a-list", "not a JSON object")):
        r = client.get(f"/dashboard/calibrations/{name}")
        assert r.status_code == 200, (name, r.text)
        assert 'data-testid="calibration-error"' in r.text
        assert why in _text(r.text)


def test_an_empty_or_missing_root_lists_nothing(database: Database, tmp_path: Path) -> None:
    with _client(database, tmp_path, calibrations_dir=tmp_path / "none") as (_, client):
        r = client.get("/dashboard/calibrations")
        assert r.status_code == 200
        assert "no calibrations yet" in r.text


def test_pages_and_plot_need_a_key_when_reads_do(database: Database, tmp_path: Path,
                                                 cal_root: Path) -> None:
    with _client(database, tmp_path, read_requires_key=True) as (_, client):
        page = client.get("/dashboard/calibrations")
        assert page.status_code == 401
        assert 'data-testid="login"' in page.text
        assert client.get("/dashboard/calibrations/steel-2024").status_code == 401
        assert client.get("/dashboard/calibrations/steel-2024/heldout_trial.png"
                          ).status_code == 401


def test_calibrations_dir_setting(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert Settings(data_dir=tmp_path).calibrations_dir == tmp_path / "calibrations"
    monkeypatch.setenv("TIPFORCE_CALIBRATIONS_DIR", str(tmp_path / "elsewhere"))
    assert Settings(data_dir=tmp_path).calibrations_dir == tmp_path / "elsewhere"
