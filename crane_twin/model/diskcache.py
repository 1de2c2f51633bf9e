"""A per-user cache of small computed arrays, so a fresh process skips their computation.

Used for what a ``crane-twin simulate`` process would otherwise compute (or
import a library for) before it integrates: the static equilibrium (a Newton
solve of ~1500 evaluations) and the anti-alias filter designs the package
does not ship (scipy.signal costs ~1 s to import). Entries are ``.npy`` files
named by a SHA-256 of everything the value depends on, so a changed input
is a new entry, never a stale one, and the values come back bit for bit.

The folder is ``$CRANE_TWIN_CACHE_DIR``, else ``$XDG_CACHE_HOME/crane_twin``,
else ``~/.cache/crane_twin``; ``CRANE_TWIN_CACHE_DIR=off`` disables the
cache. A folder that cannot be written only costs the time saved.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
from pathlib import Path

import numpy as np

from crane_twin.outputs import OutputError, atomic_file

__all__ = ["cache_dir", "content_key", "version_stamp", "load", "store"]

#: Bump when the meaning of cached entries changes without their inputs changing.
CACHE_VERSION = 1


def cache_dir():
    """The cache folder (not created), or None when disabled."""
    env = os.environ.get("CRANE_TWIN_CACHE_DIR")
    if env:
        return None if env.lower() == "off" else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "crane_twin"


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
    """The array stored under ``key``, or None (absent, disabled or unreadable)."""
    folder = cache_dir()
    if folder is None:
        return None
    try:
        return np.load(folder / f"{key}.npy", allow_pickle=False)
    except (OSError, ValueError):
        return None


def store(key, array):
    """Store ``array`` under ``key`` in the per-user cache (atomically; errors are ignored: the cache
    is only a shortcut)."""
    folder = cache_dir()
    if folder is None:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with atomic_file(folder / f"{key}.npy") as tmp:  # tmp ends in .npy, so np.save keeps its name
            np.save(tmp, np.asarray(array), allow_pickle=False)
    except (OSError, OutputError):
        pass
