"""The common ``main`` of the twin's nodes (ros2/demos' talker_qos shape).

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
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from crane_twin.errors import ConfigError, CraneTwinError

__all__ = ["run_node", "reject_undeclared_parameters", "EXIT_USER_ERROR"]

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
    after SIGINT).
    """
    wall0 = time.monotonic()
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        # The executor before the node: built after it, a SIGTERM landing in
        # between (rclpy shuts the context down) made its constructor fail
        # half-way, and its __del__ printed a traceback beside a clean stop.
        executor = SingleThreadedExecutor()
        node = factory()
        # What start-up allocated (imports, the model, the filters) lives as
        # long as the node; frozen out of the collector, it is not scanned
        # again by every full collection (tens of ms that stop all threads).
        gc.collect()
        gc.freeze()
        executor.add_node(node)
        while rclpy.ok() and not getattr(node, "finished", False):
            executor.spin_once(timeout_sec=0.2)
        code = int(getattr(node, "exit_code", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
        if node is None:
            print(f"{name}: stopped by a signal while starting", file=sys.stderr, flush=True)
    except CraneTwinError as error:
        print(f"{name}: error: {error}", file=sys.stderr, flush=True)
        code = EXIT_USER_ERROR
    except Exception as error:
        if rclpy.ok():
            raise  # a bug: keep its traceback
        # SIGINT/SIGTERM shut the context down while the node was being built
        # or between two calls into rcl: rcl then refuses with RCLError
        # ("context is not valid"). That is a stop, not a fault; the node's
        # own clean-up (the recorder's bag) ran in its constructor or runs below.
        print(f"{name}: stopped by a signal ({type(error).__name__}: {_first_line(error)})",
              file=sys.stderr, flush=True)
        code = 0
    finally:
        # The clean-up (closing the bag, writing the report) must not be cut
        # short: a SIGINT that rclpy has already turned into a shutdown would
        # otherwise also surface as a KeyboardInterrupt in the middle of it
        # (Python raises it at the main thread's next bytecode), leaving a
        # half-written file. SIGTERM and SIGKILL still end a stuck clean-up.
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            try:
                shutdown = getattr(node, "shutdown", None)
                if shutdown is not None:
                    shutdown()
            except CraneTwinError as error:
                print(f"{name}: error: {error}", file=sys.stderr, flush=True)
                code = code or EXIT_USER_ERROR
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
    if node is not None:
        use = resource.getrusage(resource.RUSAGE_SELF)
        # One line for `crane-twin run`'s logs: where the machine's time went.
        print(f"[{name}] exit {code}: {time.monotonic() - wall0:.2f} s wall, {use.ru_utime:.2f} s user + "
              f"{use.ru_stime:.2f} s system CPU (all threads)", file=sys.stderr, flush=True)
    return code
