"""Compile every numba kernel a run calls ahead of time, and say when a run will compile anyway.

numba compiles the model's kernels on first use (25-70 s on two busy cores)
and keeps them in its on-disk cache (``__pycache__/*.nbi`` index + ``*.nbc``
data beside each source file). ``python -m crane_twin.model.precompile``
(the Makefile's venv step) fills that cache by running each entry point
once, so the first ``make run`` starts at once, and then builds the
ahead-of-time module (:mod:`crane_twin.model.aot`, ~1 min) that lets a
fresh process skip numba altogether (:mod:`crane_twin.model.kernels`).
``--jit-only`` stops after the first part.

:func:`announce_compile` lets a command that is about to start the model
print one line instead of staying silent while a compile happens anyway (a
new checkout, an edited kernel, a cleared cache). It looks only at the
cache's index files (no numba import, well under a millisecond): an entry
point whose index is missing or older than its source file will compile.
It cannot see a CPU or numba change (numba then recompiles without notice);
that case is rare within one virtualenv.
"""
from __future__ import annotations

import hashlib
import os
import sys
import time
from pathlib import Path

from crane_twin.model import kernels

__all__ = ["ENTRY_POINTS", "stale_kernels", "announce_compile", "warm_up", "main"]

_PACKAGE = Path(__file__).resolve().parents[1]
#: Source file (relative to the package) -> the njit functions Python calls on a run's path
#: (the others are compiled into these).
ENTRY_POINTS = {str(kernels.source_path(module).relative_to(_PACKAGE)): names
                for module, names in kernels.SOURCES.items()}
MESSAGE = "compiling the model kernel (first use, ~30 s) ..."


def _cache_dirs(source: Path):
    """Where numba may keep the cache of ``source`` (numba.core.caching's locators): NUMBA_CACHE_DIR,
    the in-tree ``__pycache__``, the user cache; the first and last name a subfolder after the
    source folder and the SHA-1 of its absolute path."""
    folder = os.path.dirname(os.path.abspath(source))
    sub = f"{os.path.basename(folder)}_{hashlib.sha1(folder.encode()).hexdigest()}"
    dirs = [source.parent / "__pycache__",
            Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba" / sub]
    if os.environ.get("NUMBA_CACHE_DIR"):
        dirs.append(Path(os.environ["NUMBA_CACHE_DIR"]) / sub)
    return dirs


def stale_kernels(package: Path = _PACKAGE) -> list[str]:
    """Entry points (``file:function``) whose numba cache index is missing or older than the source.

    Parameters
    ----------
    package : Path
        The ``crane_twin`` package folder (default: this one).
    """
    tag = f"py{sys.version_info.major}{sys.version_info.minor}"
    stale = []
    for rel, functions in ENTRY_POINTS.items():
        source = package / rel
        source_mtime = source.stat().st_mtime
        for fn in functions:
            pattern = f"{source.stem}.{fn}-*.{tag}.nbi"
            newest = 0.0
            for d in _cache_dirs(source):
                newest = max([newest] + [p.stat().st_mtime for p in d.glob(pattern)])
            if newest < source_mtime:
                stale.append(f"{rel}:{fn}")
    return stale


def announce_compile(stream=None, package: Path = _PACKAGE) -> bool:
    """Print :data:`MESSAGE` on ``stream`` (default stderr) if a kernel will compile; True if it did.

    Nothing compiles when the ahead-of-time module is there (``package`` being this one)."""
    if (package == _PACKAGE and kernels.backend() == "aot") or not stale_kernels(package):
        return False
    stream = sys.stderr if stream is None else stream
    print(MESSAGE, file=stream, flush=True)
    return True


def warm_up() -> float:
    """Run every entry point once through the JIT (loads or compiles and caches them); returns the wall time [s]."""
    from crane_twin.model import aot

    start = time.perf_counter()
    with kernels.forced_jit():
        aot.exercise()
    return time.perf_counter() - start


def _seed_designs() -> int:
    """The anti-alias designs beside the package, so that a new user's first process need not
    import scipy.signal (:func:`diskcache.seed_package`); how many are there."""
    from crane_twin.model import diskcache
    from crane_twin.model.decimation import design_entries

    return diskcache.seed_package(design_entries())


def build_ahead_of_time(exercised: bool = False) -> int:
    """Build the ahead-of-time module unless a fresh one is there; one line on stderr either way. Always 0:
    without it the JIT runs (the same results, ~0.8 s more start-up per process). ``exercised``: the
    JIT warm-up (:func:`warm_up`) has run in this process."""
    from crane_twin.model import aot

    if kernels.backend() == "aot":
        print(f"ahead-of-time kernels ready (cached, {kernels.module_paths()[0].name})", file=sys.stderr)
        return 0
    print("building the ahead-of-time kernels (~1 min) ...", file=sys.stderr, flush=True)
    start = time.perf_counter()
    try:
        path = aot.build(exercised=exercised)
    except RuntimeError as exc:
        print(f"no ahead-of-time kernels: {exc}; runs use numba's JIT cache (~0.8 s more start-up)",
              file=sys.stderr)
        return 0
    kernels.reset()
    print(f"ahead-of-time kernels ready (built in {time.perf_counter() - start:.0f} s, {path})", file=sys.stderr)
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    stale = stale_kernels()
    if stale:
        print(MESSAGE, file=sys.stderr, flush=True)
    wall = warm_up()
    designs = _seed_designs()
    left = stale_kernels()
    if left:  # the cache could not be written (read-only install): a warning, not a broken set-up
        print(f"numba did not cache {', '.join(left)}; each run compiles them (~30 s)", file=sys.stderr)
    else:
        print(f"model kernel ready ({'compiled' if stale else 'cached'}, {wall:.1f} s; "
              f"{designs} filter designs beside the package)", file=sys.stderr)
    if "--jit-only" in argv:
        return 0
    return build_ahead_of_time(exercised=True)


if __name__ == "__main__":
    sys.exit(main())
