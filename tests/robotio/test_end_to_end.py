"""A ROS 2 bag and an RTDE log become trials that adapt a context through the HTTP API."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from physics.dataset import Dataset
from physics.trial import read_trial
from robotio.importers import import_rosbag, import_rtde
from tests.app.builders import SURFACE, TOOL, trial, trial_bytes
from tests.app.conftest import Env, wait_for_job
from tests.robotio.builders import BagSpec, from_trial, write_bag, write_rtde_csv

N_SAMPLES = 1500  # 5 s per trial


def test_bag_and_rtde_log_adapt_a_context_over_http(env: Env, tmp_path: Path) -> None:
    out = tmp_path / "imported"
    # The robot's channels are synthetic trials of the regime (the same generator as the
    # adaptation tests), recorded at 500 Hz: three as ROS 2 bags, two as RTDE logs.
    for i, storage in enumerate(("sqlite3", "mcap", "mcap")):
        spec = BagSpec(duration=N_SAMPLES / 300, fsr_rate=250.0,
                       signals=from_trial(trial(10 + i, n=N_SAMPLES)))
        import_rosbag(write_bag(tmp_path / f"bag{i}", storage, spec), out, surface=SURFACE,
                      tool=TOOL)
    for i in (3, 4):
        log = write_rtde_csv(tmp_path / f"log{i}.csv", duration=N_SAMPLES / 300,
                             signals=from_trial(trial(10 + i, n=N_SAMPLES)))
        import_rtde(log, out, surface=SURFACE, tool=TOOL)
    entries = Dataset(out).select(surface=SURFACE, tool=TOOL, split="support")
    assert len(entries) == 5
    files = [out / e.file for e in entries]
    # The import is faithful: the bag's trial follows the source trial (which carries
    # broadband sensor noise up to its 150 Hz Nyquist, which the anti-aliasing trims).
    imported, source = read_trial(files[0]), trial(10, n=N_SAMPLES)
    n = min(len(imported.frame), len(source.frame)) - 20
    a, b = imported.features()[20:n], source.features()[20:n]
    rel = np.sqrt(np.mean((a - b) ** 2, axis=0)) / (b.std(axis=0) + 1e-6)
    assert rel.max() < 0.25, rel
    assert np.median(rel) < 0.05, rel

    imported_job = adapt(env, [(f.name, f.read_bytes()) for f in files])
    # The reference: the same five source trials uploaded as they are.
    direct_job = adapt(env, [(f"src_{i}.parquet", trial_bytes(trial(10 + i, n=N_SAMPLES)))
                             for i in range(5)])
    for label, job in (("imported", imported_job), ("direct", direct_job)):
        print(label, job["state"], job["rmse_before"], job["rmse_after"])  # shown with -s
        # "rejected" is the service's validation gate keeping the old context (the tiny
        # test backbone is weak); the fit itself ran on the uploaded trials either way.
        assert job["state"] in ("succeeded", "rejected"), job
        assert job["k"] == 5
        assert float(job["rmse_after"]) < float(job["rmse_before"])  # type: ignore[arg-type]
    # The imported trials carry the same information as the source trials: the z₀ support
    # error and the fitted error agree closely.
    for key in ("rmse_before", "rmse_after"):
        a, b = float(imported_job[key]), float(direct_job[key])  # type: ignore[arg-type]
        assert abs(a - b) < 0.15 * b, (key, a, b)
    # The imported trials adapt the context (5 s trials: with 2 s ones the tiny backbone's
    # gate rejects both uploads alike). The direct job, run second, must then also beat the
    # context the imported job made, so the gate may keep that one: either end is right.
    assert imported_job["state"] == "succeeded", imported_job
    ctx = env.client.get(f"/contexts/{imported_job['context_id']}").json()
    assert ctx["surface"] == SURFACE
    assert ctx["current"]["job_id"] == imported_job["id"]
    assert len(ctx["current"]["support_digests"]) == 5


def adapt(env: Env, files: list[tuple[str, bytes]]) -> dict[str, object]:
    r = env.client.post(
        "/adaptations", headers=env.writer,
        data={"model": "tiny@production", "surface": SURFACE, "tool": TOOL, "mode": "z"},
        files=[("trials", (name, data, "application/octet-stream")) for name, data in files])
    assert r.status_code == 202, r.text  # every upload check passed on the imported files
    return wait_for_job(env.client, r.json()["id"])
