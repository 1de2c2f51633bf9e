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

Whose files: a command replaces only what it wrote itself. Each staged
output carries a manifest, :data:`MANIFEST` (the command and every file it
wrote); an output folder written before manifests existed, and the folders
``sweep``/``optimize`` fill in place, are recognised by the names in
:data:`OWN_NAMES`. A ``--out`` holding anything else (a user's notes, another
command's report, ``--out .`` from a working folder) is refused
(:func:`check_target` with ``command``) unless ``--overwrite`` is given;
then the command's files are moved in one by one beside the others
(:func:`commit_directory`), its earlier files replaced and nothing else
touched. The same one-by-one move is used when ``--out`` is (or holds) the
working folder, whose own rename would leave the shell in a deleted folder.
"""
import contextlib
import fnmatch
import json
import os
import shutil
from pathlib import Path

from crane_twin.errors import CraneTwinError

__all__ = ["OutputError", "atomic_file", "atomic_write_text", "MANIFEST", "OWN_NAMES",
           "check_inputs_outside", "check_target", "commit_directory", "foreign_files", "manifest_name",
           "own_files", "output_errors", "partial_folder", "staged_directory", "new_staging",
           "replace_directory"]

STAGING_PREFIX = ".staging-"
#: The manifest a staged output carries (``{command}`` its command): ``{"command": ..., "files":
#: [relative paths]}``; one per command, so two commands' outputs can share a folder.
MANIFEST = ".crane-twin-{command}.json"
#: Per command, the top-level names (fnmatch patterns; a folder covers what is in it) of
#: its outputs: how a folder without a manifest (written before manifests, or filled
#: in place by sweep/optimize) is recognised as the command's own. A new command with
#: ``--out`` adds its row.
OWN_NAMES = {
    "simulate": ("summary.json", "timeseries.npz", "report.json"),
    "run": ("run.mcap", "metadata.yaml", "report.json", "logs"),
    "analyze": ("report.json", "report.md", "report.html", "time_*.png", "spectrum_*.png", "weightings.png",
                "indices.png", "pose.png", "summary.md", "fatigue.json", "fatigue.md", "fatigue.html",
                "loads_*.png"),
    "fatigue": ("fatigue.json", "fatigue.md", "fatigue.html", "spectrum_*.png", "loads_*.png"),
    "study": ("study.md", "study.json", "study.html", "fig11.png", "D[12]-F[0-9]-d[0-9]*-[FE]",
              "D[12]-F[0-9]-d[0-9]*-[FE].partial", ".D[12]-F[0-9]-d[0-9]*-[FE].run.log"),
    "sweep": ("results.json", "results.csv", "sweep.md", "sweep.html", "plots", ".results.*.tmp-*",
              ".sweep.*.tmp-*"),
    "optimize": ("results.json", "results.csv", "best.yaml", "history.csv", "convergence.png", "optimize.md",
                 "optimize.json", "plots", ".*.tmp-*"),
}


class OutputError(CraneTwinError):
    """An output folder cannot be written as asked."""


@contextlib.contextmanager
def atomic_file(path, error=OutputError):
    """Write ``path`` whole or not at all: yields a temporary path beside it to write, then
    fsyncs it and renames it over ``path`` (a reader never sees half a file; a crash leaves
    the old file or the new one, never a mix).

    Parameters
    ----------
    path : path-like
        The file to replace.
    error : type
        The :class:`CraneTwinError` raised, naming ``path``, when the folder cannot be written.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}{path.suffix}")
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise error(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_write_text(path, text: str, error=OutputError) -> None:
    """Replace ``path`` by a file holding ``text`` (UTF-8) through :func:`atomic_file`."""
    with atomic_file(path, error) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)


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


def _owners(command):
    """The commands whose outputs ``command`` takes as its own (sweep and optimize share a store)."""
    return ("sweep", "optimize") if command in ("sweep", "optimize") else (command,)


def manifest_name(command: str) -> str:
    """The manifest file of ``command``'s output: ``.crane-twin-<command>.json``."""
    return MANIFEST.format(command=command)


