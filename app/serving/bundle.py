"""A registered version's files back on disk, verified, for ONNX Runtime to open.

Registration (reading an exported folder or an upload, deriving the metadata) lives in
:mod:`registry.models.registration`; the names re-exported here keep older imports working.
To serve a version its files are copied out of the store (each verified against its sha256)
into a cache directory named by the spec's digest, which ONNX Runtime then opens.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

from registry.errors import ArtifactIntegrityError
from registry.services import (
    DEFAULT_ENCODING,
    HEAD_ROLE,
    NOMINAL_FSR_COEFFS,
    SPEC_ROLE,
    ArtifactStore,
    Bundle,
    ModelVersion,
    files_by_role,
    metadata_from_spec,
)
from runtime.artifacts import ArtifactError, ArtifactSet, load_spec

__all__ = [
    "DEFAULT_ENCODING", "HEAD_ROLE", "NOMINAL_FSR_COEFFS", "SPEC_ROLE", "Bundle",
    "bundle_from_dir", "bundle_from_uploads", "files_by_role", "materialise",
    "metadata_from_spec", "verify_cached",
]

log = logging.getLogger(__name__)
_COMPLETE = ".complete"


def bundle_from_dir(root: str | Path) -> dict[str, bytes | Path]:
    """Return an exported directory's files keyed by role, digests checked."""
    return dict(Bundle.from_dir(root).files)


def bundle_from_uploads(files: Mapping[str, bytes]) -> tuple[ArtifactSet, dict[str, bytes | Path]]:
    """Check uploaded files (by file name) against their ``artifacts.json``; key them by role."""
    bundle = Bundle.from_uploads(files)
    return bundle.spec, dict(bundle.files)


def materialise(version: ModelVersion, store: ArtifactStore, cache_dir: Path) -> Path:
    """Copy a version's verified files into ``cache_dir/<spec sha256>`` and return the dir."""
    spec_art = version.artifact(SPEC_ROLE)
    target = cache_dir / spec_art.sha256
    if (target / _COMPLETE).exists():
        return target
    spec = ArtifactSet.from_dict(json.loads(store.get(spec_art.sha256)))
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=cache_dir, prefix=".tmp-"))
    try:
        for role, name in files_by_role(spec).items():
            # store.get verifies the digest: a tampered file never reaches the cache.
            (tmp / name).write_bytes(store.get(version.artifact(role).sha256))
        (tmp / _COMPLETE).write_text("ok\n")
        try:
            os.replace(tmp, target)
        except OSError:  # another thread or process finished first: keep theirs
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    log.info("unpacked %s into %s", version.ref, target)
    return target


def verify_cached(root: Path) -> ArtifactSet:
    """Re-check a cached artifact set's digests at load (fail closed)."""
    try:
        return load_spec(root, verify=True)
    except ArtifactError as exc:
        raise ArtifactIntegrityError(f"{root}: {exc}; delete the cache directory to unpack "
                                     "it again from the store") from exc
