"""The model's compiled kernels: machine code built ahead of time, numba's JIT otherwise.

Every numba kernel a run calls is reached through this module
(``kernels.advance_block(...)``, ``kernels.sos_decimate(...)``, ...). Their
source of truth is the ``@njit`` code in :data:`SOURCES`; how they are run:

- **ahead of time** (the default once ``python -m crane_twin.model.precompile``
  has run, as the Makefile's venv step does): the same functions, compiled
  by numba's AOT compiler (:mod:`crane_twin.model.aot`) into one extension
  module for the signatures a run uses. Loading it takes about a millisecond
  and imports no numba, where numba's import and cache load cost ~0.8 s of
  every fresh process (``benchmarks/bench_startup.py``). Its results are bit
  for bit those of the JIT (test/test_model_kernels.py).
- **JIT**: numba compiles on first use and caches on disk. Used when no
  module matches (a new checkout, an edited kernel, another CPU or numpy, a
  machine without a C compiler), for an argument layout the module was not
  built for, and always when ``CRANE_TWIN_KERNELS=jit``.

A module is only used if its bytes are those its manifest names (SHA-256)
and its name carries the fingerprint of this very build (:func:`fingerprint`:
the kernels' sources and the build's, ``aot.py``; numpy's, numba's and
llvmlite's versions; the Python ABI; the CPU's identity), so an edited
kernel can never run stale machine code: the JIT takes over until the next
precompile. The manifest lists the exact numba type of every argument of
every exported signature, each export named by a hash of its kernel and
signature (so a manifest and a module of two builds can never pair one
signature's name with another's code). A call whose arguments match none
of them (dtype, number of dimensions, memory layout, writeability) goes to
the JIT instead, which is what keeps machine code built for C-ordered
arrays from reading a Fortran-ordered one.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib
import importlib.machinery
import importlib.util
import json
import os
import platform
import sys
from pathlib import Path

import numpy as np

__all__ = ["SOURCES", "backend", "identity", "fingerprint", "module_paths", "type_key", "array_key", "encode_key",
           "decode_key", "jit_function", "reset", "forced_jit", "jit_calls"]

#: Module -> the kernels Python calls (the other njit functions are compiled into these).
SOURCES = {
    "crane_twin.model._kernel": ("frames", "make_work", "dynamics", "evaluate_state", "advance_block", "energy",
                                 "_kinematics_and_bias"),
    "crane_twin.model._decimate_kernel": ("sos_decimate",),
    "crane_twin._setpoints_kernel": ("evaluate_knots",),
}
#: Bump when the module's layout or manifest changes meaning.
FORMAT = 2
#: The extension module's name stem; the fingerprint follows it.
STEM = "crane_kernels_"
_PACKAGE = Path(__file__).resolve().parents[1]
_OWNER = {name: module for module, names in SOURCES.items() for name in names}


def source_path(module: str) -> Path:
    """The source file of a kernel module (without importing it)."""
    return _PACKAGE.joinpath(*module.split(".")[1:]).with_suffix(".py")


def _cpu_identity(cpuinfo="/proc/cpuinfo") -> str:
    """The CPU's vendor, model and feature flags (Linux), else the machine name: machine code is built for this CPU.

    Only the first processor's block of /proc/cpuinfo, and only those lines: the file of a many-core
    machine is long, and lines such as "cpu MHz" change between reads."""
    try:
        with open(cpuinfo, "rb") as f:
            text = f.read(1 << 20).decode("ascii", "replace")
    except OSError:
        return platform.machine()
    first = text.strip().split("\n\n", 1)[0]
    lines = [ln.strip() for ln in first.splitlines() if ln.startswith(("model name", "flags", "vendor_id"))]
    return platform.machine() + "\n" + "\n".join(lines)


def _compiler_versions() -> bytes:
    """numba's and llvmlite's version files (read, not imported: that is what the module saves). A numba
    upgrade leaves the module working, but no longer the JIT's machine code bit for bit."""
    from crane_twin.model import diskcache

    return diskcache.version_stamp("numba") + b"\0" + diskcache.version_stamp("llvmlite")


