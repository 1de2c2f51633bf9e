"""Stop signals, and ending every process a command started.

SIGINT (Ctrl-C), SIGTERM (``timeout``, batch schedulers, systemd) and SIGHUP
(a closed terminal) stop a command the same way: the first one raises
:class:`Stopped` (a ``KeyboardInterrupt``, so every ``except
KeyboardInterrupt`` clean-up path runs) in the main thread; later ones are
noted and ignored so that they cannot cut the clean-up short. The command
keeps what it finished, says so in one line, and exits ``128 + signal``
(130 SIGINT, 143 SIGTERM, 129 SIGHUP), as a shell reports a process the
signal killed.

What a command started must not outlive it: worker pools, the forkserver
that forks them, multiprocessing's resource tracker, ``crane-twin run``
children and their nodes (DDS participants). :func:`end_started_processes`
ends every descendant of this process that did not exist when the command
began (:func:`begin`): SIGTERM, a grace period, SIGKILL. Descendants are
found in ``/proc`` (Linux; elsewhere only the multiprocessing helpers are
stopped), and this process is made a child subreaper, so a grandchild whose
parent died first is re-parented here instead of to init and is still found.
"""
from __future__ import annotations

import contextlib
import ctypes
import multiprocessing.forkserver
import multiprocessing.resource_tracker
import os
import signal
import time
from pathlib import Path

__all__ = [
    "STOP_SIGNALS",
    "StopSignals",
    "Stopped",
    "begin",
    "die_with_parent",
    "end_started_processes",
    "exit_code",
    "first_signal",
    "mark_reported",
    "signal_label",
]

#: The signals that stop a command.
STOP_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM, signal.SIGHUP})
#: Wall time [s] the processes get between SIGTERM and SIGKILL: a ``crane-twin run`` child
#: itself gives its nodes 10 s to close their files.
GRACE_S = 15.0

_PR_SET_PDEATHSIG = 1
_PR_SET_CHILD_SUBREAPER = 36
_present_at_start: frozenset = frozenset()
_received: list = []  # every stop signal this process took, in order


def first_signal():
    """The first stop signal this process took (a :class:`StopSignals` handler), or None."""
    return _received[0] if _received else None


class Stopped(KeyboardInterrupt):
    """A stop signal arrived; ``signum`` says which."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


def signal_label(error) -> str:
    """The signal's name of a stop (SIGINT for a plain ``KeyboardInterrupt``)."""
    return signal.Signals(getattr(error, "signum", signal.SIGINT)).name


def exit_code(error) -> int:
    """``128 + signal`` of a stop: 130 for SIGINT (a plain ``KeyboardInterrupt``), 143 for SIGTERM."""
    return 128 + int(getattr(error, "signum", signal.SIGINT))


def mark_reported(error) -> None:
    """Note on the exception that the command printed its own line on what it kept."""
    with contextlib.suppress(AttributeError, TypeError):
        error.reported = True


class StopSignals:
    """SIGINT, SIGTERM and SIGHUP raise :class:`Stopped` once; later ones are noted and ignored.

    Installed over whatever disposition the process inherited (a shell
    running ``crane-twin run &`` from a script starts it with SIGINT
    ignored, and it must still stop on SIGINT). A context manager: the
    previous handlers come back at its end (``crane_twin.cli.main`` may be
    called in-process, e.g. by tests). ``stopping`` may be set by the
    command itself when it begins its own stop.
    """

    def __init__(self):
        self.stopping = False
        self.received = []
        self._previous = {}

    def __enter__(self):
        for sig in STOP_SIGNALS:
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)

    def _handle(self, signum, frame):
        self.received.append(signal.Signals(signum).name)
        _received.append(int(signum))
        if not self.stopping:
            self.stopping = True
            raise Stopped(signum)


def _prctl(option: int, value: int) -> None:
    with contextlib.suppress(OSError, AttributeError):  # not Linux: no such guarantee
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(option, value)


def die_with_parent() -> None:
    """``preexec_fn`` of a child: SIGTERM when its parent dies (Linux ``PR_SET_PDEATHSIG``),
    and the stop signals unblocked (a parent may block them while spawning)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    _prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def _children_map():
    """ppid -> [pid] of every process in /proc (empty where there is no /proc)."""
    children = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        fields = text[text.rindex(")") + 2:].split()
        if fields[0] != "Z":  # a zombie has ended; its parent reaps it
            children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    return children


def descendants(pid: int | None = None) -> set:
    """The live descendants of ``pid`` (default: this process)."""
    children = _children_map()
    found, todo = set(), [os.getpid() if pid is None else pid]
    while todo:
        for child in children.get(todo.pop(), ()):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def begin() -> None:
    """Mark the start of a command: the descendants alive now are not its own (an in-process
    caller's), and this process becomes a child subreaper."""
    global _present_at_start
    _present_at_start = frozenset(descendants())
    _received.clear()  # an earlier command's, in this process
    _prctl(_PR_SET_CHILD_SUBREAPER, 1)


def _reap(pids) -> None:
    for pid in pids:
        with contextlib.suppress(ChildProcessError, OSError):
            os.waitpid(pid, os.WNOHANG)


def _multiprocessing_helpers() -> dict:
    """pid -> object of multiprocessing's forkserver and resource tracker, where running."""
    helpers = {}
    for helper, attribute in ((getattr(multiprocessing.forkserver, "_forkserver", None), "_forkserver_pid"),
                              (getattr(multiprocessing.resource_tracker, "_resource_tracker", None), "_pid")):
        pid = getattr(helper, attribute, None)
        if pid is not None:
            helpers[pid] = helper
    return helpers


def end_started_processes(grace_s: float = GRACE_S) -> int:
    """End every descendant started since :func:`begin`: SIGTERM, up to ``grace_s``, SIGKILL.

    multiprocessing's forkserver and resource tracker exit once the pipes to
    them close (the tracker ignores SIGTERM), and the workers hold those
    pipes too: so the workers first, then the helpers' own ``_stop`` (the
    method multiprocessing uses at exit; it closes the pipe, reaps the
    process and lets the next use start a new one).

    Returns
    -------
    int
        How many processes had to be ended.
    """
    helpers = _multiprocessing_helpers()
    signalled = set()
    deadline = time.monotonic() + grace_s
    killing = False
    while True:
        alive = descendants() - _present_at_start
        _reap(signalled - alive - set(helpers))
        if alive <= set(helpers):
            for helper in helpers.values():
                with contextlib.suppress(OSError, ChildProcessError):
                    helper._stop()
            return len(signalled | alive)
        for pid in (alive if killing else alive - signalled):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL if killing else signal.SIGTERM)
        signalled |= alive
        if time.monotonic() > deadline:
            if killing:  # unkillable (uninterruptible sleep): nothing more can be done
                return len(signalled)
            killing, deadline = True, time.monotonic() + 2.0
        time.sleep(0.05)
