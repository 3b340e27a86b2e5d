"""Model versions: numbering per name (also under concurrency), metadata, resolution."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import pytest
from pydantic import ValidationError

from registry.artifacts import LocalArtifactStore
from registry.db import Database
from registry.errors import InvalidError, NotFoundError
from registry.models.aliases import set_alias
from registry.models.service import (
    get_model_version,
    list_models,
    list_versions,
    parse_model_ref,
    resolve_model,
    set_version_status,
)

from .factories import make_version, metadata, onnx_bytes


def test_versions_count_from_one_per_name(db: Database, store: LocalArtifactStore) -> None:
    assert [make_version(db, store, "a").version for _ in range(3)] == [1, 2, 3]
    assert make_version(db, store, "b").version == 1
    with db.read() as s:
        assert [(m.name, m.latest_version) for m in list_models(session=s)] == [("a", 3),
                                                                                ("b", 1)]


def test_metadata_and_artifacts_round_trip(db: Database, store: LocalArtifactStore) -> None:
    v = make_version(db, store, scale=2.0)
    with db.read() as s:
        back = get_model_version(session=s, name=v.name, ref=1)
    assert back == v
    assert back.features[0].name == "q1"
    assert back.features[0].unit == "rad"
    assert len(back.features) == 24
    assert back.features[-1].name == "mz"
    assert back.normalisation.y_std == 50.0
    assert back.fsr_calibration.coeffs[-2] == pytest.approx(0.0083)
    assert back.created_at.tzinfo is not None
    assert store.get(back.artifact("model").sha256) == onnx_bytes(2.0)
    with pytest.raises(NotFoundError):
        back.artifact("lean")


def test_concurrent_registrations_get_distinct_consecutive_versions(
        db: Database, store: LocalArtifactStore) -> None:
    with ThreadPoolExecutor(max_workers=6) as pool:
        versions = list(pool.map(lambda i: make_version(db, store, "race", scale=i).version,
                                 range(12)))
    assert sorted(versions) == list(range(1, 13))


def test_resolve_by_number_alias_and_latest(db: Database, store: LocalArtifactStore) -> None:
    for _ in range(3):
        make_version(db, store, "m")
    with db.write() as s:
        set_alias(session=s, name="m", alias="production", version=2, moved_by="ops")
        set_version_status(session=s, name="m", version=3, status="archived")
    with db.read() as s:
        assert resolve_model(session=s, ref="m@production").version == 2
        assert resolve_model(session=s, ref="m@3").version == 3
        assert resolve_model(session=s, ref="m").version == 2  # latest *ready*
        assert resolve_model(session=s, ref="m@production").aliases == ("production",)
        assert [v.version for v in list_versions(session=s, name="m")] == [1, 2, 3]
        for ref, code in [("m@9", "not_found"), ("m@staging", "not_found"),
                          ("nope", "not_found")]:
            with pytest.raises(NotFoundError) as err:
                resolve_model(session=s, ref=ref)
            assert err.value.code == code


def test_model_refs_parse() -> None:
    assert parse_model_ref("m") == ("m", None)
    assert parse_model_ref("m@3") == ("m", "3")
    with pytest.raises(InvalidError):
        parse_model_ref("m@")


def test_bad_names_and_metadata_are_rejected(db: Database, store: LocalArtifactStore) -> None:
    with pytest.raises(InvalidError) as err:
        make_version(db, store, "bad name/with slash")
    assert err.value.code == "invalid"
    with pytest.raises(ValidationError, match="normalisation has 3"):
        metadata(normalisation={"x_mean": [0.0] * 3, "x_std": [1.0] * 3, "y_mean": 0,
                                "y_std": 1})
    with pytest.raises(ValidationError, match="data_digest"):
        metadata(data_digest="not-a-digest")
    with pytest.raises(ValidationError):
        metadata(window_t=0)