@functools.lru_cache(maxsize=1)
def fingerprint() -> str:
    """What a compiled module must have been built from to be used here (16 hex digits)."""
    h = hashlib.sha256(f"crane_twin kernels {FORMAT}\0{np.__version__}\0{sys.implementation.cache_tag}\0".encode())
    h.update(_cpu_identity().encode())
    h.update(_compiler_versions())
    for module in (*SOURCES, "crane_twin.model.aot"):  # the kernels, and how they are built
        h.update(b"\0" + source_path(module).read_bytes())
    return h.hexdigest()[:16]


def module_paths() -> list[Path]:
    """Where a compiled module may be, first found wins: beside the sources (in ``__pycache__``, like numba's
    cache) and, when that folder cannot be written, the per-user cache (:func:`diskcache.cache_dir`)."""
    from crane_twin.model import diskcache

    name = STEM + fingerprint() + importlib.machinery.EXTENSION_SUFFIXES[0]
    paths = [Path(__file__).resolve().parent / "__pycache__" / name]
    folder = diskcache.cache_dir()
    if folder is not None:
        paths.append(folder / "kernels" / name)
    return paths


#: numpy's flag bits (``ndarray.flags.num``) that an array's numba type depends on.
C_CONTIGUOUS, F_CONTIGUOUS, ALIGNED, WRITEABLE = 0x1, 0x2, 0x100, 0x400
_ARRAY_FLAGS = C_CONTIGUOUS | F_CONTIGUOUS | ALIGNED | WRITEABLE
_LAYOUT_FLAGS = {"C": C_CONTIGUOUS, "F": F_CONTIGUOUS, "A": 0}


def type_key(value):
    """The numba type of ``value`` in the form the dispatch table is keyed by
    (:func:`crane_twin.model.aot.numba_type_key` gives it for a numba type).

    Arrays: ``(dtype, ndim, flags)``, the flags being numpy's contiguity, alignment and
    writeability bits with an array that is both C- and F-contiguous counted as C only, as
    numba's layout does (C before F, else A). Tuples element by element; Python and numpy
    scalars by numba's name. Anything else gets its class name, which no signature has, so the
    call goes to the JIT. Called for every argument of every call, so it reads ``flags.num``
    once rather than four flag attributes and a dtype string (3x faster: ~30 us instead of
    ~100 us for ``advance_block``'s 65 arrays).
    """
    kind = type(value)
    if kind is np.ndarray:
        flags = value.flags.num & _ARRAY_FLAGS
        if flags & (C_CONTIGUOUS | F_CONTIGUOUS) == C_CONTIGUOUS | F_CONTIGUOUS:
            flags ^= F_CONTIGUOUS
        return (value.dtype, value.ndim, flags)
    if kind is tuple:
        return tuple(map(type_key, value))
    if kind is float:
        return "float64"
    if kind is bool:
        return "bool"
    if kind is int:
        return "int64" if -(1 << 63) <= value < (1 << 63) else "int"
    if isinstance(value, np.generic):
        return value.dtype.name
    return kind.__name__


def array_key(dtype, ndim: int, layout: str, writeable: bool, aligned: bool) -> tuple:
    """:func:`type_key` of an array described by numba's terms (``layout`` "C", "F" or "A")."""
    return (np.dtype(dtype), int(ndim),
            _LAYOUT_FLAGS[layout] | (WRITEABLE if writeable else 0) | (ALIGNED if aligned else 0))


def encode_key(key):
    """A :func:`type_key` as JSON data: arrays as ``{"dtype", "ndim", "layout", "writeable", "aligned"}``."""
    if isinstance(key, tuple) and len(key) == 3 and isinstance(key[0], np.dtype):
        dtype, ndim, flags = key
        layout = "C" if flags & C_CONTIGUOUS else ("F" if flags & F_CONTIGUOUS else "A")
        return {"dtype": dtype.str, "ndim": ndim, "layout": layout, "writeable": bool(flags & WRITEABLE),
                "aligned": bool(flags & ALIGNED)}
    if isinstance(key, tuple):
        return [encode_key(k) for k in key]
    return key


