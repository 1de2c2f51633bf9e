"""Real-time scheduling of a process's threads (Linux ``SCHED_FIFO``), for the pacing thread and what it waits on.

A ``SCHED_FIFO`` thread is never preempted by an ordinary one, but it still
waits for whatever it shares a lock with. The simulator's pacing thread
shares two kinds: the GIL, with every Python thread of its process (the
executor's among them), and Fast DDS's locks, with the process's event and
receive threads (which take a writer's lock to answer an acknowledgement,
or a shared-memory port's lock to deliver). Beside a busy core such a
thread, at normal priority, was preempted while holding the lock, and the
pacing thread waited out the preemption: 4-10 ms for a block of ~1 ms of
CPU (docs/ros.md, "What the pacing thread waited for"). Raising those threads to
a priority just below the pacing thread's (priority inheritance by hand)
keeps them from being preempted by anything but the pacing thread.
"""
from __future__ import annotations

import os
from pathlib import Path

from crane_twin.errors import ConfigError

__all__ = ["HELPER_PRIORITY_GAP", "REAL_TIME_PRIORITY", "RECEIVE_PRIORITY_OPTION", "allowed_cpus",
           "check_cpu_affinity", "helper_priority", "pin_threads", "process_threads", "raise_threads", "set_fifo"]

_TASKS = Path("/proc/self/task")
#: SCHED_FIFO priority of the simulator's real-time pacing thread (ros2_control's
#: controller manager uses 50 likewise, and likewise only warns if refused).
REAL_TIME_PRIORITY = 50
#: The threads the pacing thread waits on run at SCHED_FIFO this much below it: above every
#: ordinary thread, so that the GIL or a Fast DDS lock it waits for is not held by a preempted
#: thread. They are the simulator process's other threads and the consumers' process's
#: shared-memory receive threads (which hold their port's lock while they take a message).
HELPER_PRIORITY_GAP = 5
#: The container's option (before ``--ros-args``) that puts its Fast DDS shared-memory receive
#: threads at a SCHED_FIFO priority (crane_twin.nodes.container); here so the CLI needs no rclpy.
RECEIVE_PRIORITY_OPTION = "--receive-priority"


def helper_priority(pacing_priority: int) -> int:
    """SCHED_FIFO priority of the threads the pacing thread (at ``pacing_priority``) waits on."""
    return max(1, pacing_priority - HELPER_PRIORITY_GAP)


def set_fifo(tid: int, priority: int) -> None:
    """``SCHED_FIFO`` at ``priority`` (1-99) for thread ``tid`` (0: the calling thread).

    Raises
    ------
    OSError
        Refused (no ``CAP_SYS_NICE`` and no rtprio limit), or the thread has ended.
    AttributeError
        Not Linux: no ``os.sched_setscheduler``.
    """
    os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))


def process_threads() -> list[tuple[int, str]]:
    """``(thread id, name)`` of every thread of this process (Linux ``/proc``; empty elsewhere).

    The name is the kernel's (``comm``): Fast DDS names its threads
    (``dds.ev.0``, ``dds.shm.<port>``), Python's are called after the program.
    """
    threads = []
    try:
        entries = list(_TASKS.iterdir())
    except OSError:
        return threads
    for entry in entries:
        try:
            threads.append((int(entry.name), (entry / "comm").read_text().strip()))
        except (OSError, ValueError):  # ended meanwhile
            continue
    return sorted(threads)


def raise_threads(priority: int, skip=(), prefixes=None) -> tuple[list[str], list[str]]:
    """Put this process's threads at ``SCHED_FIFO`` ``priority``, those already real-time excepted.

    Parameters
    ----------
    priority : int
        1-99.
    skip : collection of int
        Thread ids to leave alone (the pacing thread, at its own priority).
    prefixes : tuple of str, optional
        Only threads whose name starts with one of these (e.g.
        ``("dds.shm.",)``: Fast DDS's shared-memory receive threads); default every thread.

    Returns
    -------
    (raised, refused) : lists of str
        The names of the threads raised, and of those refused (with why).
    """
    def raise_one(tid):
        if os.sched_getscheduler(tid) in (os.SCHED_FIFO, os.SCHED_RR):
            return False
        set_fifo(tid, priority)
        return True

    return _each_thread(raise_one, lambda tid, name: tid not in skip and (
        prefixes is None or name.startswith(tuple(prefixes))))


def allowed_cpus() -> list[int]:
    """The CPUs this process may run on (all of them where Linux's affinity calls are missing)."""
    try:
        return sorted(os.sched_getaffinity(0))
    except AttributeError:
        return list(range(os.cpu_count() or 1))


def check_cpu_affinity(name: str, cpus) -> None:
    """Refuse a ``cpu_affinity`` value that is not ``[-1]`` (any CPU) or distinct CPUs this process may use.

    Raises
    ------
    ConfigError
        Naming the CPUs allowed.
    """
    cpus = list(cpus)
    if cpus == [-1]:
        return
    allowed = allowed_cpus()
    if not cpus or len(set(cpus)) != len(cpus) or any(c not in allowed for c in cpus):
        raise ConfigError(f"parameter '{name}' = {cpus!r}: give distinct CPUs from {allowed} "
                          "(the ones this process may run on), or [-1] for any")


def pin_threads(cpus) -> list[str]:
    """Every thread of this process onto ``cpus`` (``sched_setaffinity``); the refusals, with why."""
    cpus = set(cpus)

    def pin_one(tid):
        os.sched_setaffinity(tid, cpus)
        return True

    return _each_thread(pin_one)[1]


def _each_thread(apply, wanted=lambda tid, name: True) -> tuple[list[str], list[str]]:
    """``apply(tid)`` for each thread of this process ``wanted(tid, name)`` picks.

    Returns the names of the threads ``apply`` acted on (it returned true)
    and of those refused (with why); a thread that ended meanwhile is neither.
    """
    done, refused = [], []
    for tid, name in process_threads():
        if not wanted(tid, name):
            continue
        try:
            if apply(tid):
                done.append(name)
        except ProcessLookupError:
            continue  # ended meanwhile
        except (AttributeError, OSError) as error:
            refused.append(f"{name} ({error})")
    return done, refused
