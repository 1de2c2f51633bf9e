"""Lock-step with a controller: each joint-state tick waits for the controller's answer.

Why: as fast as possible, a foreign controller's commands land at whatever
simulation time the machine's speed gives, so the same controller gives a
different bag on every run; in real time, at whatever time its latency gives.
In lock-step the simulator's stepping thread stops at every
``/crane/joint_states`` message (a *tick*, stamped t, at ``joint_rate_hz``)
until the controller has answered it, so the outcome depends on what the
controller answers, never on when.

The protocol (docs/ros.md, "Lock-step"):

- ``/clock`` reaches t before the joint state stamped t is published, so a
  controller with ``use_sim_time`` stamping with ``get_clock().now()`` stamps t.
- An answer is a ``trajectory_msgs/JointTrajectory`` on
  ``/crane/drive_setpoints`` with ``header.stamp >= t``; a zero stamp answers
  the tick being waited for (it starts at t). It is applied as every
  trajectory is (ros2_control's replacement from its start on), then the
  simulator integrates to the next tick.
- Answers are queued by the executor's callback and applied by the stepping
  thread at the tick only, so when an answer arrives within the tick's wait
  changes nothing. One answer per tick: one stamped before the tick (a late
  duplicate of an earlier answer) is ignored, counted, and named if no
  valid answer comes.
- Faults end the node with one line naming what arrived and the tick
  (:class:`LockstepError`, exit 2): no valid answer within
  ``lockstep_timeout_s`` of wall time, joint names other than the five
  drives, a non-finite value, knot times that do not increase, a second
  publisher on the topic.

Wake-up: the answer callback sets an event the stepping thread waits on, so
it goes on as soon as the answer is in (no polling delay); the wait looks at
the stop event every :data:`WAIT_SLICE_S`, so SIGINT ends it at once.
"""
from __future__ import annotations

import collections
import threading
import time

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from crane_twin.errors import ConfigError, CraneTwinError
from crane_twin.nodes.convert import NS, time_ns, trajectory_knots
from crane_twin.nodes.flow import publishers_matched
from crane_twin.runtime.rates import STEP_RATE_HZ

__all__ = ["ANSWER_TOPIC", "ANSWER_QOS", "LockStep", "LockstepError", "lockstep_block_steps"]

ANSWER_TOPIC = "/crane/drive_setpoints"
TICK_TOPIC = "/crane/joint_states"
#: The answers' subscription: reliable, keep-all (none dropped while the
#: thread integrates), volatile, so that it matches volatile and
#: transient-local publishers alike and takes no answer of an earlier run.
ANSWER_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: How often a wait looks at the stop event [s of wall time].
WAIT_SLICE_S = 0.05
#: How long a second publisher may stay unnamed by discovery before it is reported anyway [s of wall time].
NAMES_S = 1.0
_RAISE = "to wait longer: crane-twin run --lockstep-timeout S (the simulator's parameter lockstep_timeout_s)"


class LockstepError(CraneTwinError):
    """The controller's answers broke the lock-step protocol (see the module docstring)."""


def lockstep_block_steps(block_steps: int, joint_rate_hz: int, clock_rate_hz: int, real_time: bool) -> int:
    """Steps per block in lock-step: one tick per block unless ``block_steps`` divides a tick.

    Parameters
    ----------
    block_steps : int
        The ``block_steps`` parameter; 0: automatic.
    joint_rate_hz, clock_rate_hz : int
        The tick rate [Hz] and the ``/clock`` rate [Hz], each a divisor of 10 kHz.
    real_time : bool
        The ``real_time`` parameter (lock-step paces to the controller, not the wall clock).

    Raises
    ------
    ConfigError
        Naming the parameter and what lock-step allows.
    """
    tick_steps = STEP_RATE_HZ // joint_rate_hz
    if real_time:
        raise ConfigError("parameters 'lockstep' and 'real_time' are both true: lock-step paces simulation "
                          "time to the controller's answers, real time to the wall clock; choose one")
    if clock_rate_hz % joint_rate_hz:
        raise ConfigError(f"parameter 'clock_rate_hz' = {clock_rate_hz}: in lock-step /clock must reach every "
                          f"tick, so it must be a multiple of joint_rate_hz ({joint_rate_hz} Hz) that divides "
                          f"{STEP_RATE_HZ} Hz")
    if block_steps == 0:
        return tick_steps
    if tick_steps % block_steps:
        raise ConfigError(f"parameter 'block_steps' = {block_steps}: in lock-step a block must end on every "
                          f"tick, so it must divide the {tick_steps} steps between two joint states "
                          f"(joint_rate_hz {joint_rate_hz}); 0: one tick per block")
    return block_steps