def _manifests(target: Path) -> dict:
    """command -> the files its manifest in ``target`` lists (the manifest included)."""
    listed = {}
    for path in target.glob(MANIFEST.format(command="*")):
        try:
            content = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(content, dict) and isinstance(content.get("files"), list) and \
                path.name == manifest_name(str(content.get("command"))):
            listed[content["command"]] = {str(f) for f in content["files"]} | {path.name}
    return listed


def _files_under(path: Path, root: Path):
    """Relative POSIX paths of the files (and empty folders) at or below ``path``."""
    if path.is_symlink() or not path.is_dir():
        return [path.relative_to(root).as_posix()]
    inside = list(path.iterdir())
    if not inside:
        return [path.relative_to(root).as_posix() + "/"]
    return [f for child in inside for f in _files_under(child, root)]


def _split(target: Path, command: str):
    """(own, foreign) relative paths under ``target`` for ``command``.

    A top-level entry that can hold nothing of ``command``'s is foreign as a
    whole without being walked (``--out ~`` is refused at once).
    """
    listed = _manifests(target)
    mine = [listed[owner] for owner in _owners(command) if owner in listed]
    if mine:
        names = set().union(*mine)
        def owned(f): return f in names
        tops = {f.split("/")[0] for f in names}
    else:
        others = set().union(*listed.values())
        patterns = [pattern for owner in _owners(command) for pattern in OWN_NAMES.get(owner, ())]
        def owned(f): return f not in others and any(fnmatch.fnmatchcase(f.split("/")[0], p) for p in patterns)
        tops = None
    own, foreign = [], []
    for entry in sorted(target.iterdir()):
        if tops is not None and entry.name not in tops or \
                tops is None and not any(fnmatch.fnmatchcase(entry.name, p) for p in patterns):
            foreign.append(entry.name + ("/" if entry.is_dir() and not entry.is_symlink() else ""))
            continue
        for f in _files_under(entry, target):
            (own if owned(f) else foreign).append(f)
    return own, foreign


def own_files(target, command: str) -> set:
    """The files under ``target`` (relative POSIX paths) that ``command`` wrote there earlier.

    The files its manifest lists if there is one (of ``command`` or a command
    sharing its outputs), else those of a top-level name matching
    :data:`OWN_NAMES` (and everything below it) that no other command's
    manifest lists.
    """
    target = Path(target)
    return set(_split(target, command)[0]) if target.is_dir() else set()


def foreign_files(target, command: str) -> list:
    """The files and empty folders (``name/``) under ``target`` that ``command`` did not write, sorted;
    a top-level folder that holds nothing of ``command``'s is named once, as a whole."""
    target = Path(target)
    return sorted(_split(target, command)[1]) if target.is_dir() else []


def _holds_cwd(target: Path) -> bool:
    try:
        cwd = Path.cwd().resolve()
    except OSError:  # the working folder was deleted
        return False
    resolved = target.resolve()
    return cwd == resolved or resolved in cwd.parents


def check_target(target, command: str | None = None, overwrite: bool = False) -> Path:
    """Check that ``target`` can take a new output folder of ``command``.

    Parameters
    ----------
    target : path-like
        The folder the command's results go to.
    command : str, optional
        The command (a key of :data:`OWN_NAMES`); given, a ``target``
        holding files ``command`` did not write is refused unless
        ``overwrite``. None: only writability is checked (a folder of the
        command's own making, such as a sweep's ``plots``).
    overwrite : bool
        ``--overwrite``: write beside files of others (replacing only the
        command's own).

    Returns
    -------
    Path
        ``target`` as a resolved path.

    Raises
    ------
    OutputError
        ``target`` is a file, a read-only folder, or holds files ``command``
        did not write and ``overwrite`` is false, or its parent cannot be written.
    """
    target = Path(target).expanduser().absolute()
    if target.exists() and not target.is_dir():
        raise OutputError(f"--out {target} is a file, not a folder")
    if target.is_dir() and not os.access(target, os.W_OK | os.X_OK):
        # Replacing it would still work (the swap renames it in its parent),
        # but a folder made read-only is one its owner meant to keep.
        raise OutputError(f"--out {target} is read-only; make it writable to replace it, or give another folder")
    if command is not None and not overwrite:
        others = foreign_files(target, command)
        if others:
            shown = ", ".join(others[:3]) + (f" and {len(others) - 3} more" if len(others) > 3 else "")
            raise OutputError(f"--out {target} holds files that crane-twin {command} did not write ({shown}); "
                              f"give a new or empty folder, or --overwrite to write {command}'s files beside them "
                              f"(only its own earlier files are replaced)")
    _writable_parent(target)
    return target


