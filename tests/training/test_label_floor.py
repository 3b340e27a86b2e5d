"""The label floor: memoryless maps from the simulator's true tip force to the FSR."""

from __future__ import annotations

from pathlib import Path

from physics.benchmark import regime_jobs, write_jobs
from training.tables.label_floor import label_floor


def test_load_share_explains_part_of_the_label(tmp_path: Path) -> None:
    jobs = regime_jobs("wood", "standard", (("train", 3), ("val", 1)), seed=0, fmt="parquet",
                       overrides={"motion.duration": 8.0})
    write_jobs(tmp_path, jobs, info={}, workers=1, progress=False)
    doc = label_floor(tmp_path)
    force, shared = doc["maps"]["tip force"], doc["maps"]["tip force × load share η"]
    assert len(doc["trials"]) == 1
    assert len(force["trial_offsets_adc"]) == 1
    assert 0 < shared["val_rmse_adc"] < force["val_rmse_adc"]
