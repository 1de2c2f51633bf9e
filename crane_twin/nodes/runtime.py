"""The common ``main`` of the twin's nodes (ros2/demos' talker_qos shape), one node or several.

``rclpy.init``; spin until the node says it is finished or the context is
shut down (SIGINT/SIGTERM); ``except (KeyboardInterrupt,
ExternalShutdownException)``; ``finally`` the node's own clean-up (close the
bag, write the report), ``destroy_node``, ``rclpy.try_shutdown``. A user
error (bad parameter, missing input) is one line on stderr and exit code 2,
without a traceback.
"""
from __future__ import annotations

import gc
import resource
import signal
import sys
import threading
import time

import rclpy
from rclpy.executors import (
    ConditionReachedException,
    ExternalShutdownException,
    ShutdownException,
    SingleThreadedExecutor,
    TimeoutException,
)

from crane_twin.errors import ConfigError, CraneTwinError
from crane_twin.nodes.flow import THREAD_CPU_S
from crane_twin.nodes.rtsched import raise_threads

__all__ = ["run_node", "run_nodes", "NodeFailure", "reject_undeclared_parameters", "EXIT_USER_ERROR"]

EXIT_USER_ERROR = 2


def reject_undeclared_parameters(node):
    """Raise ConfigError for a parameter given to ``node`` that it never declared.

    rclpy ignores such values, so a typo in a parameter file (``accel_rate``
    for ``accel_rate_hz``) would otherwise run silently with the default.
    ``qos_overrides.*`` entries are rclpy's own and left to it.
    """
    # rclpy keeps the --ros-args/params-file values for this node in
    # _parameter_overrides (stable from Humble to Jazzy); there is no public view.
    given = getattr(node, "_parameter_overrides", {}) or {}
    unknown = sorted(n for n in given if not node.has_parameter(n) and not n.startswith("qos_overrides."))
    if unknown:
        declared = sorted(n for n in node.get_parameters_by_prefix("") if not n.startswith("qos_overrides."))
        raise ConfigError(f"parameter{'s' if len(unknown) > 1 else ''} {', '.join(repr(n) for n in unknown)} "
                          f"not declared by node '{node.get_name()}'; its parameters are: {', '.join(declared)}")


def _first_line(error) -> str:
    return (str(error).strip().splitlines() or [""])[0]


def run_node(factory, name, args=None) -> int:
    """Create the node with ``factory()``, spin it, clean up; return the exit code.

    The node may define ``finished`` (bool, stop spinning when true),
    ``exit_code`` (int) and ``shutdown()`` (clean-up before destruction, also
    after SIGINT). One node of :func:`run_nodes`.
    """
    return run_nodes({name: factory}, name, args)


class NodeFailure(Exception):
    """A callback of node ``name`` raised ``error`` (the executor does not say whose callback it ran)."""

    def __init__(self, name, error):
        super().__init__(name, error)
        self.name, self.error = name, error


def _spin_once(executor, timeout_sec):
    """``executor.spin_once`` that names the node whose callback failed (:class:`NodeFailure`)."""
    try:
        handler, _entity, node = executor.wait_for_ready_callbacks(timeout_sec=timeout_sec)
    except (TimeoutException, ShutdownException, ConditionReachedException):
        return
    handler()
    error = handler.exception()
    if error is not None:
        raise NodeFailure(node.get_name(), error)
    handler.result()


def _running(nodes) -> bool:
    """Spin on? Until a node failed, or every node with an end of its own (``has_end``) finished, or,
    where none has one, until a node finished (without an end, a node finishes only on failure)."""
    if any(getattr(n, "finished", False) and getattr(n, "exit_code", 0) for n in nodes):  # a failure
        return False
    ending = [n for n in nodes if getattr(n, "has_end", False)]
    if ending:
        return not all(getattr(n, "finished", False) for n in ending)
    return not any(getattr(n, "finished", False) for n in nodes)


class _SigintAtCallbackEnd:
    """SIGINT's Python-level handler in a node process: a stop at a callback's end, not inside it.

    ``rclpy.init`` installs rclpy's own C handler, which on SIGINT shuts
    the context down and wakes the executor, then calls the handler that was
    installed before it: this one. Python's default would raise
    ``KeyboardInterrupt`` at the main thread's next bytecode, in the middle of
    whichever callback runs; the recorder's one-second flush of its bag was
    once cut between writing a chunk and counting its bytes, and the footer
    then pointed the summary at the wrong offset (CI, 20 Dec 2026). Once rclpy
    is initialised (:attr:`armed`), the signal is only noted
    (:attr:`received`): rclpy's handler has woken the executor, and the spin
    loop ends after the callback in progress. Before that the signal raises
    ``KeyboardInterrupt``, as by default.
    """

    def __init__(self):
        self.armed = False
        self.received = False

    def __call__(self, signum, frame):
        if not self.armed:
            raise KeyboardInterrupt
        self.received = True


def raise_receive_threads(priority: int, label: str) -> None:
    """Fast DDS's shared-memory receive threads of this process at SCHED_FIFO ``priority``; one line says
    which (or why not: a refusal is a warning, the nodes run on with normal scheduling)."""
    raised, refused = raise_threads(priority, prefixes=("dds.shm.",))
    line = (f"[{label}] Fast DDS receive threads at SCHED_FIFO {priority}: {', '.join(raised) or 'none found'}"
            + (f"; refused: {', '.join(refused)} (grant CAP_SYS_NICE or an rtprio limit, docs/ros.md)"
               if refused else ""))
    print(line, file=sys.stderr, flush=True)


