"""Registering an exported artifact set as a servable version: the one way in.

``tipforce export`` writes a folder (``artifacts.json``, the ONNX graphs, ``film_head.npz``);
the CLI (``tipforce models register NAME DIR``), the server's upload route and the demo all
turn it into a :class:`Bundle` and call :func:`register_version`, so every version they
register carries the same files under the same roles and can be served.

Roles in the content-addressed store: ``model`` is the window graph (the one ONNX graph every
version must have), the other graphs keep their key in ``artifacts.json`` (``step``,
``encoder``, ...), ``film_head`` is the numpy head and ``spec`` is ``artifacts.json`` itself.

Torch-free: the artifact description is read with :mod:`runtime.artifacts` (standard
library only).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session

from registry.artifacts import ArtifactStore, sha256_bytes
from registry.errors import InvalidError
from registry.models.aliases import set_alias
from registry.models.entities import FsrCalibration, ModelMetadata, ModelVersion, Normalisation
from registry.models.service import get_model_version, register_model_version
from runtime.artifacts import SPEC_FILE, ArtifactError, ArtifactSet, load_spec

SPEC_ROLE = "spec"
HEAD_ROLE = "film_head"
WINDOW_GRAPH = "window"
#: Nominal FSR calibration (1 N ≈ 120 ADC, paper) used when the caller gives none.
NOMINAL_FSR_COEFFS = (0.0, 0.0, 0.0, 0.0, 1.0 / 120.0, 0.0)
DEFAULT_ENCODING = "stream"  # FiLM pretraining and the stream engine carry state over trials
#: Keys of the registration metadata that are not ModelMetadata fields.
FSR_KEY, DIGEST_KEY = "fsr_coeffs", "data_digest"


def role_of_graph(key: str) -> str:
    """Return the registry role of a graph key of ``artifacts.json``."""
    return "model" if key == WINDOW_GRAPH else key


def files_by_role(spec: ArtifactSet) -> dict[str, str]:
    """Return role → file name for every file of an artifact set."""
    roles = {role_of_graph(k): g.file for k, g in spec.graphs.items()}
    roles[HEAD_ROLE] = spec.head_file
    roles[SPEC_ROLE] = SPEC_FILE
    return roles


@dataclass(frozen=True)
class Bundle:
    """An exported artifact set checked against its ``artifacts.json``, files keyed by role."""

    spec: ArtifactSet
    files: Mapping[str, bytes | Path]

    @classmethod
    def from_dir(cls, root: str | Path) -> Bundle:
        """Read the folder ``tipforce export`` wrote; every digest is checked."""
        root = Path(root)
        if not (root / SPEC_FILE).is_file():
            raise InvalidError(f"{root} has no {SPEC_FILE}; give the folder `tipforce export "
                               "--out DIR` wrote", path=str(root))
        try:
            spec = load_spec(root, verify=True)
        except ArtifactError as exc:
            raise InvalidError(str(exc), path=str(root)) from exc
        return cls(spec=spec, files={role: root / name
                                     for role, name in files_by_role(spec).items()})

    @classmethod
    def from_uploads(cls, files: Mapping[str, bytes]) -> Bundle:
        """Check uploaded files (by file name) against their ``artifacts.json``."""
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
        return cls(spec=spec, files={role: files[name]
                                     for role, name in files_by_role(spec).items()})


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
        # The schema the exporter wrote (None: a swab model); features and the sample rate
        # default to its channels and rate.
        "signal_schema": spec.signal_schema,
        "base_context": dict(spec.base_context),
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


def bundle_metadata(bundle: Bundle, metadata: Mapping[str, Any] | None = None) -> ModelMetadata:
    """Return a bundle's version metadata from the registration fields a caller gives.

    ``metadata`` is what the upload form's ``metadata`` JSON and the CLI's ``--meta`` file
    hold: ``data_digest`` (default: the exporter's ``source.data_digest``), ``fsr_coeffs``
    (default: the nominal calibration) and any :class:`ModelMetadata` field to override.
    """
    fields = dict(metadata or {})
    digest = str(fields.pop(DIGEST_KEY, bundle.spec.source.get(DIGEST_KEY, "")))
    raw_coeffs = fields.pop(FSR_KEY, NOMINAL_FSR_COEFFS)
    try:
        coeffs = tuple(float(c) for c in raw_coeffs)
    except (TypeError, ValueError) as exc:
        raise InvalidError(f"{FSR_KEY} must be a list of numbers, got {raw_coeffs!r}",
                           field=FSR_KEY) from exc
    return metadata_from_spec(bundle.spec, data_digest=digest, fsr_coeffs=coeffs,
                              overrides=fields)


def register_version(*, session: Session, store: ArtifactStore, name: str, bundle: Bundle,
                     created_by: str, metadata: Mapping[str, Any] | None = None,
                     alias: str | None = None,
                     alias_note: str = "set at registration") -> ModelVersion:
    """Register an exported artifact set as the model's next version (and point ``alias``).

    The session's transaction is the caller's (``registry.services.Registry`` opens and
    commits one per call).
    """
    meta = bundle_metadata(bundle, metadata)
    version = register_model_version(session=session, store=store, name=name,
                                     artifacts=dict(bundle.files), metadata=meta,
                                     created_by=created_by,
                                     filenames=files_by_role(bundle.spec))
    if alias:
        set_alias(session=session, name=name, alias=alias, version=version.version,
                  moved_by=created_by, note=alias_note)
        version = get_model_version(session=session, name=name, ref=version.version)
    return version
