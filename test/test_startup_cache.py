"""What shortens a fresh process's start-up: the per-user cache (crane_twin.model.diskcache) and the filter
designs shipped with the package. Bit-identical outputs with and without them, and no scipy.signal import."""
import json
import os
import subprocess
import sys

import numpy as np
from scipy import signal

from crane_twin.model import decimation

CHILD = r"""
import hashlib, json, os, sys
from crane_twin.model import decimation, load_parameters, simulate
if os.environ.get("WITHOUT_SHIPPED_DESIGNS"):
    decimation.SHIPPED = decimation.SHIPPED.with_name("absent.json")
result = simulate(load_parameters(), "D1-F2-d20-F", duration_s=0.05)
digest = hashlib.sha256(b"".join(a.tobytes() for a in result.arrays().values())).hexdigest()
print(json.dumps({"digest": digest, "scipy_signal": "scipy.signal" in sys.modules}))
"""


def _child(cache, shipped=True):
    env = dict(os.environ, CRANE_TWIN_CACHE_DIR=str(cache))
    if not shipped:
        env["WITHOUT_SHIPPED_DESIGNS"] = "1"
    proc = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_warm_cache_changes_no_bit_and_survives_damage(tmp_path):
    cache = tmp_path / "cache"
    cold = _child(cache)  # computes as without a cache, and fills it
    assert sorted(p.name.split("-")[0] for p in cache.iterdir()) == ["equilibrium"]  # the designs are shipped
    warm = _child(cache)
    assert not cold["scipy_signal"] and not warm["scipy_signal"]
    assert cold["digest"] == warm["digest"]
    for entry in cache.iterdir():
        entry.write_bytes(b"not an array")
    damaged = _child(cache)  # recomputed, not trusted
    assert damaged["digest"] == cold["digest"]


def test_without_the_shipped_designs_scipy_designs_the_same_filters(tmp_path):
    cache = tmp_path / "cache"
    shipped = _child(tmp_path / "shipped")
    designed = _child(cache, shipped=False)
    assert designed["scipy_signal"] and designed["digest"] == shipped["digest"]
    assert sorted(p.name.split("-")[0] for p in cache.iterdir()) == ["antialias"] * 3 + ["equilibrium"]  # Imu, joints, loads
    assert not _child(cache, shipped=False)["scipy_signal"]  # then from the per-user cache


def test_the_shipped_designs_are_scipys():
    """If scipy's cheby2 ever gives other numbers, regenerate the file with decimation.write_shipped_designs()."""
    for factor in decimation.SHIPPED_FACTORS:
        sos, zi = decimation._shipped(factor)
        want = signal.cheby2(decimation.ORDER, decimation.STOPBAND_DB, 1.0 / factor, btype="low", output="sos")
        np.testing.assert_array_equal(sos, want)
        np.testing.assert_array_equal(zi, signal.sosfilt_zi(want))
