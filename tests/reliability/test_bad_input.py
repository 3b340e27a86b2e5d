"""Bad input over HTTP: each case gets a 4xx naming the problem and changes nothing stored."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pandas as pd
import pytest

from tests.app.builders import SURFACE, TOOL, WINDOW_T, trial, trial_bytes
from tests.app.conftest import Env
from tests.reliability.conftest import MAX_REQUEST_BYTES
from tests.reliability.state import files, snapshot

Edit = Callable[[pd.DataFrame], pd.DataFrame]


def csv_of(frame: pd.DataFrame) -> bytes:
    """Return a frame as CSV bytes."""
    return frame.to_csv(index=False, float_format="%.9g", lineterminator="\n").encode()


def good() -> pd.DataFrame:
    """Return a valid support trial's frame (synthetic, not simulated)."""
    return trial(11).frame.copy()


def _cell(col: str, row: int, value: float) -> Edit:
    def edit(f: pd.DataFrame) -> pd.DataFrame:
        f.loc[row, col] = value
        return f
    return edit


def adapt(env: Env, uploads: list[tuple[str, bytes]], **form: str) -> httpx.Response:
    """POST /adaptations with the writer key."""
    data = {"surface": SURFACE, "tool": TOOL, "model": "tiny@1", "mode": "z", **form}
    return env.client.post("/adaptations", headers=env.writer, data=data,
                           files=[("trials", (n, b, "application/octet-stream"))
                                  for n, b in uploads])


def refused(env: Env, response: httpx.Response, status: int, *fragments: str) -> str:
    """Assert a clear error: the status, the resource error shape and the named problem."""
    assert response.status_code == status, response.text
    err = response.json()["error"]
    message = err if isinstance(err, str) else err["message"]
    for fragment in fragments:
        assert fragment in message, message
    return str(message)


FILE_CASES: list[tuple[str, Edit, tuple[str, ...]]] = [
    ("missing column", lambda f: f.drop(columns=["dq3"]), ("dq3", "missing")),
    ("extra column", lambda f: f.assign(bogus=1.0), ("bogus",)),
    ("misordered columns", lambda f: f[["t", "q2", "q1", *f.columns[3:]]], ("q2",)),
    ("degrees for radians", lambda f: f.assign(q2=np.degrees(f["q2"]) + 400), ("q2", "degrees")),
    ("ADC out of range", _cell("fsr", 40, 99_999.0), ("fsr", "row 40", "ADC range")),
    ("NaN input", _cell("tau2", 17, np.nan), ("tau2", "row 17", "NaN")),
    ("inf input", _cell("fx", 9, np.inf), ("fx", "row 9", "infinite")),
    ("non-monotonic t", _cell("t", 100, 0.0), ("'t'", "row 100", "does not increase")),
    ("irregular t", lambda f: f.drop(index=range(200, 203)).reset_index(drop=True),
     ("'t'", "row 200", "irregular")),
    ("wrong sample rate", lambda f: f.assign(t=f["t"] * 3), ("100.0 Hz", "300 Hz")),
    ("shorter than T", lambda f: f.iloc[: WINDOW_T - 1], (f"T={WINDOW_T}",)),
]


@pytest.mark.parametrize(("edit", "fragments"), [c[1:] for c in FILE_CASES],
                         ids=[c[0] for c in FILE_CASES])
def test_bad_trial_files_are_refused_and_nothing_is_stored(
        renv: Env, edit: Edit, fragments: tuple[str, ...]) -> None:
    before = snapshot(renv.db, renv.settings.data_dir)
    r = adapt(renv, [("ok.csv", csv_of(good())), ("bad.csv", csv_of(edit(good())))])
    refused(renv, r, 422, "bad.csv", *fragments)
    assert snapshot(renv.db, renv.settings.data_dir) == before


RAW_CASES: list[tuple[str, list[tuple[str, bytes]], int, tuple[str, ...]]] = [
    ("empty file", [("empty.csv", b"")], 422, ("empty",)),
    ("non-UTF-8 CSV", [("latin.csv", "t,q1\n0,é\n".encode("latin-1"))], 422, ("UTF-8",)),
    ("not Parquet", [("x.parquet", b"PAR1 but not really")], 422, ("Parquet",)),
    ("unknown extension", [("x.xlsx", b"x")], 422, ("unsupported extension",)),
    ("same content twice", [("a.csv", b"@"), ("b.csv", b"@")], 422, ()),
    ("same name twice", [("a.csv", b"1"), ("a.csv", b"2")], 422, ("a.csv",)),
    ("over the size limit", [("big.csv", b"0" * (MAX_REQUEST_BYTES + 1))], 413, ("limit",)),
]


@pytest.mark.parametrize(("uploads", "status", "fragments"), [c[1:] for c in RAW_CASES],
                         ids=[c[0] for c in RAW_CASES])
