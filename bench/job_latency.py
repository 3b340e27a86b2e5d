"""Job latency: from the start of an upload to a usable context, through the HTTP API.

For each repetition: upload K support trials (POST /adaptations), time the 202, poll the
job until it succeeds, then time until the first inference with the new context
answers. The server runs in its own process (`tipforce serve`, SQLite, in-process job
thread). Trials are simulated (physics simulator); the backbone is a randomly
initialised FiLM LSTM unless --artifacts names an export (the fit's cost does not
depend on the weights much).

    python bench/job_latency.py [--k 5] [--repeats 3] [--artifacts DIR] [--no-gate]

Every job runs the validation gate (leave-one-trial-out fits of z and z + readout) unless
--no-gate (TIPFORCE_ADAPT_GATE=false: the same figures are measured, every fit is kept);
a rejected job leaves no context, so its row has no "usable" time.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from http_infer import MODEL, Server, export_random, prepare


def simulated_trials(out: Path, k: int, surface: str, tool: str) -> list[Path]:
    """Simulate k trials of a regime and write them as Parquet."""
    from physics.simulate import simulate_trial
    from physics.trial import write_trial

    return [write_trial(simulate_trial(surface, tool, seed=1000 + i), out / f"s{i}.parquet")
            for i in range(k)]


def main() -> None:
    """Run the benchmark and print the table."""
    from rich.console import Console
    from rich.table import Table

    from client.http import Client

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--artifacts", type=Path, default=None)
    ap.add_argument("--gate", action=argparse.BooleanOptionalAction, default=True)
    args = ap.parse_args()
    regimes = [("steel", "soft"), ("composite", "hard"), ("wood", "soft"),
               ("steel", "hard")][: args.repeats]
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        artifacts = args.artifacts or export_random(root / "export")
        token = prepare(root / "data", artifacts)
        files = {r: simulated_trials(root / "trials" / f"{r[0]}_{r[1]}", args.k, *r)
                 for r in regimes}
        server = Server(root / "data", TIPFORCE_JOB_POLL_S="0.2",
                        TIPFORCE_ADAPT_GATE=str(args.gate).lower())
        table = Table(title=f"Upload → usable context (K={args.k} simulated trials, "
                            f"{os.cpu_count()} CPUs, gate {'on' if args.gate else 'off'})")
        for col in ("regime", "202 ms", "job done s", "usable s", "fit rows",
                    "RMSE before → after (support, ADC)", "decision"):
            table.add_column(col, justify="right")
        try:
            with Client(server.url, api_key=token, timeout=120) as tf:
                x = np.zeros((1, 150, 24), np.float32)
                for surface, tool in regimes:
                    t0 = time.perf_counter()
                    job = tf.submit_adaptation(files[(surface, tool)], model=f"{MODEL}@1",
                                               surface=surface, tool=tool)
                    t_accept = time.perf_counter() - t0
                    done = tf.wait(job["id"], timeout_s=300, poll_s=0.05)
                    t_done = time.perf_counter() - t0
                    while done["state"] == "succeeded":
                        try:
                            tf.infer(MODEL, x, surface=surface, tool=tool)
                            break
                        except Exception:  # the context cache may lag by its TTL
                            time.sleep(0.01)
                    t_usable = time.perf_counter() - t0
                    rows = sum(t.get("rows") or 0 for t in done["trials"])
                    table.add_row(f"{surface}×{tool}", f"{t_accept * 1e3:.0f}",
                                  f"{t_done:.2f}", f"{t_usable:.2f}"
                                  if done["state"] == "succeeded" else "–", str(rows),
                                  f"{done['rmse_before']:.1f} → {done['rmse_after']:.1f}",
                                  str(done.get("decision")))
        finally:
            server.stop()
        Console().print(table)


if __name__ == "__main__":
    main()
