"""Version metadata derived from an artifact set: which encoding its contexts are fitted for."""

from __future__ import annotations

import json
from pathlib import Path

from app.serving.bundle import DEFAULT_ENCODING, metadata_from_spec
from runtime.artifacts import SPEC_FILE, load_spec


def _with_source(backbone_dir: Path, tmp_path: Path, **source: str) -> Path:
    doc = json.loads((backbone_dir / SPEC_FILE).read_text())
    doc["source"] = {k: v for k, v in doc["source"].items() if k != "encoding"} | source
    out = tmp_path / "spec"
    out.mkdir()
    for f in backbone_dir.iterdir():
        (out / f.name).write_bytes(f.read_bytes())
    (out / SPEC_FILE).write_text(json.dumps(doc))
    return out


def test_encoding_comes_from_the_exporter(backbone_dir: Path, tmp_path: Path) -> None:
    spec = load_spec(_with_source(backbone_dir, tmp_path, encoding="window"))
    meta = metadata_from_spec(spec, data_digest="0" * 64)
    assert meta.extra["encoding"] == "window"


def test_encoding_defaults_to_stream_and_overrides_merge(backbone_dir: Path,
                                                         tmp_path: Path) -> None:
    spec = load_spec(_with_source(backbone_dir, tmp_path))
    meta = metadata_from_spec(spec, data_digest="0" * 64)
    assert meta.extra == {"encoding": DEFAULT_ENCODING}
    assert DEFAULT_ENCODING == "stream"
    meta = metadata_from_spec(spec, data_digest="0" * 64,
                              overrides={"extra": {"demo": True, "encoding": "window"}})
    assert meta.extra == {"encoding": "window", "demo": True}
