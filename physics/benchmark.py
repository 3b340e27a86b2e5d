"""Write the nine-regime benchmark (or one regime) to ``DIR`` with its manifest.

Baseline wood × standard: 56 ``train`` + 14 ``val`` trials; every other regime 5
``support`` + 14 ``test`` trials; ``oracle=N`` adds N ``oracle`` training trials per
shifted regime. Each trial's seed is derived from the benchmark seed, its regime and its
index, so one trial can be regenerated alone and the whole set is reproducible.

A *protocol* (``physics/data/protocols.toml``) says how trials of one regime differ:
``paper`` repeats one planned trajectory per regime and tares the wrist F/T at the start
of each trial (the paper: "identical motion trajectories"); ``varied`` redraws the whole
motion plan per trial and never tares.
"""

from __future__ import annotations

import functools
import logging
import time
import tomllib
from collections.abc import Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from physics.dataset import TrialEntry, file_digest, write_manifest
from physics.trial import BASELINE, SURFACES, TOOLS, Format, regime_name, write_trial

log = logging.getLogger(__name__)

BASELINE_SPLITS = (("train", 56), ("val", 14))
SHIFTED_SPLITS = (("support", 5), ("test", 14))
MAX_WORKERS = 2  # the machine is shared: never more than two simulation processes
DEFAULT_PROTOCOL = "paper"


@dataclass(frozen=True)
class Protocol:
    """How the trials of one regime differ (one table of ``physics/data/protocols.toml``)."""

    name: str
    description: str
    plan: str  # "shared" (one plan per regime) or "per_trial"
    tare_seconds: float
    effects: Mapping[str, bool] = field(default_factory=dict)  # switched by the protocol

    def plan_seed(self, seed: int) -> int | None:
        """Return the plan seed of a benchmark made with ``seed`` (None: plan per trial).

        One plan seed per benchmark seed, the same for every regime: the force target,
        speed, tilt and strokes are identical across regimes, only the press depth follows
        each regime's nominal materials.
        """
        if self.plan != "shared":
            return None
        return int(np.random.SeedSequence([seed, 0x504C414E]).generate_state(1)[0])

    def record(self) -> dict[str, object]:
        """Return what the manifest stores: the settings and the digest of the file."""
        import hashlib

        return {"name": self.name, "description": self.description, "plan": self.plan,
                "tare_seconds": self.tare_seconds, "effects": dict(sorted(self.effects.items())),
                "file": "physics/data/protocols.toml",
                "file_sha256": hashlib.sha256(_protocols_text().encode()).hexdigest()}


def _protocols_text() -> str:
    from importlib import resources

    return resources.files("physics").joinpath("data/protocols.toml").read_text()


@functools.lru_cache(maxsize=1)
def _protocol_tables() -> dict[str, dict[str, object]]:
    return tomllib.loads(_protocols_text())


def protocol_names() -> list[str]:
    """Return the protocols defined in ``physics/data/protocols.toml``."""
    return sorted(_protocol_tables())


def load_protocol(name: str) -> Protocol:
    """Return the named protocol, or raise ValueError listing the known ones."""
    tables = _protocol_tables()
    if name not in tables:
        raise ValueError(f"unknown protocol {name!r}; expected one of {', '.join(sorted(tables))}")
    t = tables[name]
    plan = str(t.get("plan", ""))
    if plan not in ("shared", "per_trial"):
        raise ValueError(f"protocol {name!r}: plan {plan!r}, expected shared or per_trial")
    tare = t.get("tare_seconds", 0.0)
    if not isinstance(tare, int | float) or tare < 0:
        raise ValueError(f"protocol {name!r}: tare_seconds {tare!r}, expected a number >= 0")
    from physics.params import parse_effects

    raw = t.get("effects", "")
    if not isinstance(raw, str):
        raise ValueError(f"protocol {name!r}: effects {raw!r}, expected a string like "
                         "'+name,-name'")
    return Protocol(name, str(t.get("description", "")), plan, float(tare),
                    parse_effects(raw))


