"""Calibration reports (the folders `tipforce calibrate` writes) as plain view models.

A calibration folder holds ``report.json`` (schema ``tipforce.calibration/1``),
``report.md`` and ``heldout_trial.png``. This module only reads the JSON: the dashboard
is on the serving path and imports neither ``training`` nor torch. A report that cannot
be read, or is of another schema, becomes a :class:`Calibration` with ``error`` set, so a
bad folder is listed with its reason instead of breaking the page.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from registry.errors import NotFoundError

SCHEMA = "tipforce.calibration/1"
REPORT = "report.json"
PLOT = "heldout_trial.png"
BASELINE = "nominal_adapted"  # the row the others are compared with
MAX_REPORT_BYTES = 8 * 1024 * 1024


@dataclass(frozen=True)
class Row:
    """One estimator scored on the held-out real recordings (RMSE in ADC)."""

    name: str
    test_rmse: float | None
    ratio: float | None  # test_rmse / nominal_adapted's
    how: str
    seconds: float | None
    per_trial: tuple[float | None, ...] = ()


@dataclass(frozen=True)
class Effect:
    """A missing effect the diagnosis named (and the calibrated simulator models)."""

    effect: str
    model: str
    parameters: str  # ``name=value, …`` as the page shows it
    evidence: str
    confidence: float | None
    decided_by: str


@dataclass(frozen=True)
class Parameter:
    """A simulator parameter: nominal → calibrated, kept or not, outside its range or not."""

    name: str
    nominal: float | None
    calibrated: float | None
    kept: bool
    outside_range: bool
    range: tuple[float | None, float | None] | None
    gain: float | None
    source: str


@dataclass(frozen=True)
class Calibration:
    """One calibration folder: its report's figures, or why it could not be read."""

    name: str
    modified: datetime
    error: str | None = None
    regime: dict[str, str] = field(default_factory=dict)
    k_support: int | None = None
    support: tuple[str, ...] = ()
    test: tuple[str, ...] = ()
    data: str = ""
    rows: tuple[Row, ...] = ()
    effects: tuple[Effect, ...] = ()
    twin_effects: tuple[str, ...] = ()
    parameters: tuple[Parameter, ...] = ()
    dropped: tuple[str, ...] = ()
    seconds: dict[str, float | None] = field(default_factory=dict)
    has_plot: bool = False

    @property
    def title(self) -> str:
        """Return the regime as the pages show it (``steel × standard``)."""
        return " × ".join(self.regime.values()) if self.regime else self.name

    def row(self, name: str) -> Row | None:
        """Return the row called ``name``, if the report has it."""
        return next((r for r in self.rows if r.name == name), None)

    @property
    def best(self) -> Row | None:
        """Return the row with the lowest held-out RMSE."""
        scored = [r for r in self.rows if r.test_rmse is not None]
        return min(scored, key=lambda r: r.test_rmse or 0.0) if scored else None


def list_calibrations(root: Path) -> list[Calibration]:
    """Return every calibration folder under ``root``, newest report first."""
    if not root.is_dir():
        return []
    found = []
    for folder in root.iterdir():
        report = folder / REPORT
        if folder.is_dir() and report.is_file():
            found.append((report.stat().st_mtime, folder))
    found.sort(key=lambda pair: (-pair[0], pair[1].name))
    return [read(folder) for _, folder in found]


def folder(root: Path, name: str) -> Path:
    """Return calibration ``name``'s folder: a direct child of ``root`` with a report.json.

    Anything else (a name with a path separator, ``..``, a hidden name, a folder that is
    not a calibration) is a :class:`NotFoundError`, so no path outside ``root`` is read.
    """
    if (not name or name.startswith(".") or "/" in name or "\\" in name or "\0" in name
            or not root.is_dir()):
        raise NotFoundError(f"no calibration {name!r}")
    path = root / name
    if path.name != name or not (path / REPORT).is_file() or \
            path.resolve().parent != root.resolve():
        raise NotFoundError(f"no calibration {name!r}")
    return path


def find(root: Path, name: str) -> Calibration:
    """Return calibration ``name`` (with ``error`` set if its report cannot be read)."""
    return read(folder(root, name))


def plot_path(root: Path, name: str) -> Path:
    """Return the held-out plot of calibration ``name``, a file inside its folder."""
    base = folder(root, name)
    path = base / PLOT
    if not path.is_file() or path.resolve().parent != base.resolve():
        raise NotFoundError(f"calibration {name!r} has no {PLOT}")
    return path


