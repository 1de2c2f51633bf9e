"""The compiled core (crane_twin._core): built from the sources in the tree, strict about its arguments,
and what a run loads instead of numba."""
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crane_twin import kernels as K
from crane_twin.model import load_parameters
from crane_twin.model.arrays import build_arrays

ROOT = Path(__file__).resolve().parents[1]


def test_the_loaded_core_is_built_from_these_sources():
    """An edited header without a rebuild would run stale code: BUILD_ID starts with setup.py's hash of the sources."""
    sources = sorted((ROOT / "crane_twin" / "model" / "core").glob("*.[ch]pp"))
    expected = hashlib.sha256(b"\0".join(p.read_bytes() for p in sources)).hexdigest()[:16]
    assert K.BUILD_ID.split("-")[0] == expected, \
        "the compiled core is stale: rebuild it (pip install -e . or python setup.py build_ext --inplace)"


@pytest.fixture(scope="module")
def model():
    return build_arrays(load_parameters(), "D1-F2-d20-F").model()


def test_wrong_arrays_are_refused_by_name(model):
    data, qdd = K.Data(), np.empty(19)
    args = dict(q=np.zeros(19), qd=np.zeros(19), z0=np.zeros(7), qdr=np.zeros(7), qddr=np.zeros(7), guess=np.zeros(19))

    def call(**change):
        a = {**args, **change}
        return K.dynamics(model, data, a["q"], a["qd"], a["z0"], 0.0, a["qdr"], a["qddr"], a["guess"],
                          change.get("qdd", qdd))

    with pytest.raises(ValueError, match="qd: dimension 0 must be 19"):
        call(qd=np.zeros(18))
    with pytest.raises(ValueError, match="z0: expected a numpy array of float64"):
        call(z0=np.zeros(7, dtype=np.float32))
    with pytest.raises(ValueError, match="qdd: must be C-contiguous"):
        call(qdd=np.empty(38)[::2])  # a copy would silently lose the result
    readonly = np.empty(19)
    readonly.flags.writeable = False
    with pytest.raises(ValueError, match="qdd: must be writeable"):
        call(qdd=readonly)
    with pytest.raises(ValueError, match="guess: expected a numpy array"):
        call(guess=[0.0] * 19)
    assert call()


def test_a_model_without_supports_has_none(model):
    arrays = build_arrays(load_parameters(), "D1-F2-d20-F")
    assert (model.n_base_supports, model.n_seat_supports) == (8, 4)
    bare = arrays.model(supports=False)
    assert (bare.n_base_supports, bare.n_seat_supports) == (0, 0)
    data = K.Data()
    q = np.zeros(19)
    q[2] = 1.0
    assert K.kinematics_and_bias(bare, data, q, np.zeros(19)) == 0.0
    assert K.kinematics_and_bias(model, data, q, np.zeros(19)) > 0.0


def test_a_run_imports_no_numba(tmp_path):
    code = ("import json, sys; from crane_twin.model import load_parameters, simulate; "
            "simulate(load_parameters(), 'D1-F2-d20-F', duration_s=0.01); "
            "print(json.dumps([m for m in ('numba', 'llvmlite', 'scipy.signal') if m in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "CRANE_TWIN_CACHE_DIR": str(tmp_path)})
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []
