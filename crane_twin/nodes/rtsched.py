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

__all__ = ["BUSY_CPU_SHARE", "HELPER_PRIORITY_GAP", "IDLE_CPU_SHARE", "REAL_TIME_PRIORITY", "RECEIVE_PRIORITY_OPTION",
           "allowed_cpus", "busy_cpu", "check_cpu_affinity", "cpu_busy_shares", "cpu_times", "helper_priority",
           "pin_threads", "process_threads", "raise_threads", "set_fifo"]

_TASKS = Path("/proc/self/task")
_STAT = Path("/proc/stat")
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


#: A CPU this busy [share of its time] is taken by a CPU-bound process (:func:`busy_cpu`) ...
BUSY_CPU_SHARE = 0.8
#: ... when another CPU is at most this busy: one that a controller can have.
IDLE_CPU_SHARE = 0.5


def cpu_times(stat_path=_STAT) -> dict[int, tuple[int, int]] | None:
    """``{cpu: (busy, total)}`` clock ticks since boot, from ``/proc/stat`` (Linux; None elsewhere).

    Busy is user + nice + system + irq + softirq (guest time is inside user);
    total adds idle and iowait. Steal (the time a virtual machine's host gave
    others) is in neither: the shares are of the time the CPU ran.
    """
    try:
        lines = Path(stat_path).read_text().splitlines()
    except OSError:
        return None
    times = {}
    for line in lines:
        name, _, rest = line.partition(" ")
        if not (name.startswith("cpu") and name[3:].isdigit()):
            continue
        try:
            user, nice, system, idle, iowait, irq, softirq = (int(v) for v in rest.split()[:7])
        except ValueError:  # fewer fields (a kernel before 2.6): no such machine runs rclpy
            return None
        busy = user + nice + system + irq + softirq
        times[int(name[3:])] = (busy, busy + idle + iowait)
    return times or None


def cpu_busy_shares(before, after) -> dict[int, float]:
    """Each CPU's busy share [0-1] between two :func:`cpu_times`; CPUs without ticks between them are left out."""
    shares = {}
    for cpu, (busy1, total1) in after.items():
        busy0, total0 = before.get(cpu, (busy1, total1))
        if total1 > total0:
            shares[cpu] = (busy1 - busy0) / (total1 - total0)
    return shares


def busy_cpu(shares, allowed) -> int | None:
    """The CPU a CPU-bound process occupies, if one does: the busiest of ``allowed``.

    Only when it is at least :data:`BUSY_CPU_SHARE` busy and another of
    ``allowed`` at most :data:`IDLE_CPU_SHARE`: with every CPU busy (or none)
    placement gains nothing, and the choice is left to the scheduler. None
    too when a CPU of ``allowed`` has no share (a container whose
    ``/proc/stat`` numbers its CPUs otherwise).

    Parameters
    ----------
    shares : dict
        ``{cpu: busy share}``, :func:`cpu_busy_shares`.
    allowed : collection of int
        The CPUs the process may run on.
    """
    allowed = set(allowed)
    # /proc/stat numbers the CPUs as the affinity calls do, except in a container whose lxcfs
    # renumbers them within its cpuset: CPUs allowed but not listed say so, and nothing is chosen.
    if not allowed <= set(shares):
        return None
    candidates = {cpu: share for cpu, share in shares.items() if cpu in allowed}
    if len(candidates) < 2:
        return None
    busiest = max(candidates, key=lambda cpu: (candidates[cpu], -cpu))
    others = [share for cpu, share in candidates.items() if cpu != busiest]
    if candidates[busiest] >= BUSY_CPU_SHARE and min(others) <= IDLE_CPU_SHARE:
        return busiest
    return None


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
