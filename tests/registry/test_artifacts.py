"""The content-addressed store deduplicates, verifies at every load and fails closed."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from registry.artifacts import ArtifactStore, LocalArtifactStore
from registry.errors import ArtifactIntegrityError, InvalidError, NotFoundError


def test_put_returns_the_sha256_and_get_returns_the_bytes(store: LocalArtifactStore) -> None:
    digest = store.put(b"weights")
    assert digest == hashlib.sha256(b"weights").hexdigest()
    assert store.get(digest) == b"weights"
    assert store.open(digest).read() == b"weights"
    assert isinstance(store, ArtifactStore)


def test_same_content_is_stored_once(store: LocalArtifactStore, tmp_path: Path) -> None:
    src = tmp_path / "model.onnx"
    src.write_bytes(b"graph")
    assert store.put(b"graph") == store.put(src)
    assert len([p for p in store.root.rglob("*") if p.is_file()]) == 1


def test_a_corrupt_file_is_refused_naming_file_and_both_digests(
        store: LocalArtifactStore) -> None:
    digest = store.put(b"good bytes")
    path = store.path_for(digest)
    path.write_bytes(b"evil bytes")
    with pytest.raises(ArtifactIntegrityError) as err:
        store.get(digest)
    assert err.value.code == "integrity"
    actual = hashlib.sha256(b"evil bytes").hexdigest()
    message = str(err.value)
    assert str(path) in message
    assert digest in message
    assert actual in message


def test_putting_good_content_again_repairs_a_corrupt_file(store: LocalArtifactStore) -> None:
    digest = store.put(b"good")
    store.path_for(digest).write_bytes(b"bad")
    store.put(b"good")
    assert store.get(digest) == b"good"


@pytest.mark.parametrize("bad", ["../" * 3 + "etc/passwd", "A" * 64, "abc", "0" * 63 + "/"])
def test_digests_that_are_not_hex_sha256_are_rejected(store: LocalArtifactStore,
                                                      bad: str) -> None:
    with pytest.raises(InvalidError) as err:
        store.get(bad)
    assert err.value.code == "invalid"


def test_a_missing_artifact_is_not_found(store: LocalArtifactStore) -> None:
    with pytest.raises(NotFoundError) as err:
        store.get("0" * 64)
    assert err.value.code == "not_found"
    assert not store.exists("0" * 64)


def test_paths_stay_inside_the_root(store: LocalArtifactStore) -> None:
    digest = store.put(b"x")
    assert store.path_for(digest).is_relative_to(store.root)
