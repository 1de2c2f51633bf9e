"""The per-user cache that shortens a fresh process's start-up (crane_twin.model.diskcache):
bit-identical outputs with and without it, and no scipy.signal import once it is warm."""
import json
import os
import subprocess
import sys

CHILD = r"""
import hashlib, json, os, sys
from crane_twin.model import diskcache, load_parameters, simulate
if os.environ.get("WITHOUT_PACKAGE_TIER"):
    diskcache.package_dir = lambda: None
result = simulate(load_parameters(), "D1-F2-d20-F", duration_s=0.05)
digest = hashlib.sha256(b"".join(a.tobytes() for a in result.arrays().values())).hexdigest()
print(json.dumps({"digest": digest, "scipy_signal": "scipy.signal" in sys.modules}))
"""


def _child(cache, package_tier=False):
    env = dict(os.environ, CRANE_TWIN_CACHE_DIR=str(cache))
    if not package_tier:
        env["WITHOUT_PACKAGE_TIER"] = "1"
    proc = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_warm_cache_skips_scipy_changes_no_bit_and_survives_damage(tmp_path):
    cache = tmp_path / "cache"
    cold = _child(cache)  # computes as without a cache, and fills it
    entries = sorted(p.name.split("-")[0] for p in cache.iterdir())
    # the three decimators' designs (acceleration, joints, loads), one equilibrium
    assert entries == ["antialias", "antialias", "antialias", "equilibrium"]
    warm = _child(cache)
    assert cold["scipy_signal"] and not warm["scipy_signal"]
    assert cold["digest"] == warm["digest"]
    for entry in cache.iterdir():
        entry.write_bytes(b"not an array")
    damaged = _child(cache)  # recomputed, not trusted
    assert damaged["digest"] == cold["digest"] and damaged["scipy_signal"]


def test_a_new_user_finds_the_filter_designs_beside_the_package(tmp_path):
    from crane_twin.model import diskcache
    from crane_twin.model.decimation import design_entries

    assert diskcache.seed_package(design_entries()) == 5  # what the venv step does
    without = _child(tmp_path / "without")
    new_user = _child(tmp_path / "new-user", package_tier=True)
    assert without["scipy_signal"] and not new_user["scipy_signal"]
    assert new_user["digest"] == without["digest"]
    # the user's own cache gets the equilibrium only; the designs stay beside the package
    assert sorted(p.name.split("-")[0] for p in (tmp_path / "new-user").iterdir()) == ["equilibrium"]