def test_bad_files_are_refused_and_nothing_is_stored(
        renv: Env, uploads: list[tuple[str, bytes]], status: int,
        fragments: tuple[str, ...]) -> None:
    if uploads[0][1] == b"@":  # a valid trial uploaded twice under two names
        data = csv_of(good())
        uploads = [(name, data) for name, _ in uploads]
        fragments = ("same content",)
    before = snapshot(renv.db, renv.settings.data_dir)
    refused(renv, adapt(renv, uploads), status, *fragments)
    assert snapshot(renv.db, renv.settings.data_dir) == before


@pytest.mark.parametrize(("form", "status", "fragments"), [
    ({"model": "nope@1"}, 404, ("nope",)),
    ({"model": "tiny@7"}, 404, ("7",)),
    ({"surface": "../steel"}, 422, ("surface",)),
    ({"tool": ""}, 422, ("tool",)),
    ({"mode": "everything"}, 422, ("mode",)),
], ids=["unknown model", "unknown version", "bad surface", "empty tool", "unknown mode"])
def test_bad_form_fields_are_refused_and_nothing_is_stored(
        renv: Env, form: dict[str, str], status: int, fragments: tuple[str, ...]) -> None:
    before = snapshot(renv.db, renv.settings.data_dir)
    refused(renv, adapt(renv, [("ok.parquet", trial_bytes(trial(12)))], **form), status,
            *fragments)
    assert snapshot(renv.db, renv.settings.data_dir) == before


def _infer(env: Env, parameters: dict[str, Any], ref: str = "",
           model: str = "tiny") -> httpx.Response:
    x = trial(13).features()[None, :WINDOW_T]
    body = {"inputs": [{"name": "window", "shape": list(x.shape), "datatype": "FP32",
                        "data": x.ravel().tolist()}], "parameters": parameters}
    path = f"/v2/models/{model}{'/versions/' + ref if ref else ''}/infer"
    return env.client.post(path, json=body)


def test_unknown_surface_tool_and_model_at_inference(renv: Env) -> None:
    # strict: a regime without a context is a 404 (without it, z₀ answers; issue 31)
    refused(renv, _infer(renv, {"surface": "ice", "tool": TOOL, "strict": True}), 404, "ice")
    refused(renv, _infer(renv, {"surface": SURFACE, "tool": "brush", "strict": True}), 404,
            "brush")
    refused(renv, _infer(renv, {"context_id": 999_999}), 404, "999999")
    refused(renv, _infer(renv, {}, model="nope"), 404, "nope")


def test_a_context_of_another_model_version_is_refused(renv: Env, backbone_dir: Path) -> None:
    from registry.artifacts import LocalArtifactStore
    from registry.contexts.entities import NewRevision
    from registry.contexts.service import add_revision
    from registry.models.service import get_model_version
    from tests.app.conftest import register_tiny

    register_tiny(renv.db, LocalArtifactStore(renv.settings.registry.artifacts_dir),
                  backbone_dir)  # tiny@2, same graphs
    with renv.db.write() as session:
        v2 = get_model_version(session=session, name="tiny", ref="2")
        ctx = add_revision(session=session, model_version_id=v2.id, surface="steel",
                           tool="hard", created_by="tests", new=NewRevision(
                               z=tuple([0.0] * 8), readout=None, rmse_before=1.0,
                               rmse_after=1.0, source="adapted", note="v2"))
    assert _infer(renv, {"context_id": ctx.id}, ref="2").status_code == 200
    before = snapshot(renv.db, renv.settings.data_dir)
    refused(renv, _infer(renv, {"context_id": ctx.id}, ref="1"), 400, "version")
    assert snapshot(renv.db, renv.settings.data_dir) == before


@pytest.mark.parametrize("name", ["../../etc/passwd.csv", "/etc/passwd.csv",
                                  "..\\..\\boot.ini.csv", "a\x00b.csv", ".."])
def test_path_tricks_in_file_names_never_leave_the_artifact_store(
        renv: Env, tmp_path: Path, name: str) -> None:
    outside = {k: v for k, v in files(tmp_path).items() if not k.startswith("data/")}
    data = trial_bytes(trial(14), "csv")
    r = adapt(renv, [(name, data)])
    assert r.status_code in (202, 422), r.text
    if r.status_code == 202:  # reduced to its base name and stored by content hash
        job = r.json()
        stored = files(renv.settings.registry.artifacts_dir)
        assert stored
        assert all("passwd" not in p and ".." not in p for p in stored)
        kept = job["trials"][0]["filename"]
        assert not set(kept) & {"/", "\\", "\x00"}, kept  # a base name, never a path
        assert kept.endswith(".csv"), kept
    else:
        refused(renv, r, 422, "file name")
    now = {k: v for k, v in files(tmp_path).items() if not k.startswith("data/")}
    new = set(now) - set(outside)
    assert not {p for p in new if not p.endswith((".db-wal", ".db-shm"))}, new