def decode_key(data):
    """:func:`encode_key`'s JSON data back to a :func:`type_key` (ValueError if it is not one)."""
    if isinstance(data, dict):
        try:
            return array_key(data["dtype"], data["ndim"], data["layout"], data["writeable"], data["aligned"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"not an array type: {data!r:.80}") from exc
    if isinstance(data, list):
        return tuple(decode_key(v) for v in data)
    return data


def jit_function(name: str):
    """The numba dispatcher of kernel ``name`` (imports numba; compiles or loads its cache on first call)."""
    return getattr(importlib.import_module(_OWNER[name]), name)


def _tables(module, manifest) -> dict:
    """Kernel -> {argument type key: compiled function} from a manifest (ValueError if it does not fit)."""
    if not isinstance(manifest, dict) or not isinstance(manifest.get("exports"), list):
        raise ValueError("manifest without an exports list")
    tables = {name: {} for name in _OWNER}
    for entry in manifest["exports"]:
        try:
            kernel, export, key = entry["kernel"], entry["export"], decode_key(entry["key"])
            function = getattr(module, export)
        except (KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"manifest entry {entry!r:.80} does not fit the module ({exc})") from None
        if kernel in tables:
            tables[kernel][key] = function
    return tables


@functools.lru_cache(maxsize=1)
def _compiled():
    """(module, manifest, tables) of the compiled kernels usable here, or None."""
    if os.environ.get("CRANE_TWIN_KERNELS", "").lower() == "jit":
        return None
    for path in module_paths():
        manifest_path = path.with_name(path.name.split(".")[0] + ".json")
        try:
            manifest = json.loads(manifest_path.read_text())
            if not isinstance(manifest, dict) or manifest.get("fingerprint") != fingerprint() or not path.is_file():
                continue
            # A truncated or damaged shared object can crash the loader itself (SIGBUS), so the bytes are
            # checked against the manifest first (~2 ms for the 1 MB module).
            if hashlib.sha256(path.read_bytes()).hexdigest() != manifest.get("sha256"):
                continue
            spec = importlib.util.spec_from_file_location(path.name.split(".")[0], path)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            tables = _tables(module, manifest)
        except (OSError, ValueError, ImportError):  # unreadable, damaged, half written: the JIT runs instead
            continue
        return module, manifest, tables
    return None


class _Kernel:
    """One kernel: the compiled signature matching the arguments' types, else the JIT."""

    __slots__ = ("name", "_table", "_jit", "jit_calls")

    def __init__(self, name, table):
        self.name = name
        self._table = table
        self._jit = None
        self.jit_calls = 0  # calls whose argument types no compiled signature has

    def __call__(self, *args):
        fn = self._table.get(tuple(map(type_key, args)))
        if fn is None:
            if self._jit is None:
                self._jit = jit_function(self.name)
            self.jit_calls += 1
            fn = self._jit
        return fn(*args)

    def __repr__(self):
        return f"<crane_twin kernel {self.name}: {len(self._table)} compiled signature(s)>"


@functools.lru_cache(maxsize=None)
def _kernel(name):
    compiled = _compiled()
    if compiled is None:
        return jit_function(name)
    return _Kernel(name, compiled[2][name])


def reset():
    """Forget the loaded module and resolved kernels (after ``CRANE_TWIN_KERNELS`` or a build changed them)."""
    _compiled.cache_clear()
    _kernel.cache_clear()


@contextlib.contextmanager
def forced_jit():
    """Within the block every kernel runs through the JIT (as with ``CRANE_TWIN_KERNELS=jit``)."""
    saved = os.environ.get("CRANE_TWIN_KERNELS")
    os.environ["CRANE_TWIN_KERNELS"] = "jit"
    reset()
    try:
        yield
    finally:
        if saved is None:
            del os.environ["CRANE_TWIN_KERNELS"]
        else:
            os.environ["CRANE_TWIN_KERNELS"] = saved
        reset()


def jit_calls() -> dict:
    """Kernel -> calls that went to the JIT although the compiled module is loaded (argument types it lacks)."""
    return {name: k.jit_calls for name in _OWNER if isinstance(k := _kernel(name), _Kernel) and k.jit_calls}


def backend() -> str:
    """``"aot"`` when the compiled module is used, else ``"jit"``."""
    return "jit" if _compiled() is None else "aot"


def identity() -> str:
    """What the kernels' machine code comes from, for cache keys of their results: the backend and
    :func:`fingerprint` (the kernels' sources, numpy's, numba's and llvmlite's versions, the CPU)."""
    return f"{backend()} {fingerprint()}"


def __getattr__(name):
    if name not in _OWNER:
        raise AttributeError(f"module 'crane_twin.model.kernels' has no kernel {name!r} "
                             f"(kernels: {', '.join(sorted(_OWNER))})")
    return _kernel(name)
