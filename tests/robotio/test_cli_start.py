"""`tipforce --help` stays light: the CLI root and every command's --help import no heavy library.

A module-presence check in a fresh interpreter, not a timing (timings live in
bench/cli_start.py): if a package's `cli` module imports numpy, scipy, pandas, torch,
onnxruntime or SQLAlchemy at import time, every CLI start pays for it again.
"""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("numpy", "scipy", "pandas", "torch", "onnxruntime", "sqlalchemy")

SCRIPT = """
import json, sys
import typer.main
from app.cli import build

root = typer.main.get_command(build())

def paths(cmd, prefix):
    yield prefix
    if hasattr(cmd, "commands"):
        for name, sub in cmd.commands.items():
            yield from paths(sub, [*prefix, name])

seen = []
for path in paths(root, []):
    try:
        root.main([*path, "--help"], prog_name="tipforce", standalone_mode=False)
    except SystemExit:
        pass
    seen.append(" ".join(path))
print(json.dumps({"commands": seen, "heavy": sorted(
    m for m in sys.modules if m.split(".")[0] in HEAVY)}))
"""


def test_cli_help_imports_no_heavy_library() -> None:
    script = f"HEAVY = {HEAVY!r}\n{SCRIPT}"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    # The walk really visited the commands (a broken walk would pass vacuously).
    assert {"", "simulate", "diagnose", "serve", "models list", "import rosbag",
            "import mis-tool", "import csv", "robot stream"} <= set(doc["commands"])
    heavy_roots = sorted({m.split(".")[0] for m in doc["heavy"]})
    assert heavy_roots == [], f"--help imported {heavy_roots}: move these imports into commands"


TORCH_FREE = """
import importlib.abc, sys

class NoTorch(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "onnx", "training"):
            raise ModuleNotFoundError(f"No module named {name!r} (blocked)", name=name)
        return None

sys.meta_path.insert(0, NoTorch())
import robotio.bridge, robotio.cli, robotio.importers, robotio.rosbag, robotio.rtde
import robotio.csv_import
print("ok")
"""


def test_robotio_imports_without_torch_or_training() -> None:
    """robotio runs in the serving image (no torch) and on a robot PC."""
    out = subprocess.run([sys.executable, "-c", TORCH_FREE], capture_output=True, text=True,
                         timeout=120, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip() == "ok"
