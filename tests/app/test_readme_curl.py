"""The README's curl examples, run as they are against a served app (issue 31).

The commands between the README's ``readme-curl`` markers run through bash, in a folder
holding a ``body.json`` shaped as the README's (its parameters, input name and shape; the
data a real window), with ``URL`` and ``KEY`` set as the README says. The answers must have
the fields of the README's example answers, adapted and for a rejected regime.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest

from app.background import running
from app.main import create_app
from registry.artifacts import LocalArtifactStore
from registry.contexts.flows import AdaptOutcome
from registry.db import Database
from registry.services import AdaptationInputs, NewTrial, Registry
from tests.app.builders import trial
from tests.app.conftest import _keys, make_settings, register_tiny
from tests.app.served import seed

README = Path(__file__).resolve().parents[2] / "README.md"
MODEL = "tipforce-lstm"

pytestmark = pytest.mark.skipif(shutil.which("curl") is None, reason="curl is not installed")


def _json_blocks(text: str) -> list[dict[str, object]]:
    return [json.loads(b) for b in re.findall(r"```json\n(.*?)```", text, re.S)]


def readme_commands() -> list[str]:
    """Return the curl commands between the README's markers, continuation lines joined."""
    text = README.read_text()
    section = text.split("<!-- readme-curl:start", 1)[1].split("<!-- readme-curl:end", 1)[0]
    (script,) = re.findall(r"```bash\n(.*?)```", section, re.S)
    return [c.strip() for c in script.replace("\\\n", " ").splitlines() if c.strip()]


@pytest.fixture
def served(database: Database, tmp_path: Path, backbone_dir: Path) -> Iterator[dict[str, str]]:
    """Serve the tiny backbone as tipforce-lstm@production; reads need a key."""
    settings = make_settings(tmp_path, database, read_requires_key=True)
    store = LocalArtifactStore(settings.registry.artifacts_dir)
    register_tiny(database, store, backbone_dir, name=MODEL)
    keys = _keys(database)
    seed(database, f"{MODEL}@1", {"surface": "steel", "tool": "soft"})
    _reject(Registry(database, store), "composite", "standard")
    with running(create_app(settings, db=database)) as url:
        yield {"URL": url, "KEY": keys["read"]["Authorization"].removeprefix("Bearer ")}


def _reject(reg: Registry, surface: str, tool: str) -> None:
    version = reg.get_model_version(MODEL)
    job = reg.enqueue_adaptation(
        model_version_id=version.id, labels={"surface": surface, "tool": tool},
        created_by="tests", max_attempts=1,
        inputs=lambda trials: AdaptationInputs(model=version.ref, k=len(trials),
                                               trials=tuple(t.digest for t in trials)),
        trials=[NewTrial(data=b"t,fsr\n0,1\n", filename="a.csv", n_rows=1, meta={})])
    reg.claim_next_job(worker="tests")
    reg.finish_adaptation(job_id=job.id, created_by="tests", outcome=AdaptOutcome(
        z=(0.0,) * version.d_z, decision="rejected", reason="cross-validated RMSE worse"))


def _body(example: dict[str, object], parameters: dict[str, object] | None = None
          ) -> dict[str, object]:
    (tensor,) = example["inputs"]  # type: ignore[misc]
    _, t, f = tensor["shape"]
    x = trial(3, "steel", "soft").features()[-t:]
    assert x.shape == (t, f)
    return {**example, "parameters": parameters or example["parameters"],
            "inputs": [{**tensor, "data": np.asarray(x[None], float).ravel().tolist()}]}


def _run(command: str, env: dict[str, str], cwd: Path) -> dict[str, object]:
    done = subprocess.run(["bash", "-c", command], env={"PATH": "/usr/bin:/bin", **env},
                          cwd=cwd, capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 0, (command, done.stderr)
    out: dict[str, object] = json.loads(done.stdout)
    return out


def test_the_readme_curl_examples_run_as_they_are(served: dict[str, str],
                                                  tmp_path: Path) -> None:
    text = README.read_text()
    body, adapted, fallback = _json_blocks(text.split("## Calling the service", 1)[1])[:3]
    (tmp_path / "body.json").write_text(json.dumps(_body(body)))
    commands = readme_commands()
    assert len(commands) == 5, commands
    answers = [_run(c, served, tmp_path) for c in commands]
    meta, infer, infer_production, config, stats = answers
    assert meta["name"] == MODEL
    for got in (infer, infer_production):
        assert set(got) == set(adapted)
        assert set(got["parameters"]) == set(adapted["parameters"])  # type: ignore[arg-type]
        assert got["parameters"]["context"] == "adapted"  # type: ignore[index]
        assert [o["name"] for o in got["outputs"]] == ["force_adc", "force_n"]  # type: ignore[attr-defined]
        assert got["id"] == body["id"]
    assert config["name"] == MODEL
    assert stats["model_stats"][0]["inference_count"] == 2  # type: ignore[index]

    # The README's answer for a rejected regime: the same request, another regime.
    (tmp_path / "body.json").write_text(json.dumps(_body(body, {
        "surface": "composite", "tool": "standard"})))
    got = _run(commands[1], served, tmp_path)
    assert got["parameters"] == fallback["parameters"]
    assert set(got) == set(fallback)
    # strict, as the README says: a 404 instead.
    (tmp_path / "body.json").write_text(json.dumps(_body(body, {
        "surface": "composite", "tool": "standard", "strict": True})))
    r = httpx.post(f"{served['URL']}/v2/models/{MODEL}/infer",
                   content=(tmp_path / "body.json").read_bytes(),
                   headers={"Authorization": f"Bearer {served['KEY']}",
                            "Content-Type": "application/json"})
    assert r.status_code == 404
