"""Build the compiled kernels module that :mod:`crane_twin.model.kernels` loads.

numba's ahead-of-time compiler (``numba.pycc``) turns the ``@njit``
functions of :data:`kernels.SOURCES` into one CPython extension module that
needs only numpy at run time. It takes explicit signatures; they are the
ones a run really calls, read from the JIT dispatchers after
:func:`exercise` has run every kernel the way the product does (the
simulator, the ROS node's short blocks, the equilibrium solve, the
decimators' two output layouts). The module is compiled for this CPU
with the JIT's code generation (each kernel's own flags, such as
``error_model="numpy"`` and ``_nrt=False``, and the host CPU's model and
actual features: :func:`_as_the_jit_compiles`), which is what makes its
results bit for bit the JIT's (tested).

pycc links with the platform's C compiler through setuptools; where that is
missing the build fails with one line and the JIT stays in use. numba
marks pycc as deprecated (its replacement is not released); the kernels
keep running through the JIT on a numba without it.

The module and its manifest are written under temporary names and moved
into place, manifest first, so a reader finds either nothing or both whole.
"""
from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from crane_twin.model import kernels

__all__ = ["exercise", "numba_type_key", "build"]


def exercise():
    """Call every kernel as a run does, so that the JIT dispatchers hold the signatures to export."""
    import numpy as np

    from crane_twin.cases import DEFAULT_CASE
    from crane_twin.model.decimation import Decimator
    from crane_twin.model.parameters import load_parameters
    from crane_twin.model.simulator import Simulator, simulate, static_equilibrium

    params = load_parameters()
    simulate(params, DEFAULT_CASE, duration_s=0.02)  # stepping, decimators, setpoints
    sim = Simulator(params, DEFAULT_CASE)
    # frames, dynamics, make_work: the Newton solve, which a run finds in the per-user cache
    static_equilibrium(sim.arrays, sim.trajectory.positions[0], max_iter=1)
    # The node's one-sample blocks: (1, n) outputs that numba types as C-ordered.
    for rows in (10, 100):
        Decimator(10, 3).process(np.zeros((rows, 3)))
    sim.mass_matrix()
    sim.energy()


def numba_type_key(t):
    """:func:`kernels.type_key` of a value whose numba type is ``t``."""
    from numba import types
    from numba.np import numpy_support

    if isinstance(t, types.Array):
        return kernels.array_key(numpy_support.as_dtype(t.dtype), t.ndim, t.layout, t.mutable, t.aligned)
    if isinstance(t, types.BaseTuple):
        return tuple(numba_type_key(e) for e in t.types)
    return str(t)


def _signatures():
    """[(kernel, export name, numba signature)] of every signature the JIT compiled.

    The export's name is a hash of the kernel and its signature, not a count, so that two builds
    (which may hold the signatures in another order, or more of them) never give one name to
    two signatures."""
    out = []
    for module, names in kernels.SOURCES.items():
        mod = importlib.import_module(module)
        for name in names:
            for sig in getattr(mod, name).nopython_signatures:
                digest = hashlib.sha256(f"{name}{sig}".encode()).hexdigest()[:12]
                out.append((name, f"{name.lstrip('_')}__{digest}", sig))
    return out


@contextlib.contextmanager
def _as_the_jit_compiles():
    """pycc with the JIT's code generation: each export compiled with the flags its ``@njit``
    dispatcher compiles with, and for the host CPU's actual features.

    pycc compiles every export with one default set of flags: Python's error model (a float
    division by zero raises ZeroDivisionError instead of giving inf, as the kernels are written to
    expect, and every division carries that check) and reference counting on (the kernels'
    ``_nrt=False`` keeps atomic reference-count calls off array views), and it takes the CPU's
    features from its model name (a VM that hides AVX-512 from a CPU whose model has it would get
    an illegal instruction). The flags are rebuilt here the way numba's dispatcher builds them
    (``targetdescr.options.parse_as_flags``), keeping pycc's own three (no separate compile, which
    wrappers). These are numba internals, patched for the build only.
    """
    from numba.core import codegen
    from numba.pycc import compiler

    dispatchers = {kernels.jit_function(name).py_func: kernels.jit_function(name) for name in kernels._OWNER}
    original_compile = compiler.compile_extra
    original_features = getattr(codegen.AOTCPUCodegen, "_customize_tm_features", None)

    def compile_extra(typingctx, targetctx, func, args, return_type, flags, locals, library):
        dispatcher = dispatchers[func]
        jit_flags = compiler.Flags()
        dispatcher._compiler.targetdescr.options.parse_as_flags(jit_flags, dispatcher.targetoptions)
        for name in ("no_compile", "no_cpython_wrapper", "no_cfunc_wrapper"):
            setattr(jit_flags, name, getattr(flags, name))
        return original_compile(typingctx, targetctx, func, args, return_type, jit_flags, locals=locals,
                                library=library)

    def host_features(self):
        return self._get_host_cpu_features() if self._cpu_name == "host" else ""

    compiler.compile_extra = compile_extra
    if original_features is not None and hasattr(codegen.CPUCodegen, "_get_host_cpu_features"):
        codegen.AOTCPUCodegen._customize_tm_features = host_features
    try:
        yield
    finally:
        compiler.compile_extra = original_compile
        if original_features is not None:
            codegen.AOTCPUCodegen._customize_tm_features = original_features


