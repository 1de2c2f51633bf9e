"""A per-user cache of small computed arrays, so a fresh process skips their computation.

Used for what a ``crane-twin simulate`` process would otherwise compute (or
import a library for) before it integrates: the anti-alias filter designs
(scipy.signal costs ~1 s to import) and the static equilibrium (a Newton
solve that also loads two compiled kernels). Entries are ``.npy`` files
named by a SHA-256 of everything the value depends on, so a changed input
is a new entry, never a stale one, and the values come back bit for bit.

The folder is ``$CRANE_TWIN_CACHE_DIR``, else ``$XDG_CACHE_HOME/crane_twin``,
else ``~/.cache/crane_twin``; ``CRANE_TWIN_CACHE_DIR=off`` disables the
cache. A folder that cannot be written only costs the time saved.

Entries that do not depend on the parameters (the filter designs) are also
kept beside the package (``crane_twin/model/__pycache__/startup``, written
by ``python -m crane_twin.model.precompile``, :func:`seed_package`), read
when the per-user cache lacks them: a new user, or a fresh
``CRANE_TWIN_CACHE_DIR``, then starts as fast as a rerun.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
from pathlib import Path

import numpy as np

__all__ = ["cache_dir", "package_dir", "content_key", "version_stamp", "load", "store", "seed_package"]

#: Bump when the meaning of cached entries changes without their inputs changing.
CACHE_VERSION = 1


def cache_dir():
    """The cache folder (not created), or None when disabled."""
    env = os.environ.get("CRANE_TWIN_CACHE_DIR")
    if env:
        return None if env.lower() == "off" else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "crane_twin"


def package_dir():
    """The read-mostly folder beside the package (not created), or None when the cache is disabled."""
    if (os.environ.get("CRANE_TWIN_CACHE_DIR") or "").lower() == "off":
        return None
    return Path(__file__).resolve().parent / "__pycache__" / "startup"


def version_stamp(package: str) -> bytes:
    """The bytes of an installed package's version file (``version.py`` or ``_version.py``), found
    without importing the package: what a cache key needs of its version, where
    ``importlib.metadata.version`` costs ~40 ms of a fresh process."""
    try:
        folder = Path(importlib.util.find_spec(package).origin).parent
    except (ImportError, AttributeError, TypeError, ValueError):
        return f"{package}: not installed".encode()
    for name in ("version.py", "_version.py"):
        try:
            return (folder / name).read_bytes()
        except OSError:
            continue
    return f"{package}: no version file".encode()


def content_key(kind, *parts):
    """A file-name-safe key of ``kind`` and the bytes/str/repr of ``parts``."""
    h = hashlib.sha256(f"{kind}/{CACHE_VERSION}".encode())
    for part in parts:
        if isinstance(part, np.ndarray):
            data = np.ascontiguousarray(part)
            h.update(f"{data.dtype.str}{data.shape}".encode())
            h.update(data.tobytes())
        elif isinstance(part, bytes):
            h.update(part)
        else:
            h.update(repr(part).encode())
        h.update(b"\0")
    return f"{kind}-{h.hexdigest()[:32]}"


def load(key):
    """The array stored under ``key``, or None (absent, disabled or unreadable): the per-user
    cache first, then the folder beside the package."""
    for folder in (cache_dir(), package_dir()):
        if folder is None:
            continue
        try:
            return np.load(folder / f"{key}.npy", allow_pickle=False)
        except (OSError, ValueError):
            continue
    return None


def store(key, array, folder=None):
    """Store ``array`` under ``key`` (atomically; errors are ignored: the cache is only a shortcut).

    ``folder``: default the per-user cache; :func:`package_dir` for entries beside the package."""
    folder = cache_dir() if folder is None else folder
    if folder is None:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f"{key}.{os.getpid()}.tmp.npy"
        np.save(tmp, np.asarray(array), allow_pickle=False)
        os.replace(tmp, folder / f"{key}.npy")
    except OSError:
        pass


def seed_package(entries) -> int:
    """Store ``{key: array}`` beside the package (the venv step's job); returns how many were written."""
    folder = package_dir()
    if folder is None:
        return 0
    for key, array in entries.items():
        store(key, array, folder)
    return sum((folder / f"{key}.npy").is_file() for key in entries)