#: rmw's node name of an endpoint whose node's discovery information has not arrived yet.
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"


def _publisher_names(node, topic) -> str:
    infos = node.get_publishers_info_by_topic(topic)
    return ", ".join(sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)) or "no node"


def _names_known(node, topic) -> bool:
    """Has discovery named the node of every publisher on ``topic`` (endpoints come before node names)?"""
    return all(i.node_name != UNKNOWN_NODE for i in node.get_publishers_info_by_topic(topic))


class LockStep:
    """The simulator's side of lock-step: ticks, the wait for each answer, its checks.

    Parameters
    ----------
    node : rclpy.node.Node
        The simulator node (its executor runs the answers' callback).
    stream : crane_twin.runtime.pipeline.TwinStream
        Where answers go (:meth:`TwinStream.replace`), holding ``lock``.
    lock : threading.Lock
        The simulator's lock between setpoint replacement and integration.
    joint_rate_hz : int
        Tick rate [Hz].
    timeout_s : float
        Longest wait for one tick's answer [s of wall time].
    tick_publishers : sequence of rclpy.publisher.Publisher
        The joint-state and ``/clock`` publishers, which must be matched with
        the controller's subscriptions before the first tick.
    consumers : sequence of str
        The simulator's consumers (their subscriptions count in the matching).
    end_ns : int or None
        End of the run [ns of simulation time]; the tick there needs no answer.
    """

    def __init__(self, node, stream, lock, joint_rate_hz, timeout_s, tick_publishers, consumers, end_ns):
        self.node = node
        self._stream = stream
        self._lock = lock
        self.tick_ns = NS // int(joint_rate_hz)
        self.timeout_s = float(timeout_s)
        self._tick_publishers = list(tick_publishers)
        self._consumers = list(consumers)
        self._end_ns = end_ns
        self._queue = collections.deque()
        self._arrived = threading.Event()
        self.sub = node.create_subscription(JointTrajectory, ANSWER_TOPIC, self._on_answer, ANSWER_QOS)
        self._answered_ns = 0
        self._stale = 0            # answers stamped before their tick, in all
        self._stale_tick = 0       # ... while waiting for the current tick
        self._last_stale_ns = None
        self._crowded_since = None  # since when the answers' topic has had two publishers [monotonic s]
        self.waits_s = []  # per tick: wall time from the start of its wait to its answer [s]

    def _on_answer(self, msg):
        # The executor's thread: queue only; the stepping thread applies it at its tick.
        self._queue.append(msg)
        self._arrived.set()

    # ------------------------------------------------------------ start-up
    def missing(self):
        """None once a controller is there, else what lock-step still waits for (for the start-up message).

        A controller is the one node publishing on ``/crane/drive_setpoints``
        (matched with our subscription) that subscribes ``/crane/joint_states``,
        with our tick publishers matched with its subscriptions: only then is
        the first tick sure to reach it.
        """
        infos = self.node.get_publishers_info_by_topic(ANSWER_TOPIC)
        if not infos:
            return (f"a controller publishing trajectory_msgs/JointTrajectory on {ANSWER_TOPIC} (lockstep: "
                    f"true; e.g. `crane-twin-example-controller`)")
        if any(i.node_name == UNKNOWN_NODE for i in infos):
            return f"discovery of the node publishing {ANSWER_TOPIC}"
        self._check_publishers(None, len(infos))
        names = {i.node_name for i in infos}
        who = _publisher_names(self.node, ANSWER_TOPIC)
        if self.sub.get_publisher_count() < 1:
            return f"DDS matching of the controller's {ANSWER_TOPIC} publisher ({who})"
        if not any(i.node_name in names for i in self.node.get_subscriptions_info_by_topic(TICK_TOPIC)):
            return f"a {TICK_TOPIC} subscription of the controller ({who}): its ticks"
        if not publishers_matched(self.node, self._tick_publishers, [*self._consumers, *names]):
            return f"DDS matching of the controller's {TICK_TOPIC} and /clock subscriptions"
        return None

    # ------------------------------------------------------------ the wait
    def wait(self, t_ns: int, stop: threading.Event) -> bool:
        """Return once the tick at ``t_ns`` is answered and the answer applied; False if ``stop`` was set.

        A time that is no tick (the start, a block inside a tick), a tick
        already answered and the run's last tick return at once.

        Raises
        ------
        LockstepError
            See the module docstring.
        """
        if (t_ns <= self._answered_ns or t_ns % self.tick_ns
                or (self._end_ns is not None and t_ns >= self._end_ns)):
            return True
        started = time.monotonic()
        deadline = started + self.timeout_s
        self._stale_tick = 0
        while True:
            self._arrived.clear()  # before the queue is looked at: an answer after it sets it again
            self._check_publishers(t_ns)
            while self._queue:
                if self._take(self._queue.popleft(), t_ns):
                    self._answered_ns = t_ns
                    self.waits_s.append(time.monotonic() - started)
                    return True
            left = deadline - time.monotonic()
            if left <= 0:
                raise LockstepError(self._timeout_message(t_ns))
            if stop.is_set():
                return False
            self._arrived.wait(min(left, WAIT_SLICE_S))

    def _take(self, msg, t_ns) -> bool:
        """Apply ``msg`` if it answers the tick at ``t_ns``; False for a stale one; LockstepError if bad."""
        stamp = time_ns(msg.header.stamp)
        if stamp != 0 and stamp < t_ns:
            self._stale += 1
            self._stale_tick += 1
            self._last_stale_ns = stamp
            return False

        def refused(reason):
            return LockstepError(f"the answer to the tick at t = {t_ns / NS:.3f} s on {ANSWER_TOPIC} (from "
                                 f"{_publisher_names(self.node, ANSWER_TOPIC)}) {reason}")
        try:
            knots = trajectory_knots(msg, self._stream.drive_names, t_ns)
        except ValueError as error:
            raise refused(f"was refused: {error}") from None
        for field, values in zip(("positions", "velocities", "accelerations"), knots[2:]):
            bad = np.argwhere(~np.isfinite(values)) if values is not None else ()
            if len(bad):
                point, joint = bad[0]
                raise refused(f"has {values[point, joint]} in {field} of point {point} (joint "
                              f"{self._stream.drive_names[joint]}); every value must be finite")
        try:
            with self._lock:
                self._stream.replace(*knots)
        except ValueError as error:
            raise refused(f"was refused: {error}") from None
        return True

    def _check_publishers(self, t_ns, count=None):
        """LockstepError if the answers' topic has more than one publisher (``count``: the graph's, at start)."""
        n = self.sub.get_publisher_count() if count is None else count
        if n <= 1:
            self._crowded_since = None
            return
        now = time.monotonic()
        self._crowded_since = self._crowded_since or now
        # Named once discovery has named the nodes (a slice later, usually), unnamed after NAMES_S.
        if _names_known(self.node, ANSWER_TOPIC) or now - self._crowded_since > NAMES_S:
            when = "before the first tick" if t_ns is None else f"at the tick at t = {t_ns / NS:.3f} s"
            raise LockstepError(f"{ANSWER_TOPIC} has {n} publishers {when} (nodes "
                                f"{_publisher_names(self.node, ANSWER_TOPIC)}); lock-step takes each tick's answer "
                                "from one controller: stop the others (crane-twin run: --without trajectory)")

    def _timeout_message(self, t_ns) -> str:
        msg = (f"no answer on {ANSWER_TOPIC} to the tick at t = {t_ns / NS:.3f} s ({TICK_TOPIC} stamped "
               f"{t_ns // NS}.{t_ns % NS:09d}) within {self.timeout_s:g} s of wall time (lock-step); ")
        who = _publisher_names(self.node, ANSWER_TOPIC)
        if self._stale_tick:
            n = self._stale_tick
            msg += (f"{n} answer{'s' if n > 1 else ''} arrived stamped before its tick (the last stamped "
                    f"{self._last_stale_ns / NS:.3f} s, from {who}): stamp each answer with its joint state's "
                    "stamp, get_clock().now() under use_sim_time, or zero; ")
        elif self.sub.get_publisher_count() == 0:
            msg += "nobody publishes it now; "
        else:
            msg += (f"its publisher ({who}) sent nothing for this tick; "
                    "a controller answers every joint state; ")
        return msg + _RAISE

    def stats(self) -> dict:
        """Ticks answered and the waits for them [ms of wall time], for the simulator's statistics file."""
        waits = np.asarray(self.waits_s) * 1e3
        summary = ({"p50": float(np.percentile(waits, 50)), "p99": float(np.percentile(waits, 99)),
                    "max": float(waits.max()), "total_s": float(waits.sum()) / 1e3} if waits.size else None)
        return {"ticks": int(waits.size), "tick_ms": self.tick_ns / 1e6, "wait_ms": summary,
                "stale_answers": self._stale, "timeout_s": self.timeout_s}
