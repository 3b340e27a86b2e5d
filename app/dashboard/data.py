"""What the dashboard shows, read from the registry into plain view models (no HTML here)."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

import numpy as np

from app.serving.signature import base_context
from registry.services import AliasEvent, Context, ContextRevision, Job, ModelVersion, Registry
from signals.swab import SURFACES, SWAB, TOOLS

Values = tuple[str, ...]  # a context's label values, in the schema's label order


@dataclass(frozen=True)
class Gate:
    """The validation gate's figures for a cell: cross-validated RMSE [ADC] and the call."""

    decision: str  # "accepted" | "rejected"
    z0: float
    new: float | None  # the chosen fit's leave-one-trial-out RMSE
    mode: str
    current: float | None  # the revision it was compared with (on trials it had not seen)
    reason: str


@dataclass(frozen=True)
class Cell:
    """One regime of the context bank: a cell of the matrix, or a row of the list.

    ``labels`` name the regime by the version's context labels (surface and tool for the
    swab). ``gate`` shows the cross-validated figures behind the served revision, or,
    when the newest job of this regime was rejected, that job's figures and why (the
    context, and so what is served, stayed as it was). Revisions recorded without a gate
    (imported, pretrained, older ones) show their in-sample support RMSE instead.
    """

    labels: dict[str, str]
    context: Context | None
    job: Job | None = None  # the newest succeeded or rejected job of this regime
    baseline: bool = False

    @property
    def values(self) -> Values:
        """Return the label values, in the schema's label order."""
        return tuple(self.labels.values())

    @property
    def title(self) -> str:
        """Return the regime's name as the page shows it (``steel × soft``)."""
        return " × ".join(self.labels.values())

    @property
    def support(self) -> int:
        """Return the number of support trials of the current revision."""
        return len(self.context.current.support_digests) if self.context else 0

    @property
    def gate(self) -> Gate | None:
        """Return the figures to show: the newest rejection, else the current revision's."""
        rev = self.context.current if self.context else None
        job = self.job
        rejected_since = job is not None and job.state == "rejected" and (
            rev is None or rev.created_at <= (job.finished_at or job.updated_at))
        if rejected_since and job is not None and job.result:
            return _gate("rejected", job.result.get("validation"), job.result.get("mode"),
                         str(job.result.get("reason", "")))
        if rev is not None and rev.validation:
            reason = str(job.result.get("reason", "")) if job and job.result and \
                job.id == rev.job_id else ""
            return _gate("accepted", rev.validation.to_json(), _mode_of(rev), reason)
        return None


def _mode_of(rev: ContextRevision) -> str:
    return "z+readout" if rev.readout else "z"


def _gate(decision: str, val: dict[str, Any] | None, mode: Any, reason: str) -> Gate | None:
    if not val:
        return None
    m = str(mode or "z")
    new = val.get(m)
    current = val.get("current")
    return Gate(decision=decision, z0=float(val["z0"]),
                new=float(new) if new is not None else None, mode=m,
                current=float(current) if current is not None else None, reason=reason)


@dataclass(frozen=True)
class Bank:
    """The context bank of one model version, drawn from its context labels.

    Two labels: a matrix, ``rows`` (values of the first) × ``columns`` (of the second),
    e.g. surface × tool for the swab. One label, or more than two: a list of the regimes
    (``cells`` in row order), one column per label.
    """

    version: ModelVersion
    labels: tuple[str, ...]
    rows: list[str]
    columns: list[str]
    cells: dict[Values, Cell]
    pca: dict[str, Any]

    @property
    def grid(self) -> bool:
        """Return whether the bank is drawn as a matrix (two context labels)."""
        return len(self.labels) == 2

    def cell(self, *values: str) -> Cell:
        """Return the cell of these label values (an empty one if nothing is there)."""
        return self.cells.get(values) or Cell(dict(zip(self.labels, values, strict=True)),
                                              None)

    def listed(self) -> list[Cell]:
        """Return the regimes in order: the baseline first, then by label values."""
        return sorted(self.cells.values(), key=lambda c: (not c.baseline, c.values))


@dataclass(frozen=True)
class ModelRow:
    """A model with its versions and the history of its aliases."""

    name: str
    aliases: dict[str, int]
    versions: list[ModelVersion]
    history: list[AliasEvent] = field(default_factory=list)


def _ordered(known: tuple[str, ...], found: set[str]) -> list[str]:
    # The paper's regimes first, in their usual order, then anything else a lab added.
    return [k for k in known if k in found or not found] + sorted(found - set(known))


