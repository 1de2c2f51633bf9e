"""Output folders that appear whole or not at all.

A command that writes a folder of results (``run``, ``simulate``,
``analyze``, ``study``, ``sweep``) writes into a fresh staging folder beside
its target and moves it into place only when everything in it is complete.
A command that fails or is interrupted therefore never destroys what the
user had before it started, and never leaves a mix of old and new files:
the target holds either the old results or the new ones.

The swap is two renames on one file system (target -> backup, staging ->
target) followed by removing the backup; between the two renames the target
is briefly absent, never half-written. A backup left by a crash in that
instant is named ``.<name>.old-<pid>`` beside the target.
"""
import contextlib
import os
import shutil
from pathlib import Path

from crane_twin.errors import CraneTwinError

__all__ = ["OutputError", "check_inputs_outside", "check_target", "output_errors", "staged_directory",
           "new_staging", "replace_directory"]

STAGING_PREFIX = ".staging-"


class OutputError(CraneTwinError):
    """An output folder cannot be written as asked."""


def _writable_parent(target: Path) -> Path:
    parent = target.parent
    blocking = next((p for p in (parent, *parent.parents) if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise OutputError(f"--out {target}: {blocking} is a file, not a folder")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"cannot create {parent}: {error.strerror}") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write into {parent}: permission denied (the new output is staged beside "
                          f"{target.name} and moved into place, so its parent folder must be writable)")
    return parent


def check_target(target, overwrite: bool = True) -> Path:
    """Check that ``target`` can be replaced by a new output folder.

    Parameters
    ----------
    target : path-like
        The folder the command's results go to.
    overwrite : bool
        Whether an existing non-empty folder may be replaced.

    Returns
    -------
    Path
        ``target`` as a resolved path.

    Raises
    ------
    OutputError
        ``target`` is a file, a read-only folder, or a non-empty folder with
        ``overwrite`` false, or its parent cannot be written.
    """
    target = Path(target).expanduser().absolute()
    if target.exists() and not target.is_dir():
        raise OutputError(f"--out {target} is a file, not a folder")
    if target.is_dir() and not os.access(target, os.W_OK | os.X_OK):
        # Replacing it would still work (the swap renames it in its parent),
        # but a folder made read-only is one its owner meant to keep.
        raise OutputError(f"--out {target} is read-only; make it writable to replace it, or give another folder")
    if not overwrite and target.is_dir() and any(target.iterdir()):
        raise OutputError(f"--out {target} is not empty; give --overwrite to replace it, or another folder")
    _writable_parent(target)
    return target


@contextlib.contextmanager
def staged_directory(target, overwrite: bool = True):
    """Yield a fresh folder beside ``target``; move it into place on success.

    On a normal exit of the ``with`` block the staging folder replaces
    ``target`` (an existing ``target`` is removed only after the new one
    is complete). On an exception, including ``KeyboardInterrupt``, the
    staging folder is removed and ``target`` is left exactly as it was.

    Parameters
    ----------
    target : path-like
        The folder the results belong in.
    overwrite : bool
        Whether an existing non-empty ``target`` may be replaced; checked
        before anything is written.

    Yields
    ------
    Path
        The staging folder to write into (empty, on the same file system).
    """
    target = check_target(target, overwrite)
    staging = new_staging(target)
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    replace_directory(staging, target)


def new_staging(target: Path) -> Path:
    """A fresh, empty staging folder beside ``target`` (same file system), named for this process.

    Parameters
    ----------
    target : Path
        The checked target (:func:`check_target`).
    """
    staging = target.parent / f"{STAGING_PREFIX}{target.name}-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)  # a stale one of a dead process with our pid
    try:
        staging.mkdir()
    except OSError as error:  # read-only or immutable parent (os.access says yes to root)
        raise OutputError(f"cannot write into {target.parent}: {error.strerror} (the new output is staged "
                          f"beside {target.name} and moved into place)") from None
    return staging


def replace_directory(new: Path, target: Path) -> None:
    """Move the complete folder ``new`` to ``target``, replacing what is there.

    Parameters
    ----------
    new, target : Path
        Folders on the same file system; ``new`` is consumed.
    """
    backup = target.parent / f".{target.name}.old-{os.getpid()}"
    had_old = target.exists()
    try:
        if had_old:
            os.replace(target, backup)
        os.replace(new, target)
    except OSError as error:
        if had_old and backup.exists() and not target.exists():
            os.replace(backup, target)  # put the old results back
        shutil.rmtree(new, ignore_errors=True)
        raise OutputError(f"cannot move the new results into {target}: {error.strerror}; "
                          f"what was there is unchanged") from None
    if had_old:
        shutil.rmtree(backup, ignore_errors=True)


@contextlib.contextmanager
def output_errors(target):
    """Turn an ``OSError`` while writing results for ``target`` into an :class:`OutputError`.

    Used inside :func:`staged_directory` at the CLI boundary: a full disk or
    a file that cannot be created ends in one line naming ``target`` and the
    reason, and (staged) leaves ``target`` as it was. Only ``OSError`` is
    converted; anything else keeps its traceback.
    """
    try:
        yield
    except OSError as error:
        name = Path(error.filename).name if error.filename else ""
        raise OutputError(f"cannot write the results for {target}{f' ({name})' if name else ''}: "
                          f"{error.strerror or error}; {target} is unchanged") from None


def check_inputs_outside(target, inputs, what: str = "input") -> None:
    """Refuse input files that lie inside ``target``, which the new output replaces whole.

    Parameters
    ----------
    target : path-like
        The output folder.
    inputs : iterable of path-like or None
        The command's input files and folders (None entries are skipped).
    what : str
        What the inputs are, for the message.

    Raises
    ------
    OutputError
        An input is ``target`` or inside it.
    """
    root = Path(target).expanduser().resolve()
    for item in inputs:
        if item is None:
            continue
        path = Path(item).expanduser().resolve()
        if path == root or root in path.parents:
            raise OutputError(f"--out {target} holds the {what} {item}; the results replace --out as a "
                              f"whole, so give another folder")