def run_nodes(factories, label, args=None, receive_priority=0) -> int:
    """Several nodes in one process and one executor (a component container); return the exit code.

    Why one process (``crane-twin run``): every interpreter costs ~1 CPU-s
    to start (rclpy, numpy, the node's libraries), and Fast DDS delivers
    between the participants of one process without sockets or a receive
    thread: publishing and taking a message cost 9 µs of CPU, against 50 µs
    between two processes (docs/ros.md, "One process").

    Parameters
    ----------
    factories : dict
        ``{node name: factory}``, in the order the nodes are built; each
        node may define ``finished``, ``exit_code``, ``has_end`` (it finishes
        by itself, e.g. at the end of the run) and ``shutdown()``.
    label : str
        Name of the process in its exit line.
    args : list of str, optional
        Command line for ``rclpy.init`` (``--ros-args``: parameter files
        whose per-node sections apply to each node by its name).
    receive_priority : int, optional
        If > 0, SCHED_FIFO priority of the process's Fast DDS shared-memory
        receive threads once the nodes are built (:func:`raise_receive_threads`).

    Returns
    -------
    int
        0; 2 (:data:`EXIT_USER_ERROR`) when a node reported a user error.
        The nodes run until :func:`_running` says stop or a signal shuts the
        context down; then each node's ``shutdown()`` runs, in the order
        built, and the nodes are destroyed.
    """
    wall0 = time.monotonic()
    sigint = _SigintAtCallbackEnd()
    if threading.current_thread() is threading.main_thread():
        # Before rclpy.init: a handler installed after it would replace rclpy's own.
        signal.signal(signal.SIGINT, sigint)
    rclpy.init(args=args)
    sigint.armed = True
    nodes = {}
    name = next(iter(factories))
    code = 0
    try:
        # The executor before the nodes: built after them, a SIGTERM landing in
        # between (rclpy shuts the context down) made its constructor fail
        # half-way, and its __del__ printed a traceback beside a clean stop.
        executor = SingleThreadedExecutor()
        for name, factory in factories.items():
            nodes[name] = factory()
            executor.add_node(nodes[name])
        if receive_priority > 0:
            raise_receive_threads(receive_priority, label)
        # What start-up allocated (imports, the model, the filters) lives as
        # long as the nodes; frozen out of the collector, it is not scanned
        # again by every full collection (tens of ms that stop all threads).
        gc.collect()
        gc.freeze()
        while rclpy.ok() and not sigint.received and _running(nodes.values()):
            try:
                _spin_once(executor, 0.2)
            except NodeFailure as failure:
                name = failure.name
                raise failure.error from None
        code = max((int(getattr(node, "exit_code", 0)) for node in nodes.values()), key=abs)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
        if len(nodes) < len(factories):
            print(f"{name}: stopped by a signal while starting", file=sys.stderr, flush=True)
    except CraneTwinError as error:
        print(f"{name}: error: {error}", file=sys.stderr, flush=True)
        code = EXIT_USER_ERROR
    except Exception as error:
        if rclpy.ok():
            raise  # a bug: keep its traceback
        # SIGINT/SIGTERM shut the context down while a node was being built
        # or between two calls into rcl: rcl then refuses with RCLError
        # ("context is not valid"). That is a stop, not a fault; the node's
        # own clean-up (the recorder's bag) ran in its constructor or runs below.
        print(f"{name}: stopped by a signal ({type(error).__name__}: {_first_line(error)})",
              file=sys.stderr, flush=True)
        code = 0
    finally:
        # The clean-up (closing the bag, writing the report) is not cut short
        # by a second SIGINT either: the handler is armed (_SigintAtCallbackEnd).
        # A stuck clean-up is ended by SIGKILL (crane-twin run sends it past its deadline).
        # Built order: the simulator (the source) stops first, the recorder
        # (which records everyone) after the others. One node's failing
        # clean-up must not cost another its own (the recorder's bag).
        bug = None
        for node_name, node in nodes.items():
            try:
                shutdown = getattr(node, "shutdown", None)
                if shutdown is not None:
                    shutdown()
            except CraneTwinError as error:
                print(f"{node_name}: error: {error}", file=sys.stderr, flush=True)
                code = code or EXIT_USER_ERROR
            except Exception as error:
                if rclpy.ok():
                    bug = bug or error  # raised below, after the others' clean-up
                else:  # after a signal: rcl refuses what needs the context (a last publication)
                    print(f"{node_name}: stopped by a signal while shutting down ({type(error).__name__}: "
                          f"{_first_line(error)})", file=sys.stderr, flush=True)
        for node in nodes.values():
            node.destroy_node()
        rclpy.try_shutdown()
        if bug is not None:
            raise bug
    if nodes:
        use = resource.getrusage(resource.RUSAGE_SELF)
        # One line for `crane-twin run`'s logs: where the machine's time went.
        threads = "".join(f", {thread} {cpu:.2f}" for thread, cpu in THREAD_CPU_S.items())
        print(f"[{label}] exit {code}: {time.monotonic() - wall0:.2f} s wall, {use.ru_utime:.2f} s user + "
              f"{use.ru_stime:.2f} s system CPU (all threads; CPU-s of the main thread "
              f"{time.thread_time():.2f}{threads})", file=sys.stderr, flush=True)
    return code
