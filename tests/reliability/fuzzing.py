"""Schemathesis against the app's own OpenAPI schema, as a library the test and bench share.

Every operation of the schema is fuzzed with hypothesis-generated cases (valid and, in
negative mode, invalid ones) under each identity (no key, a read key, an admin key); each
response goes through schemathesis' checks. Failures are collected rather than raised, so
one run gives the whole table (operation × check) without hypothesis shrinking.
"""

from __future__ import annotations

import contextlib
import logging
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import seed as hseed
from hypothesis.errors import Unsatisfiable

CHECK_NAMES = ("not_a_server_error", "response_schema_conformance",
               "status_code_conformance", "content_type_conformance",
               "response_headers_conformance")

log = logging.getLogger(__name__)


@dataclass
class OperationResult:
    """What one operation did under one identity: cases, statuses and failures per check."""

    label: str
    identity: str
    cases: int = 0
    statuses: Counter[int] = field(default_factory=Counter)
    failures: Counter[str] = field(default_factory=Counter)
    examples: list[str] = field(default_factory=list)


def _checks() -> list[Any]:
    from schemathesis import checks

    return [getattr(checks, name) for name in CHECK_NAMES]


def _failure_names(exc: BaseException) -> list[tuple[str, str]]:
    """Return (check name, message) pairs of a schemathesis failure (group)."""
    inner = getattr(exc, "exceptions", None) or [exc]
    out = []
    for f in inner:
        name = type(f).__name__
        check = getattr(f, "check_name", None) or name
        out.append((str(check), str(getattr(f, "title", "")) or str(f)[:200]))
    return out


def fuzz(url: str, identities: Mapping[str, dict[str, str]], *, max_examples: int,
         negative: bool = False, exclude_paths: Sequence[str] = (),
         seed: int = 0) -> list[OperationResult]:
    """Fuzz every operation of ``url``'s schema under each identity; return the results."""
    import schemathesis
    from schemathesis import GenerationMode

    schema = schemathesis.openapi.from_url(f"{url}/openapi.json")
    modes = [GenerationMode.POSITIVE] + ([GenerationMode.NEGATIVE] if negative else [])
    checks = _checks()
    results: list[OperationResult] = []
    for item in schema.get_all_operations():
        op: Any = item.ok()  # type: ignore[union-attr]  # an invalid schema fails here
        if any(op.path.startswith(p) for p in exclude_paths):
            continue
        for who, headers in identities.items():
            res = OperationResult(label=f"{op.method.upper()} {op.path}", identity=who)
            for mode in modes:
                _run_operation(op, mode, headers, url, checks, res, max_examples, seed)
            results.append(res)
    return results


def _run_operation(op: Any, mode: Any, headers: dict[str, str], url: str, checks: list[Any],
                   res: OperationResult, max_examples: int, seed: int) -> None:
    @hseed(seed)
    @settings(max_examples=max_examples, deadline=None, database=None,
              phases=[Phase.explicit, Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(op.as_strategy(generation_mode=mode))
    def one(case: Any) -> None:
        response = case.call(base_url=url, headers=headers, timeout=60)
        res.cases += 1
        res.statuses[response.status_code] += 1
        try:
            case.validate_response(response, checks=checks, headers=headers)
        except (Exception, BaseExceptionGroup) as exc:  # collect every check failure
            for name, message in _failure_names(exc):
                res.failures[name] += 1
                if len(res.examples) < 3:
                    res.examples.append(f"{name}: {message} [{response.status_code}] "
                                        f"{response.text[:160]}")

    with contextlib.suppress(Unsatisfiable):  # nothing to negate: no parameters
        one()