@dataclass(frozen=True)
class TrialJob:
    """One trial to simulate and where to write it."""

    surface: str
    tool: str
    split: str
    index: int
    seed: int
    fmt: Format
    overrides: Mapping[str, float] = field(default_factory=dict)
    effects: Mapping[str, bool] = field(default_factory=dict)
    plan_seed: int | None = None  # set: the regime's shared plan (protocol ``paper``)
    tare_seconds: float = 0.0
    protocol: str = "varied"

    @property
    def file(self) -> str:
        """Return the trial's path relative to the dataset root."""
        ext = "csv" if self.fmt == "csv" else "parquet"
        return f"{regime_name(self.surface, self.tool)}/trial_{self.index:04d}.{ext}"


def trial_seed(seed: int, surface: str, tool: str, index: int) -> int:
    """Return the seed of trial ``index`` of a regime in a benchmark made with ``seed``."""
    regime = SURFACES.index(surface) * len(TOOLS) + TOOLS.index(tool)
    return seed * 1_000_000 + regime * 10_000 + index


def regime_jobs(surface: str, tool: str, splits: tuple[tuple[str, int], ...], *, seed: int,
                fmt: Format, overrides: Mapping[str, float] | None = None,
                effects: Mapping[str, bool] | None = None,
                protocol: str = "varied") -> list[TrialJob]:
    """Return the jobs of one regime, numbered across its splits in order.

    This low-level builder defaults to ``varied`` (what its callers were written for);
    ``benchmark_jobs`` and the writers default to ``paper``.
    """
    proto = load_protocol(protocol)
    plan_seed = proto.plan_seed(seed)
    jobs: list[TrialJob] = []
    for split, count in splits:
        for _ in range(count):
            index = len(jobs)
            jobs.append(TrialJob(surface, tool, split, index,
                                 trial_seed(seed, surface, tool, index), fmt,
                                 dict(overrides or {}), {**proto.effects, **(effects or {})},
                                 plan_seed, proto.tare_seconds, proto.name))
    return jobs


def benchmark_jobs(*, seed: int = 0, oracle: int = 0, fmt: Format = "parquet",
                   overrides: Mapping[str, float] | None = None,
                   effects: Mapping[str, bool] | None = None,
                   baseline_splits: tuple[tuple[str, int], ...] = BASELINE_SPLITS,
                   shifted_splits: tuple[tuple[str, int], ...] = SHIFTED_SPLITS,
                   protocol: str = DEFAULT_PROTOCOL) -> list[TrialJob]:
    """Return every job of the benchmark: baseline first, then the eight shifted regimes."""
    jobs = regime_jobs(*BASELINE, baseline_splits, seed=seed, fmt=fmt, overrides=overrides,
                       effects=effects, protocol=protocol)
    shifted = (*shifted_splits, ("oracle", oracle)) if oracle else shifted_splits
    for surface in SURFACES:
        for tool in TOOLS:
            if (surface, tool) != BASELINE:
                jobs += regime_jobs(surface, tool, shifted, seed=seed, fmt=fmt,
                                    overrides=overrides, effects=effects, protocol=protocol)
    return jobs


def run_job(job: TrialJob, root: Path) -> TrialEntry:
    """Simulate one job, write its file under root and return its manifest entry."""
    from physics.simulate import simulate_trial

    trial = simulate_trial(job.surface, job.tool, seed=job.seed, overrides=job.overrides,
                           effects=job.effects, trial_id=job.file.rsplit(".", 1)[0],
                           plan_seed=job.plan_seed, tare_seconds=job.tare_seconds)
    trial.meta["split"] = job.split
    trial.meta["protocol"] = job.protocol
    path = write_trial(trial, root / job.file, job.fmt)
    return TrialEntry(file=job.file, surface=job.surface, tool=job.tool, split=job.split,
                      seed=job.seed, sha256=file_digest(path))


def _results(jobs: list[TrialJob], root: Path, workers: int) -> Iterator[TrialEntry]:
    if workers <= 1:
        for job in jobs:
            yield run_job(job, root)
        return
    with ProcessPoolExecutor(max_workers=min(workers, MAX_WORKERS)) as pool:
        yield from pool.map(run_job, jobs, [root] * len(jobs), chunksize=1)


