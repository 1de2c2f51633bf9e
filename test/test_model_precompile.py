"""crane_twin.model.precompile: the warm-up fills numba's cache, and a stale cache is announced."""
import hashlib
import io
import os
import shutil
import sys

from crane_twin.model import precompile as P

TAG = f"py{sys.version_info.major}{sys.version_info.minor}"


def fake_package(tmp_path):
    """A package tree with the entry points' sources and a fresh index file for each."""
    for rel, functions in P.ENTRY_POINTS.items():
        src = tmp_path / rel
        src.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(P._PACKAGE / rel, src)
        os.utime(src, (1000.0, 1000.0))
        cache = src.parent / "__pycache__"
        cache.mkdir(exist_ok=True)
        for k, fn in enumerate(functions):
            index = cache / f"{src.stem}.{fn}-{10 + k}.{TAG}.nbi"
            index.write_bytes(b"")
            os.utime(index, (2000.0, 2000.0))
    return tmp_path


def test_fresh_cache_is_silent_and_a_stale_one_is_announced(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "nothing"))
    pkg = fake_package(tmp_path / "crane_twin")
    out = io.StringIO()
    assert P.stale_kernels(pkg) == [] and not P.announce_compile(out, pkg) and out.getvalue() == ""
    # an edited kernel: its source is newer than every index
    os.utime(pkg / "model" / "_kernel.py", (3000.0, 3000.0))
    stale = P.stale_kernels(pkg)
    assert stale == [f"model/_kernel.py:{fn}" for fn in P.ENTRY_POINTS["model/_kernel.py"]]
    assert P.announce_compile(out, pkg) and out.getvalue() == P.MESSAGE + "\n"
    # a cleared cache
    shutil.rmtree(pkg / "__pycache__")
    assert "_setpoints_kernel.py:evaluate_knots" in P.stale_kernels(pkg)
    # NUMBA_CACHE_DIR: a folder named after the source folder and the SHA-1 of its path
    folder = os.path.abspath(pkg)
    user = tmp_path / "numba_cache" / f"crane_twin_{hashlib.sha1(folder.encode()).hexdigest()}"
    user.mkdir(parents=True)
    (user / f"_setpoints_kernel.evaluate_knots-63.{TAG}.nbi").write_bytes(b"")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba_cache"))
    assert "_setpoints_kernel.py:evaluate_knots" not in P.stale_kernels(pkg)


def test_warm_up_leaves_every_entry_point_cached():
    P.warm_up()
    assert P.stale_kernels() == []
