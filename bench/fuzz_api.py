"""Fuzz every operation of the service's OpenAPI schema with schemathesis (long run).

A fresh bank (SQLite, the tiny synthetic-data backbone of the API tests, three keys) is
served in this process; every operation is fuzzed with valid and invalid (negative) cases
under three identities (no key, a read key, an admin key), and every response goes
through schemathesis' checks (no 5xx, response schema, documented status code, content
type, headers). Prints the table operations × checks and writes a figure.

    python bench/fuzz_api.py --max-examples 50
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

OUT = ROOT / "docs" / "results" / "reliability"


def plot(results: list, path: Path) -> None:  # type: ignore[type-arg]
    """Heatmap: operations × identities, cases per cell, red where anything failed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    labels = sorted({r.label for r in results}, key=lambda s: (s.split()[1], s.split()[0]))
    who = list(dict.fromkeys(r.identity for r in results))
    cases = np.zeros((len(labels), len(who)))
    fails = np.zeros_like(cases)
    for r in results:
        i, j = labels.index(r.label), who.index(r.identity)
        cases[i, j] += r.cases
        fails[i, j] += sum(r.failures.values())
    fig, ax = plt.subplots(figsize=(7.5, 0.32 * len(labels) + 1.6))
    ax.imshow(np.where(fails > 0, 1.0, 0.0), cmap="RdYlGn_r", vmin=-0.6, vmax=1.6,
              aspect="auto")
    for i in range(len(labels)):
        for j in range(len(who)):
            text = f"{int(cases[i, j])}" + (f" / {int(fails[i, j])} fail" if fails[i, j] else "")
            ax.text(j, i, text, ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(who)), who, fontsize=8)
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    total = int(cases.sum())
    ax.set_title(f"schemathesis: {total} cases, {int(fails.sum())} failures "
                 "(cell: cases; green = all checks passed)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main() -> None:
    """Serve a fresh bank, fuzz it, print the table, write the figure and JSON."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--max-examples", type=int, default=50, help="cases per operation, mode "
                    "and identity")
    ap.add_argument("--no-negative", action="store_true", help="valid cases only")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()

    from rich.console import Console
    from rich.table import Table

    from tests.reliability.fuzzing import CHECK_NAMES, fuzz
    from tests.reliability.service import served

    console = Console(width=160)
    with tempfile.TemporaryDirectory() as tmp, served(Path(tmp)) as env:
        t0 = time.perf_counter()
        results = fuzz(env.url, {"no key": {}, "read key": env.reader, "admin key": env.admin},
                       max_examples=args.max_examples, negative=not args.no_negative)
        seconds = time.perf_counter() - t0
    by_op: dict[str, dict[str, Counter[str]]] = {}
    for r in results:
        entry = by_op.setdefault(r.label, {"statuses": Counter(), "failures": Counter(),
                                           "cases": Counter()})
        entry["statuses"].update({str(k): v for k, v in r.statuses.items()})
        entry["failures"].update(r.failures)
        entry["cases"][r.identity] += r.cases
    short = {c: c.replace("_conformance", "").replace("not_a_server_error", "no 5xx")
             for c in CHECK_NAMES}
    table = Table(title=f"schemathesis {args.max_examples} examples × "
                        f"{'positive+negative' if not args.no_negative else 'positive'} × 3 "
                        f"identities: {sum(r.cases for r in results)} cases in {seconds:.0f} s")
    table.add_column("operation")
    table.add_column("cases", justify="right")
    table.add_column("statuses")
    for c in CHECK_NAMES:
        table.add_column(short[c], justify="right")
    for label, e in by_op.items():
        statuses = " ".join(f"{k}:{v}" for k, v in sorted(e["statuses"].items()))
        # Failures of a check are named by the failure class; count them under the check.
        table.add_row(label, str(sum(e["cases"].values())), statuses,
                      *[str(sum(v for k, v in e["failures"].items()
                                if c in k.lower() or k in _ALIASES.get(c, ())))
                        for c in CHECK_NAMES])
    console.print(table)
    total_fail = sum(sum(r.failures.values()) for r in results)
    fivexx = sum(v for r in results for k, v in r.statuses.items() if k >= 500)
    console.print(f"operations {len(by_op)}, cases {sum(r.cases for r in results)}, 5xx "
                  f"{fivexx}, check failures {total_fail}")
    for r in results:
        for ex in r.examples:
            console.print(f"  {r.label} [{r.identity}]: {ex}")
    args.out.mkdir(parents=True, exist_ok=True)
    plot(results, args.out / "fuzz.png")
    (args.out / "fuzz.json").write_text(json.dumps({
        "max_examples": args.max_examples, "negative": not args.no_negative,
        "seconds": seconds, "five_xx": fivexx, "failures": total_fail,
        "operations": {k: {"cases": sum(v["cases"].values()), "statuses": dict(v["statuses"]),
                           "failures": dict(v["failures"])} for k, v in by_op.items()}},
        indent=1))
    console.print(f"wrote {args.out / 'fuzz.png'} and fuzz.json")
    if fivexx or total_fail:
        raise SystemExit(1)


#: schemathesis failure class names → the check that raises them.
_ALIASES = {"not_a_server_error": ("ServerError",),
            "response_schema_conformance": ("JsonSchemaError", "MalformedJson"),
            "status_code_conformance": ("UndefinedStatusCode",),
            "content_type_conformance": ("UndefinedContentType", "MalformedMediaType",
                                         "MissingContentType"),
            "response_headers_conformance": ("MissingHeaders", "JsonSchemaError")}

if __name__ == "__main__":
    main()