@contextlib.contextmanager
def staged_directory(target, command: str | None = None, overwrite: bool = False):
    """Yield a fresh folder beside ``target``; move it into place on success.

    On a normal exit of the ``with`` block the staging folder replaces
    ``target`` (an existing ``target`` is removed only after the new one
    is complete). On an exception, including ``KeyboardInterrupt``, the
    staging folder is removed and ``target`` is left exactly as it was.

    Parameters
    ----------
    target : path-like
        The folder the results belong in.
    command, overwrite
        As :func:`check_target`, checked before anything is written; with
        ``command`` the output gets its manifest and is moved in by
        :func:`commit_directory`.

    Yields
    ------
    Path
        The staging folder to write into (empty, on the same file system).
    """
    target = check_target(target, command, overwrite)
    staging = new_staging(target)
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    if command is None:
        replace_directory(staging, target)
    else:
        commit_directory(staging, target, command)


def partial_folder(target: Path) -> Path:
    """Where a failed or interrupted command leaves what it wrote: ``target`` itself if it is
    absent or empty (nothing to lose), else ``<target>.partial`` beside it."""
    if not target.exists() or not any(target.iterdir()):
        return target
    return target.with_name(target.name + ".partial")


def commit_directory(new: Path, target: Path, command: str) -> None:
    """Move the complete output ``new`` of ``command`` to ``target``, with its manifest.

    ``target`` absent or holding only ``command``'s earlier output: replaced
    whole (:func:`replace_directory`). Holding files of others (allowed by
    ``--overwrite``) or being the working folder: ``command``'s earlier files
    are moved aside, the new ones moved in one by one, everything else is
    left where it is; a failure puts the earlier files back.

    Parameters
    ----------
    new, target : Path
        Folders on the same file system; ``new`` is consumed.
    command : str
        The command that wrote ``new`` (a key of :data:`OWN_NAMES`).
    """
    files = sorted(p.relative_to(new).as_posix() for p in new.rglob("*") if p.is_file() or p.is_symlink())
    (new / manifest_name(command)).write_text(json.dumps({"command": command, "files": files}, indent=1) + "\n")
    if not target.exists() or (not foreign_files(target, command) and not _holds_cwd(target)):
        replace_directory(new, target)
        return
    old = sorted(own_files(target, command))
    backup = target.parent / f".{target.name}.old-{os.getpid()}"
    moved, placed = [], []
    try:
        for name in old:
            (backup / name).parent.mkdir(parents=True, exist_ok=True)
            os.replace(target / name, backup / name)
            moved.append(name)
        for name in [*files, manifest_name(command)]:
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            os.replace(new / name, target / name)
            placed.append(name)
    except OSError as error:
        for name in placed:
            with contextlib.suppress(OSError):
                (target / name).unlink()
        for name in moved:
            with contextlib.suppress(OSError):
                os.replace(backup / name, target / name)
        shutil.rmtree(new, ignore_errors=True)
        shutil.rmtree(backup, ignore_errors=True)
        raise OutputError(f"cannot move the new results into {target}: {error.strerror}; "
                          f"what was there is unchanged") from None
    _remove_empty_folders(target, {str(Path(name).parent) for name in old})
    shutil.rmtree(backup, ignore_errors=True)
    shutil.rmtree(new, ignore_errors=True)


def _remove_empty_folders(root: Path, folders) -> None:
    """Remove the folders (relative to ``root``) left empty by moving the command's old files away."""
    for folder in sorted(folders, key=lambda f: -len(Path(f).parts)):
        path = root / folder
        while path != root and path.is_dir() and not any(path.iterdir()):
            path.rmdir()
            path = path.parent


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
