"""Schemathesis over every operation of the app's OpenAPI schema: no 5xx, no violations."""

from __future__ import annotations

from tests.app.conftest import Env
from tests.reliability.fuzzing import fuzz


def test_fuzzing_every_operation_with_and_without_keys_finds_nothing(renv: Env) -> None:
    identities = {"no key": {}, "read key": renv.reader, "admin key": renv.admin}
    results = fuzz(renv.url, identities, max_examples=3, negative=True)
    operations = {r.label for r in results}
    assert len(operations) >= 20, operations  # the whole schema, not a part of it
    assert sum(r.cases for r in results) >= 3 * len(operations)
    server_errors = {(r.label, r.identity): dict(r.statuses) for r in results
                     if any(s >= 500 for s in r.statuses)}
    assert not server_errors
    failures = {(r.label, r.identity): r.examples for r in results if r.failures}
    assert not failures
