"""What a bag file on disk really is, checked and never assumed; finishing an unfinished one.

``crane-twin run`` says at its end what it leaves. A recorder that was
killed, or stopped by a signal while it was still starting, may leave an
MCAP without its summary and footer; the run's final message must then not
claim a closed bag. :func:`inspect_bag` reads the file (both magics, then
:func:`crane_twin.bag.open_bag`: footer, summary, every chunk) and
:func:`finish_bag` rewrites an unfinished file, in place, as a finished one
with everything readable (:func:`crane_twin.bag.recover_bag`), so that a
run leaves either no bag or a finished one.
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from crane_twin.errors import BagError

from .reader import open_bag
from .recover import recover_bag

__all__ = ["BagState", "inspect_bag", "finish_bag", "MCAP_MAGIC"]

#: MCAP's leading and trailing magic (format version 0).
MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class BagState:
    """One bag file as found on disk.

    Attributes
    ----------
    path : Path
    exists : bool
        A regular file is there.
    finished : bool
        Both magics, footer and summary present, and every chunk read without a warning.
    messages : int
        Messages readable.
    warnings : list of str
        The reader's warnings (what is damaged).
    recovered : bool
        :func:`finish_bag` rewrote it from an unfinished file.
    """

    path: Path
    exists: bool
    finished: bool = False
    messages: int = 0
    warnings: list = field(default_factory=list)
    recovered: bool = False

    def describe(self) -> str:
        """One phrase for the user, e.g. ``finished MCAP, 1234 messages (checked)``."""
        if not self.exists:
            return "no bag was written"
        count = f"{self.messages} message{'' if self.messages == 1 else 's'}"
        if self.finished:
            how = "rewritten from the recorder's unfinished file, " if self.recovered else ""
            return f"finished MCAP, {how}{count} (checked: footer, summary, every chunk)"
        lost = f"; {self.warnings[0]}" if self.warnings else ""
        return f"UNFINISHED MCAP, {count} readable{lost}"


def _has_magics(path: Path) -> bool:
    size = path.stat().st_size
    if size < 2 * len(MCAP_MAGIC):
        return False
    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
        f.seek(size - len(MCAP_MAGIC))
        return head == MCAP_MAGIC and f.read(len(MCAP_MAGIC)) == MCAP_MAGIC


def inspect_bag(path) -> BagState:
    """Check the ``.mcap`` file ``path`` as it is on disk (reads it whole; no side effect).

    Parameters
    ----------
    path : path-like

    Returns
    -------
    BagState
    """
    path = Path(path)
    if not path.is_file():
        return BagState(path, exists=False)
    magics = _has_magics(path)
    try:
        with open_bag(path) as reader:
            counts = reader.message_counts()
            complete = reader.complete
            warnings = list(reader.warnings)
    except BagError as error:
        return BagState(path, exists=True, warnings=[str(error)])
    return BagState(path, exists=True, finished=magics and complete and not warnings,
                    messages=sum(counts.values()), warnings=warnings)


def finish_bag(path) -> BagState:
    """Make ``path`` a finished bag if it is an unfinished one; its state after.

    A finished file is left alone. An unfinished one is rewritten with
    every readable message (and ``metadata.yaml`` beside it rewritten to
    match); one that holds nothing readable is removed, with its
    ``metadata.yaml``, so that no unfinished file stays behind.

    Parameters
    ----------
    path : path-like
        The ``.mcap`` file, in a bag directory of its own.

    Returns
    -------
    BagState
        Of the file now on disk (``recovered`` true if rewritten).
    """
    path = Path(path)
    state = inspect_bag(path)
    if not state.exists or state.finished:
        return state
    work = path.parent / f".{path.stem}.finishing"
    shutil.rmtree(work, ignore_errors=True)
    try:
        recover_bag(path, work / path.name)
        os.replace(work / path.name, path)
        os.replace(work / "metadata.yaml", path.parent / "metadata.yaml")
    except (BagError, OSError):
        path.unlink(missing_ok=True)
        (path.parent / "metadata.yaml").unlink(missing_ok=True)
        return BagState(path, exists=False)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    after = inspect_bag(path)
    after.recovered = True
    return after
