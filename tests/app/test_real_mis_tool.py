"""The real-data path as a user takes it: da Vinci instrument recordings → a served context.

Import a few of the published mis-tool files (../shared/data/real/mis-tool, read where they
lie; only links and the imported dataset go into tmp_path), train ``lstm_film`` with a
one-epoch budget, export, register the folder through the models upload route, adapt the
other condition's context from its support trials over ``POST /adaptations``, then infer
over REST and gRPC and stream, naming that context by its labels. Skipped when the data
is absent (``TIPFORCE_MIS_TOOL_DATA`` points elsewhere). The validation gate is off, as in
test_adaptations.py: a one-epoch backbone is about plumbing, not accuracy.
"""

from __future__ import annotations

import io
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import numpy as np
import pytest
import tritonclient.grpc as grpcclient

from app.background import free_port
from app.main import create_app
from client.stream import open_stream
from registry.db import Database
from signals.dataset import Dataset
from signals.trial import read_trial
from tests.app.conftest import _keys, make_settings, wait_for_job
from tests.app.rig import upload_version
from tests.app.stream_helpers import serving
from tests.reliability.state import snapshot

DATA = Path(os.environ.get("TIPFORCE_MIS_TOOL_DATA") or
            Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real" / "mis-tool")
BASE_FOLDER, OTHER_FOLDER = "Tool_4_Maryland_L_4", "Tool_4_Maryland_L_Pitch_2"
BASE_FILES = ("00", "01", "02", "10", "11", "12")  # two speeds × three loads
OTHER_FILES = ("000", "001", "002")
PITCH_2 = {"instrument": "Tool_4_Maryland", "jaw": "L", "condition": "Pitch_2"}
KEY = "instrument=Tool_4_Maryland,jaw=L,condition=Pitch_2"
WINDOW = 50  # 1 s at the imported 50 Hz
DROPPED = "current"  # the channel the refused support trial lacks

pytestmark = pytest.mark.skipif(not (DATA / BASE_FOLDER).is_dir(),
                                reason=f"the mis-tool recordings are not at {DATA}")


@dataclass
class Product:
    """The imported dataset, the exported model and a running service that serves it."""

    data: Path
    export: Path
    url: str
    grpc: str
    client: httpx.Client
    db: Database
    data_dir: Path
    writer: dict[str, str]


def _import_and_train(tmp_path: Path) -> tuple[Path, Path]:
    """Link a subset of the published files, import, train one epoch and export."""
    from robotio.mistool_import import import_mis_tool
    from training.tables.table4_cli import export_film, train_film

    src = tmp_path / "src"
    for folder, names in ((BASE_FOLDER, BASE_FILES), (OTHER_FOLDER, OTHER_FILES)):
        (src / folder).mkdir(parents=True)
        for name in names:
            (src / folder / f"{name}.TXT.xz").symlink_to(DATA / folder / f"{name}.TXT.xz")
    data = tmp_path / "mis_app"
    import_mis_tool(src, data, rate_hz=50.0, base="4")
    checkpoint = train_film(data=data, out=tmp_path / "mis.pt", max_epochs=1, overrides={
        "windows_per_epoch": 64, "T": 20, "labels_per_window": 10, "window_batch": 16})
    export = tmp_path / "export"
    export_film(checkpoint, export, window=WINDOW)
    return data, export


@pytest.fixture
def product(database: Database, tmp_path: Path) -> Iterator[Product]:
    data, export = _import_and_train(tmp_path)
    settings = make_settings(tmp_path, database, grpc_port=free_port(), adapt_gate=False)
    keys = _keys(database)
    app = create_app(settings, db=database)
    with serving(app) as url, httpx.Client(base_url=url, timeout=60) as client:
        upload_version(client, keys["admin"], export, name="mis-tool")
        yield Product(data=data, export=export, url=url, client=client, db=database,
                      grpc=f"127.0.0.1:{settings.grpc_port}", data_dir=settings.data_dir,
                      writer=keys["write"])


def _support(p: Product) -> tuple[list[Path], np.ndarray]:
    ds = Dataset(p.data)
    entries = ds.select(context=PITCH_2, split="support")
    x = ds.load(entries[:1])[0].features()
    ends = np.linspace(WINDOW, len(x), 4).astype(int)
    return [p.data / e.file for e in entries], np.stack([x[e - WINDOW:e] for e in ends])


def _missing_channel(path: Path) -> bytes:
    frame = read_trial(path).frame.drop(columns=[DROPPED])
    buf = io.StringIO()
    frame.to_csv(buf, index=False)
    return buf.getvalue().encode()


def test_imported_recordings_adapt_and_serve_a_context_by_its_labels(product: Product) -> None:
    p, c = product, product.client
    schema = Dataset(p.data).schema  # the import's channels (its defaults may change)
    channels = list(schema.feature_names)
    assert DROPPED in channels
    meta = c.get("/v2/models/mis-tool").json()
    assert meta["inputs"] == [{"name": "window", "datatype": "FP32",
                               "shape": [-1, -1, len(channels)]}]
    assert [o["name"] for o in meta["outputs"]] == ["tau_jaw"]
    assert meta["parameters"]["signal_schema"] == "mis-tool"
    assert meta["parameters"]["features"] == channels
    assert meta["parameters"]["label"] == {"name": "tau_jaw", "unit": "mN·m"}
    assert meta["parameters"]["channels"] == [{"name": ch.name, "unit": ch.unit}
                                              for ch in schema.channels]
    assert {"name": "tau_in", "unit": "mN·m"} in meta["parameters"]["channels"]
    assert meta["parameters"]["context_labels"] == ["instrument", "jaw", "condition"]
    assert meta["parameters"]["base_context"] == {"instrument": "Tool_4_Maryland", "jaw": "L",
                                                  "condition": "4"}
    files, x = _support(p)

    # A support trial without one channel is refused, naming it; nothing is kept.
    before = snapshot(p.db, p.data_dir)
    r = c.post("/adaptations", headers=p.writer, data={"model": "mis-tool", "context": KEY},
               files=[("trials", ("no_current.csv", _missing_channel(files[0]), "text/csv"))])
    assert r.status_code == 422, r.text
    assert f"missing column(s) ['{DROPPED}']" in r.json()["error"]["message"]
    assert snapshot(p.db, p.data_dir) == before

    r = c.post("/adaptations", headers=p.writer, data={"model": "mis-tool", "context": KEY},
               files=[("trials", (f.name, f.read_bytes(), "application/octet-stream"))
                      for f in files])
    assert r.status_code == 202, r.text
    assert r.json()["labels"] == PITCH_2
    job = wait_for_job(c, r.json()["id"])
    assert job["state"] == "succeeded", job

    body = {"parameters": PITCH_2, "inputs": [{"name": "window", "shape": list(x.shape),
                                               "datatype": "FP32", "data": x.ravel().tolist()}]}
    answer = c.post("/v2/models/mis-tool/infer", json=body).json()
    assert answer["parameters"]["context_id"] == job["context_id"]
    assert {k: answer["parameters"][k] for k in PITCH_2} == PITCH_2
    assert answer["outputs"][0]["name"] == "tau_jaw"
    assert answer["outputs"][0]["shape"] == [len(x)]
    rest = np.asarray(answer["outputs"][0]["data"], np.float32)
    baseline = c.post("/v2/models/mis-tool/infer", json={"inputs": body["inputs"]}).json()
    assert {k: baseline["parameters"][k] for k in ("context", "baseline_reason")} == {
        "context": "baseline", "baseline_reason": "requested"}
    assert not np.allclose(baseline["outputs"][0]["data"], rest)

    with grpcclient.InferenceServerClient(p.grpc) as g:
        inp = grpcclient.InferInput("window", list(x.shape), "FP32")
        inp.set_data_from_numpy(x.astype(np.float32))
        res = g.infer("mis-tool", [inp], parameters=PITCH_2)
        np.testing.assert_allclose(res.as_numpy("tau_jaw"), rest, rtol=1e-4, atol=1e-3)
        params = res.get_response(as_json=True)["parameters"]
        assert params["condition"] == {"string_param": "Pitch_2"}

    with open_stream(p.url, "mis-tool", context=PITCH_2) as s:
        assert s.info["features"] == channels
        assert s.info["estimate_unit"] == "mN·m"
        assert s.info["context"]["labels"] == PITCH_2
        est = s.send(x[0])  # one window's samples, streamed from a fresh state
        assert est.value.shape == (WINDOW,)
        assert np.isfinite(est.value).all()
