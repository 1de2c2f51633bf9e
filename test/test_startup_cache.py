"""The per-user cache that shortens a fresh process's start-up (crane_twin.model.diskcache):
bit-identical outputs with and without it, and no scipy.signal import once it is warm."""
import json
import os
import subprocess
import sys

CHILD = r"""
import hashlib, json, sys
from crane_twin.model import load_parameters, simulate
result = simulate(load_parameters(), "D1-F2-d20-F", duration_s=0.05)
digest = hashlib.sha256(b"".join(a.tobytes() for a in result.arrays().values())).hexdigest()
print(json.dumps({"digest": digest, "scipy_signal": "scipy.signal" in sys.modules}))
"""


def _child(cache):
    env = dict(os.environ, CRANE_TWIN_CACHE_DIR=str(cache))
    proc = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_warm_cache_skips_scipy_changes_no_bit_and_survives_damage(tmp_path):
    cache = tmp_path / "cache"
    cold = _child(cache)  # computes as without a cache, and fills it
    entries = sorted(p.name.split("-")[0] for p in cache.iterdir())
    assert entries == ["antialias", "antialias", "equilibrium"]  # the two decimators' designs, one equilibrium
    warm = _child(cache)
    assert cold["scipy_signal"] and not warm["scipy_signal"]
    assert cold["digest"] == warm["digest"]
    for entry in cache.iterdir():
        entry.write_bytes(b"not an array")
    damaged = _child(cache)  # recomputed, not trusted
    assert damaged["digest"] == cold["digest"] and damaged["scipy_signal"]
