"""observe_many gives the exposition that one observe() per value gives (bounds included)."""

from __future__ import annotations

import numpy as np
import pytest
from prometheus_client import CollectorRegistry, Histogram, generate_latest
from prometheus_client.parser import text_string_to_metric_families

from app.streaming.metrics import observe_many

BUCKETS = (0.001, 0.002, 0.005, 0.01)


def _exposition(values: np.ndarray, bulk: bool) -> dict[tuple[str, str], float]:
    reg = CollectorRegistry()
    h = Histogram("t_seconds", "test", ["model"], buckets=BUCKETS, registry=reg)
    child = h.labels(model="m")
    if bulk:
        observe_many(child, values)
    else:
        for v in values:
            child.observe(float(v))
    text = generate_latest(reg).decode()
    return {(smp.name, smp.labels.get("le", "")): smp.value
            for fam in text_string_to_metric_families(text) for smp in fam.samples
            if not smp.name.endswith("_created")}  # differs between the two registries


def test_bulk_equals_per_value_including_values_on_a_bound_and_above_the_last() -> None:
    rng = np.random.default_rng(0)
    values = np.concatenate([rng.exponential(0.003, 500), np.array(BUCKETS), [0.5, 0.0]])
    bulk, one_by_one = _exposition(values, bulk=True), _exposition(values, bulk=False)
    assert bulk.keys() == one_by_one.keys()
    for key, v in one_by_one.items():  # counts exactly; the sum up to summation order
        assert bulk[key] == (pytest.approx(v, rel=1e-12) if key[0].endswith("_sum") else v)
    assert one_by_one[("t_seconds_bucket", "0.002")] > one_by_one[("t_seconds_bucket", "0.001")]


def test_nothing_to_observe_changes_nothing() -> None:
    assert _exposition(np.zeros(0), bulk=True) == _exposition(np.zeros(0), bulk=False)
