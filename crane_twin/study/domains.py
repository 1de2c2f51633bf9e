"""Lease a ROS domain ID that no other crane-twin run on this host holds.

Each concurrent ``crane-twin run`` of a study gets its own ``ROS_DOMAIN_ID``
so that parallel runs never see each other's topics. Leases are advisory
``flock`` locks on files in the temp directory: they work across the
worker processes of a local pool or of Dask workers on one host, and are
released by the kernel if the holder dies. Processes that do not lease
(another program using ROS 2) are not seen; choose ``--domain-base`` away
from them.
"""
import contextlib
import fcntl
import os
import tempfile
from pathlib import Path

from crane_twin.errors import ConfigError

# Linux allows domain IDs 0..101 (ports above would collide with the
# ephemeral range); 0 is the ROS default, kept for other programs.
DOMAIN_MIN = 1
DOMAIN_MAX = 101


def default_base():
    """The first domain to try: the caller's ``ROS_DOMAIN_ID`` + 1, else 30."""
    try:
        return int(os.environ["ROS_DOMAIN_ID"]) + 1
    except (KeyError, ValueError):
        return 30


@contextlib.contextmanager
def lease_domain(base=None, lock_dir=None):
    """Hold a free domain ID for the duration of a ``with`` block.

    Parameters
    ----------
    base : int or None
        First ID tried; the search wraps around within 1..101.
    lock_dir : path-like or None
        Where the lock files live (default: the temp directory).

    Yields
    ------
    int
        The leased ``ROS_DOMAIN_ID``.
    """
    base = default_base() if base is None else int(base)
    if not DOMAIN_MIN <= base <= DOMAIN_MAX:
        raise ConfigError(f"--domain-base {base} out of range; allowed {DOMAIN_MIN}..{DOMAIN_MAX}")
    span = DOMAIN_MAX - DOMAIN_MIN + 1
    for k in range(span):
        domain = DOMAIN_MIN + (base - DOMAIN_MIN + k) % span
        handle = open(_lock_file(lock_dir, domain), "a")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        try:
            yield domain
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    raise ConfigError(f"no free ROS domain ID in {DOMAIN_MIN}..{DOMAIN_MAX}: every one is leased")


def _lock_file(lock_dir, domain):
    return Path(lock_dir or tempfile.gettempdir()) / f"crane_twin_domain_{domain}.lock"


@contextlib.contextmanager
def share_domain(domain, lock_dir=None):
    """Mark ``domain`` as in use (a shared lock) for a ``with`` block, so that :func:`lease_domain` skips it.

    For a run on a domain chosen by hand: several such runs may share it
    (that is what the domain guard is for), but no run leases it beside
    them and takes it for its own. Yields True if the mark is held; False
    if the domain is leased already (the caller, e.g. a study, leased it
    for this very run) or the lock file cannot be opened.
    """
    try:
        handle = open(_lock_file(lock_dir, domain), "a")
    except OSError:
        yield False
        return
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
    finally:
        handle.close()
