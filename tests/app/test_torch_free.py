"""The serving path imports no torch: the runtime image installs the app without it."""

from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import importlib.abc, sys, tempfile

class NoTorch(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "onnx"):
            raise ModuleNotFoundError(f"No module named {name!r} (blocked)", name=name)
        return None

sys.meta_path.insert(0, NoTorch())
from app.cli import build
build()
from app.main import create_app
from app.settings import Settings
import app.jobs.flows, app.jobs.queue, client.http, runtime.adapt
create_app(Settings(data_dir=tempfile.mkdtemp()))
assert not [m for m in sys.modules if m.split(".")[0] in ("torch", "onnx")]
print("ok")
"""


def test_app_cli_jobs_and_adaptation_import_without_torch() -> None:
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         timeout=120, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip().endswith("ok")
