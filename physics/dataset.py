"""Benchmark dataset layout, as the simulator imports it: see ``signals.dataset``.

``DIR/<surface>__<tool>/trial_0000.parquet`` + ``DIR/manifest.json``. Splits: the
baseline regime (wood × standard) has ``train`` and ``val``; every other regime has
``support`` (few-shot adaptation) and ``test``; ``--oracle N`` adds an ``oracle`` split of
N in-domain training trials per shifted regime.
"""

from __future__ import annotations

from signals.dataset import (
    MANIFEST,
    MANIFEST_SCHEMA,
    SPLITS,
    Dataset,
    TrialEntry,
    entry_for,
    file_digest,
    read_manifest,
    write_manifest,
)

__all__ = ["MANIFEST", "MANIFEST_SCHEMA", "SPLITS", "Dataset", "TrialEntry", "entry_for",
           "file_digest", "read_manifest", "write_manifest"]
