"""An exported artifact set (training/export.py) as registry artifacts, and back on disk.

A version's files are stored in the content-addressed store under roles: ``model`` is
the window graph (the one ONNX graph every version must have), the other graphs keep
their key in ``artifacts.json`` (``step``, ``encoder``, ...), ``film_head`` is the numpy
head and ``spec`` is ``artifacts.json`` itself. To serve a version the files are copied
out of the store (each verified against its sha256) into a cache directory named by the
spec's digest, which ONNX Runtime then opens.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from registry.artifacts import ArtifactStore, sha256_bytes
from registry.errors import ArtifactIntegrityError, InvalidError
from registry.models.entities import FsrCalibration, ModelMetadata, ModelVersion, Normalisation
from runtime.artifacts import SPEC_FILE, ArtifactError, ArtifactSet, load_spec

log = logging.getLogger(__name__)
SPEC_ROLE = "spec"
HEAD_ROLE = "film_head"
WINDOW_GRAPH = "window"
#: Nominal FSR calibration (1 N ≈ 120 ADC, paper) used when the caller gives none.
NOMINAL_FSR_COEFFS = (0.0, 0.0, 0.0, 0.0, 1.0 / 120.0, 0.0)
_COMPLETE = ".complete"


def role_of_graph(key: str) -> str:
    """Return the registry role of a graph key of ``artifacts.json``."""
    return "model" if key == WINDOW_GRAPH else key


def files_by_role(spec: ArtifactSet) -> dict[str, str]:
    """Return role → file name for every file of an artifact set."""
    roles = {role_of_graph(k): g.file for k, g in spec.graphs.items()}
    roles[HEAD_ROLE] = spec.head_file
    roles[SPEC_ROLE] = SPEC_FILE
    return roles


def bundle_from_dir(root: str | Path) -> dict[str, bytes | Path]:
    """Return an exported directory's files keyed by role, digests checked."""
    root = Path(root)
    try:
        spec = load_spec(root, verify=True)
    except ArtifactError as exc:
        raise InvalidError(str(exc)) from exc
    return {role: root / name for role, name in files_by_role(spec).items()}


def bundle_from_uploads(files: Mapping[str, bytes]) -> tuple[ArtifactSet, dict[str, bytes]]:
    """Check uploaded files (by file name) against their ``artifacts.json``; key them by role."""
    if SPEC_FILE not in files:
        raise InvalidError(f"upload the artifact set's {SPEC_FILE} with its graphs "
                           "(the files `tipforce export` writes)", files=sorted(files))
    try:
        spec = ArtifactSet.from_dict(json.loads(files[SPEC_FILE]))
    except (ValueError, KeyError, TypeError) as exc:
        raise InvalidError(f"{SPEC_FILE} is not a valid artifact description: {exc}") from exc
    expected = {g.file: g.sha256 for g in spec.graphs.values()}
    expected[spec.head_file] = spec.head_sha256
    missing = sorted(set(expected) - set(files))
    if missing:
        raise InvalidError(f"the artifact set is incomplete: missing {', '.join(missing)}",
                           missing=missing)
    extra = sorted(set(files) - set(expected) - {SPEC_FILE})
    if extra:
        raise InvalidError(f"unexpected file(s) {', '.join(extra)}; {SPEC_FILE} does not "
                           "list them", extra=extra)
    for name, digest in expected.items():
        if sha256_bytes(files[name]) != digest:
            raise InvalidError(f"{name}: sha256 does not match {SPEC_FILE}; the file was "
                               "altered or truncated in transit", file=name)
    return spec, {role: files[name] for role, name in files_by_role(spec).items()}


DEFAULT_ENCODING = "stream"  # FiLM pretraining and the stream engine carry state over trials


def metadata_from_spec(spec: ArtifactSet, *, data_digest: str,
                       fsr_coeffs: tuple[float, ...] = NOMINAL_FSR_COEFFS,
                       overrides: Mapping[str, Any] | None = None) -> ModelMetadata:
    """Return version metadata derived from the artifact set, with caller overrides."""
    norm = spec.normalisation
    base: dict[str, Any] = {
        "architecture": str(spec.source.get("arch", "lstm_film")),
        "config": {"d_z": spec.d_z, "d_h": spec.d_h, "hidden": spec.hidden},
        "window_t": spec.window,
        "normalisation": Normalisation(x_mean=tuple(norm["x_mean"]),
                                       x_std=tuple(norm["x_std"]), y_mean=norm["y_mean"],
                                       y_std=norm["y_std"]).model_dump(),
        "fsr_calibration": FsrCalibration(coeffs=tuple(fsr_coeffs)).model_dump(),
        "d_z": spec.d_z,
        "data_digest": data_digest,
        # How the exporter says contexts are fitted (`runtime.adapt.AdaptConfig.encoding`):
        # "stream" for backbones trained on whole trials with carried state.
        "extra": {"encoding": str(spec.source.get("encoding", DEFAULT_ENCODING))},
    }
    overrides = dict(overrides or {})
    base["extra"] = {**base["extra"], **overrides.pop("extra", {})}
    base.update(overrides)
    try:
        meta = ModelMetadata.model_validate(base)
    except ValueError as exc:
        raise InvalidError(f"invalid model metadata: {exc}") from exc
    if meta.window_t != spec.window or meta.d_z != spec.d_z:
        raise InvalidError(
            f"metadata says window_t={meta.window_t}, d_z={meta.d_z} but the artifact set "
            f"was exported with window={spec.window}, d_z={spec.d_z}")
    return meta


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


def register_uploaded(*, session: Any, store: ArtifactStore, name: str,
                      files: Mapping[str, bytes], metadata: Mapping[str, Any],
                      alias: str | None, created_by: str) -> ModelVersion:
    """Register an uploaded artifact set as a new version (and point ``alias`` at it)."""
    from registry.models.aliases import set_alias
    from registry.models.service import get_model_version, register_model_version

    spec, by_role = bundle_from_uploads(files)
    overrides = dict(metadata)
    digest = str(overrides.pop("data_digest", spec.source.get("data_digest", "")))
    coeffs = tuple(overrides.pop("fsr_coeffs", NOMINAL_FSR_COEFFS))
    meta = metadata_from_spec(spec, data_digest=digest, fsr_coeffs=coeffs, overrides=overrides)
    version = register_model_version(session=session, store=store, name=name,
                                     artifacts=dict(by_role), metadata=meta,
                                     created_by=created_by)
    if alias:
        set_alias(session=session, name=name, alias=alias, version=version.version,
                  moved_by=created_by, note="set at registration")
        version = get_model_version(session=session, name=name, ref=version.version)
    return version