def write_jobs(out: str | Path, jobs: list[TrialJob], *, info: Mapping[str, object],
               workers: int = MAX_WORKERS, progress: bool = True) -> Path:
    """Simulate and write the jobs (rich progress bar), then the manifest; return its path."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    entries: list[TrialEntry] = []
    start = time.perf_counter()
    columns = (*Progress.get_default_columns()[:2], MofNCompleteColumn(), BarColumn(),
               TimeRemainingColumn())
    with Progress(*columns, disable=not progress) as bar:
        task = bar.add_task("simulating trials", total=len(jobs))
        for entry in _results(jobs, root, workers):
            entries.append(entry)
            bar.update(task, advance=1, description=f"simulating {entry.regime}")
    log.info("simulated %d trials in %.1f s", len(entries), time.perf_counter() - start)
    return write_manifest(root, entries, {"kind": "simulated", **info})


def code_version() -> str:
    """Return the git commit of the simulator code (``+dirty`` if modified), or ``unknown``."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                                text=True, check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", ".", ":(exclude)discrepancy"],
                               cwd=here,
                               capture_output=True, text=True, check=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("+dirty" if dirty.strip() else "")


def calibrations(regimes: list[tuple[str, str]], *, seed: int = 0,
                 overrides: Mapping[str, float] | None = None,
                 effects: Mapping[str, bool] | None = None) -> dict[str, dict[str, object]]:
    """Fit each regime's FSR calibration (ADC → N) once, on the bench, before any trial.

    The manifest carries them, and :meth:`physics.dataset.Dataset.load` puts each into its
    trials' metadata (``meta["calibration"]``), where the training metrics find it.
    """
    from physics.calibration import fit_calibration
    from physics.params import load_regime

    out: dict[str, dict[str, object]] = {}
    for surface, tool in regimes:
        params = load_regime(surface, tool, overrides=overrides, effects=effects)
        cal = fit_calibration(params, np.random.default_rng([seed, 7919]))
        out[regime_name(surface, tool)] = {
            "coeffs": [float(c) for c in cal.coeffs], "rmse_n": cal.rmse_n,
            "rmse_cycle_n": cal.rmse_cycle_n, "adc_max": cal.adc_max}
    return out


def write_benchmark(out: str | Path, *, seed: int = 0, oracle: int = 0,
                    fmt: Format = "parquet", overrides: Mapping[str, float] | None = None,
                    effects: Mapping[str, bool] | None = None, workers: int = MAX_WORKERS,
                    progress: bool = True, protocol: str = DEFAULT_PROTOCOL) -> Path:
    """Write the nine-regime benchmark to ``out``; return the manifest path."""
    from physics.simulate import simulator_version

    jobs = benchmark_jobs(seed=seed, oracle=oracle, fmt=fmt, overrides=overrides, effects=effects,
                          protocol=protocol)
    info = {"simulator": simulator_version(), "code": code_version(), "seed": seed,
            "protocol": load_protocol(protocol).record(),
            "oracle": oracle, "format": fmt,
            "overrides": dict(sorted((overrides or {}).items())),
            "effects": dict(sorted((effects or {}).items())),
            "calibration": calibrations(sorted({(j.surface, j.tool) for j in jobs}), seed=seed,
                                        overrides=overrides, effects=effects)}
    return write_jobs(out, jobs, info=info, workers=workers, progress=progress)


def write_regime(out: str | Path, surface: str, tool: str, *, trials: int, seed: int = 0,
                 fmt: Format = "parquet", overrides: Mapping[str, float] | None = None,
                 effects: Mapping[str, bool] | None = None, workers: int = MAX_WORKERS,
                 progress: bool = True, protocol: str = DEFAULT_PROTOCOL) -> Path:
    """Write ``trials`` trials of one regime (baseline → ``train``, others → ``test``)."""
    from physics.simulate import simulator_version

    split = "train" if (surface, tool) == BASELINE else "test"
    jobs = regime_jobs(surface, tool, ((split, trials),), seed=seed, fmt=fmt,
                       overrides=overrides, effects=effects, protocol=protocol)
    info = {"simulator": simulator_version(), "seed": seed, "format": fmt,
            "protocol": load_protocol(protocol).record(),
            "regime": regime_name(surface, tool),
            "overrides": dict(sorted((overrides or {}).items())),
            "effects": dict(sorted((effects or {}).items())),
            "calibration": calibrations([(surface, tool)], seed=seed, overrides=overrides,
                                        effects=effects)}
    return write_jobs(out, jobs, info=info, workers=workers, progress=progress)