def read(path: Path) -> Calibration:
    """Read one calibration folder; never raises for a bad report (``error`` says why)."""
    report = path / REPORT
    try:
        stat = report.stat()
        modified = datetime.fromtimestamp(stat.st_mtime).astimezone()
        if stat.st_size > MAX_REPORT_BYTES:
            return Calibration(path.name, modified, f"{REPORT} is larger than "
                               f"{MAX_REPORT_BYTES // (1024 * 1024)} MiB")
        text = report.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        return Calibration(path.name, datetime.now().astimezone(),
                           f"cannot read {REPORT}: {exc}")
    try:
        doc = json.loads(text)
    except ValueError as exc:
        return Calibration(path.name, modified, f"{REPORT} is not valid JSON: {exc}")
    if not isinstance(doc, dict):
        return Calibration(path.name, modified, f"{REPORT} is not a JSON object")
    if doc.get("schema") != SCHEMA:
        return Calibration(path.name, modified, f"{REPORT} has schema "
                           f"{doc.get('schema')!r}, not {SCHEMA!r}")
    try:
        return _parse(path, modified, doc)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        return Calibration(path.name, modified,
                           f"{REPORT} is malformed: {type(exc).__name__}: {exc}")


def _parse(path: Path, modified: datetime, doc: dict[str, Any]) -> Calibration:
    regime = doc["regime"]
    if not isinstance(regime, dict):
        raise TypeError("regime is not an object")
    raw_rows = _list(doc["rows"], "rows")
    base = next((_num(r.get("test_rmse")) for r in raw_rows
                 if isinstance(r, dict) and r.get("name") == BASELINE), None)
    sim = doc.get("simulator") or {}
    seconds = doc.get("seconds") or {}
    k = doc.get("k_support")
    return Calibration(
        name=path.name, modified=modified,
        regime={str(a): str(b) for a, b in regime.items()},
        k_support=int(k) if isinstance(k, int | float) and not isinstance(k, bool) else None,
        support=tuple(map(str, _list(doc.get("support", []), "support"))),
        test=tuple(map(str, _list(doc.get("test", []), "test"))),
        data=str(doc.get("data", "")),
        rows=tuple(_row(r, base) for r in raw_rows),
        effects=tuple(_effect(e) for e in _list(doc.get("effects", []), "effects")),
        twin_effects=tuple(_named(e) for e in _list(doc.get("twin_effects", []),
                                                    "twin_effects")),
        parameters=tuple(_parameter(p) for p in _list(doc.get("parameters", []),
                                                       "parameters")),
        dropped=tuple(_named(d) for d in _list(_mapping(sim, "simulator").get("dropped", []),
                                                "simulator.dropped")),
        seconds={str(a): _num(b) for a, b in _mapping(seconds, "seconds").items()},
        has_plot=(path / PLOT).is_file())


def _row(r: Any, base: float | None) -> Row:
    r = _mapping(r, "a row")
    rmse = _num(r.get("test_rmse"))
    ratio = rmse / base if rmse is not None and base else None
    return Row(name=str(r["name"]), test_rmse=rmse, ratio=ratio, how=str(r.get("how", "")),
               seconds=_num(r.get("seconds")),
               per_trial=tuple(_num(v) for v in _list(r.get("per_trial_rmse", []),
                                                      "per_trial_rmse")))


def _effect(e: Any) -> Effect:
    e = _mapping(e, "an effect")
    params = _mapping(e.get("parameters") or {}, "an effect's parameters")
    return Effect(effect=str(e["effect"]), model=str(e.get("model", "")),
                  parameters=", ".join(f"{k}={_show(v)}" for k, v in params.items()),
                  evidence=str(e.get("evidence", "")), confidence=_num(e.get("confidence")),
                  decided_by=str(e.get("decided_by", "")))


def _parameter(p: Any) -> Parameter:
    p = _mapping(p, "a parameter")
    span = p.get("range")
    bounds = (_num(span[0]), _num(span[1])) if isinstance(span, list) and len(span) == 2 \
        else None
    return Parameter(name=str(p["name"]), nominal=_num(p.get("nominal")),
                     calibrated=_num(p.get("calibrated")), kept=bool(p.get("kept", False)),
                     outside_range=bool(p.get("outside_range", False)), range=bounds,
                     gain=_num(p.get("gain")), source=str(p.get("source", "")))


def _named(item: Any) -> str:
    if isinstance(item, dict):
        return str(item.get("name") or item.get("effect") or json.dumps(item))
    return str(item)


def _list(value: Any, what: str) -> list[Any]:
    if not isinstance(value, list):
        raise TypeError(f"{what} is not a list")
    return value


def _mapping(value: Any, what: str) -> Mapping[str, Any]:
    if not isinstance(value, dict):
        raise TypeError(f"{what} is not an object")
    return value


def _num(value: Any) -> float | None:
    """Return a finite number as float, anything else (null, text, NaN) as None."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    out = float(value)
    return out if math.isfinite(out) else None


def _show(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
