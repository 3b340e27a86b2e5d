"""Without numba the contact chain and FSR run as plain Python and give the same numbers."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = """
import sys
if sys.argv[1] == "python":
    sys.modules["numba"] = None  # as if numba were not installed
import numpy as np
from physics.contact import simulate_contact, static_penetration
from physics.contact._jit import has_numba
from physics.contact.probe import Probe
from physics.params import load_regime
from physics.sensors import fsr_adc
assert has_numba() == (sys.argv[1] == "numba")
p = load_regime("steel", "soft")
kin = Probe(depth=static_penetration(3.0, 0.5, p), approach=0.5, hold=0.3, slide=1.5,
            lift=0.5).kinematics()
r = simulate_contact(kin, p, np.random.default_rng(0))
adc = fsr_adc(t=kin.t, contact=r, params=p, rng=np.random.default_rng(0))
np.save(sys.argv[2], np.column_stack([r.force, r.sponge_compression, r.load_distribution, adc]))
"""


@pytest.mark.slow
def test_python_fallback_matches_the_compiled_loops(tmp_path: Path) -> None:
    out = {}
    for mode in ("numba", "python"):
        path = tmp_path / f"{mode}.npy"
        subprocess.run([sys.executable, "-c", SCRIPT, mode, str(path)], check=True,
                       cwd=Path(__file__).resolve().parents[2], timeout=120)
        out[mode] = np.load(path)
    assert out["numba"].shape == out["python"].shape
    assert np.allclose(out["numba"], out["python"], rtol=1e-9, atol=1e-12)