def _values(labels: dict[str, str], order: tuple[str, ...]) -> Values:
    return tuple(labels.get(k, "") for k in order)


def pick_version(registry: Registry, model: str | None, version: str | None
                 ) -> ModelVersion | None:
    """Return the version to show: the one asked for, else production/latest of the first model."""
    models = registry.list_models()
    if not models:
        return None
    name = model or models[0].name
    if version is None:
        aliases = next((m.aliases for m in models if m.name == name), {})
        version = "production" if "production" in aliases else None
    return registry.get_model_version(name, version)


def pca_2d(z: np.ndarray) -> tuple[np.ndarray, list[float]]:
    """Project rows of z on their first two principal components; return coords, variance ratios."""
    coords = np.zeros((len(z), 2))
    if len(z) < 2:
        return coords, [0.0, 0.0]
    centred = z - z.mean(axis=0)
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    comps = vt[:2]
    # Singular vectors have arbitrary signs: fix them so the map does not flip on reload.
    comps = comps * np.sign(comps[np.arange(len(comps)), np.abs(comps).argmax(axis=1)])[:, None]
    coords[:, :len(comps)] = centred @ comps.T
    var = s**2
    total = float(var.sum())
    ratio = [float(v) / total if total > 0 else 0.0 for v in var[:2]]
    return coords, ratio + [0.0] * (2 - len(ratio))


def bank(registry: Registry, version: ModelVersion) -> Bank:
    """Return the version's context bank and the PCA map of all its context vectors."""
    schema = version.signals
    order = schema.context_labels
    contexts = registry.list_contexts(model_version_id=version.id, include_retired=True)
    decided = {_values(j.labels, order): j
               for j in registry.latest_decisions_by_key(version.id).values()}
    by_values = {_values(c.labels, order): c for c in contexts}
    base = _values(base_context(version), order) if base_context(version) else None
    # The baseline regime always has a cell (it shows z₀), and so does every regime a
    # job was decided for (a rejection shows where no context exists).
    found = set(by_values) | set(decided) | ({base} if base else set())
    rows: list[str] = []
    columns: list[str] = []
    if len(order) == 2:
        swab = order == SWAB.context_labels
        rows = _ordered(SURFACES if swab else (), {v[0] for v in found})
        columns = _ordered(TOOLS if swab else (), {v[1] for v in found})
        found = {(r, c) for r in rows for c in columns}
    cells = {v: Cell(dict(zip(order, v, strict=True)), by_values.get(v), job=decided.get(v),
                     baseline=v == base) for v in found}
    points: list[dict[str, Any]] = []
    for ctx in contexts:
        for rev in registry.context_history(ctx.id):
            points.append({"labels": ctx.labels, "name": " × ".join(ctx.labels.values()),
                           "group": next(iter(ctx.labels.values()), ""),
                           "marker": list(ctx.labels.values())[-1],
                           "revision": rev.revision, "current": rev.is_current,
                           "context_id": ctx.id, "z": rev.z})
    if points:
        coords, ratio = pca_2d(np.asarray([p["z"] for p in points], dtype=np.float64))
        for p, (x, y) in zip(points, coords, strict=True):
            p["x"], p["y"] = float(x), float(y)
            del p["z"]
    else:
        ratio = [0.0, 0.0]
    return Bank(version=version, labels=order, rows=rows, columns=columns, cells=cells,
                pca={"points": points, "variance": ratio})


def models(registry: Registry) -> list[ModelRow]:
    """Return every model with its versions and alias history."""
    return [ModelRow(name=m.name, aliases=m.aliases, versions=registry.list_versions(m.name),
                     history=registry.alias_history(m.name))
            for m in registry.list_models()]


def jobs(registry: Registry, limit: int = 50) -> list[Job]:
    """Return the latest adaptation jobs, newest first."""
    return registry.list_jobs(limit=limit)


@dataclass(frozen=True)
class ContextPage:
    """One context with its revisions."""

    context: Context
    revisions: list[ContextRevision]

    def z_chart(self) -> dict[str, Any]:
        """Return z per revision for the bar chart (newest last)."""
        return {"revisions": [{"revision": r.revision, "z": list(r.z), "current": r.is_current,
                               "created": _iso(r.created_at)} for r in self.revisions]}


def context_page(registry: Registry, context_id: int) -> ContextPage:
    """Return a context and its revision history."""
    return ContextPage(context=registry.get_context_by_id(context_id),
                       revisions=registry.context_history(context_id))


def _iso(when: datetime) -> str:
    return when.strftime("%Y-%m-%d %H:%M")