def build(dest: Path | None = None, exercised: bool = False) -> Path:
    """Compile the kernels module for this machine; returns its path.

    Parameters
    ----------
    dest : Path, optional
        Folder to write to; default the first of :func:`kernels.module_paths`
        whose folder can be written.
    exercised : bool
        True when this process has already run :func:`exercise` through the
        JIT (the venv step's warm-up), so the dispatchers hold the signatures.

    Raises
    ------
    RuntimeError
        With one line saying why (no C compiler, no pycc, no folder to write).
    """
    try:
        from numba.pycc import CC
    except ImportError as exc:  # a numba without pycc
        raise RuntimeError(f"numba's ahead-of-time compiler is not available ({exc})") from None
    if not exercised:
        with kernels.forced_jit():  # the signatures are the JIT dispatchers'
            exercise()
    signatures = _signatures()
    target = _destination(dest)
    stem = target.name.split(".")[0]
    with tempfile.TemporaryDirectory(prefix="crane_kernels_") as tmp:
        try:
            with _as_the_jit_compiles():
                # CC() itself refuses when no C compiler works (a RuntimeError of several lines)
                cc = CC(stem, source_module=kernels.__name__)
                cc.output_dir = tmp
                cc.target_cpu = "host"
                for name, export, sig in signatures:
                    cc.export(export, sig)(kernels.jit_function(name).py_func)
                cc.compile()
        except Exception as exc:  # distutils/setuptools errors: no compiler, no headers, failed link
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            raise RuntimeError(f"compiling the kernels module failed ({type(exc).__name__}: {first})") from None
        built = Path(tmp) / cc.output_file
        import numba

        manifest = {
            "fingerprint": kernels.fingerprint(), "format": kernels.FORMAT, "numba": numba.__version__,
            "sha256": hashlib.sha256(built.read_bytes()).hexdigest(),
            "exports": [{"kernel": name, "export": export, "key": [kernels.encode_key(numba_type_key(a)) for a in sig.args],
                         "signature": str(sig)}
                        for name, export, sig in signatures],
        }
        target.parent.mkdir(parents=True, exist_ok=True)
        manifest_part = target.with_name(f".{stem}.json.{os.getpid()}.part")
        manifest_part.write_text(json.dumps(manifest, indent=1))
        os.replace(manifest_part, target.with_name(stem + ".json"))
        module_part = target.with_name(f".{target.name}.{os.getpid()}.part")
        shutil.copyfile(built, module_part)
        os.chmod(module_part, 0o755)
        os.replace(module_part, target)
    _remove_other_builds(target)
    return target


def _remove_other_builds(target: Path):
    """Delete the package's modules of other fingerprints (stale: they were built from other sources).
    Only beside the package: a per-user cache may serve other checkouts."""
    if target.parent != kernels.module_paths()[0].parent:
        return
    for old in target.parent.glob(f"{kernels.STEM}*"):
        if old.name.split(".")[0] != target.name.split(".")[0]:
            try:
                old.unlink()
            except OSError:
                pass


def _destination(dest):
    if dest is not None:
        return Path(dest) / kernels.module_paths()[0].name
    for path in kernels.module_paths():
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            probe = path.parent / f".probe.{os.getpid()}"
            probe.write_bytes(b"")
            probe.unlink()
            return path
        except OSError:
            continue
    raise RuntimeError("no folder to write the kernels module to (the package's __pycache__ and the "
                       "per-user cache are read-only; CRANE_TWIN_CACHE_DIR names another)")
