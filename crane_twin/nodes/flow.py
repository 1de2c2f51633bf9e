"""Flow control between the simulator and its consumers, and cheap draining of subscriptions.

Why: the simulator runs as fast as the machine allows, far faster than a
Python subscriber can take 4 000+ messages per second of simulation time
when both share two cores. Reliable keep-all QoS alone never drops a
message, but then the readers' histories grow without bound and the run's
end is not known to anybody. So every consumer that must see every message
(the recorder, the comfort node) publishes its *progress* on
``/crane/_progress/<node>`` (``builtin_interfaces/msg/Time``, latched): the
simulation time up to which it has taken every message of its streams. The
``_`` token makes it a hidden topic (``ros2 topic list`` shows it only with
``--include-hidden-topics``): it is the twin's internal handshake, not data. The
simulator publishes a block only while the slowest consumer is at most
``flow_window_s`` of simulation time behind, and finishes only when every
consumer has acknowledged the end. Nothing in the numerics depends on this
timing, so the run stays deterministic.

Intake: rclpy's executor costs ~50-100 µs per callback, which at 16 000
messages/s is more than a core. The consumers' stream subscriptions are
therefore not in the executor's wait set at all (:class:`PolledGroup`); a
:class:`Poller` thread takes everything queued on them every few
milliseconds (:func:`drain`), so the cost no longer grows with the message
rate, and the executor itself wakes only for rare events.
"""
from __future__ import annotations

import struct
import threading
import time

from builtin_interfaces.msg import Time
from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle

from crane_twin.nodes.convert import NS, time_ns
from crane_twin.nodes.qos import PROGRESS_QOS

__all__ = ["PROGRESS_PREFIX", "progress_topic", "ProgressPublisher", "ProgressGate", "drain", "take_all",
           "cdr_stamp_ns",
           "publishers_matched", "PolledGroup", "Poller", "NodeThread"]

#: CPU time [s] of each node thread that ended, by thread name (the exit line of a process of
#: several nodes says where its CPU went: crane_twin.nodes.runtime.run_nodes).
THREAD_CPU_S: dict[str, float] = {}

#: Hidden (a token starting with "_"): internal flow control, not a data stream.
PROGRESS_PREFIX = "/crane/_progress"

_LE = struct.Struct("<iI")
_BE = struct.Struct(">iI")


def progress_topic(node_name: str) -> str:
    """Topic on which consumer ``node_name`` acknowledges its progress."""
    return f"{PROGRESS_PREFIX}/{node_name}"


def cdr_stamp_ns(data: bytes) -> int:
    """The leading ``builtin_interfaces/Time`` of a serialized message [ns].

    For messages that start with a ``std_msgs/Header`` (Imu, JointState,
    Vector3Stamped, DiagnosticArray, ...) this is ``header.stamp``; for
    ``rosgraph_msgs/Clock`` it is ``clock``. CDR: 4-byte encapsulation
    header (byte 1 = 1 little endian, 0 big endian), then int32 sec and
    uint32 nanosec. Reading 8 bytes spares the recorder a full deserialisation.
    """
    sec, nanosec = (_LE if data[1] == 1 else _BE).unpack_from(data, 4)
    return sec * NS + nanosec


def take_all(subscription) -> list:
    """Every message queued on ``subscription``, as ``[(msg, info), ...]``.

    ``take_message`` on the subscription's handle, as the executor itself does.
    """
    handle = subscription.handle
    msg_type, raw = subscription.msg_type, subscription.raw
    taken = []
    with handle:
        while True:
            one = handle.take_message(msg_type, raw)
            if one is None:
                return taken
            taken.append(one)


def drain(subscription, handler):
    """Call ``handler(msg, info)`` for every message queued on ``subscription``; return their number."""
    taken = take_all(subscription)
    for msg, info in taken:
        handler(msg, info)
    return len(taken)


class ProgressPublisher:
    """A consumer's acknowledgement of its progress time [ns].

    At most one message per ``min_interval_s`` of wall time: a newer value
    in between is kept and sent by the next :meth:`flush`, so a consumer
    draining hundreds of small batches per second does not publish after
    each one. The owner calls :meth:`flush` regularly; a :class:`Poller`
    does it after every pass (``Poller.every_pass``). There is no timer of
    its own: each executor wake-up costs ~0.3 ms of CPU in rclpy, and a
    500 Hz timer alone took a sixth of a core.

    Parameters
    ----------
    node : rclpy.node.Node
    name : str, optional
        Topic suffix, default the node's name.
    min_interval_s : float
        Smallest wall-time spacing of two acknowledgements [s].
    """

    def __init__(self, node, name=None, min_interval_s=0.002):
        self._pub = node.create_publisher(Time, progress_topic(name or node.get_name()), PROGRESS_QOS)
        self._interval_ns = int(min_interval_s * 1e9)
        self._sent_at = 0
        self._pending = None
        self.last_ns = None

    def publish(self, t_ns: int):
        """Acknowledge ``t_ns`` now, or at the first :meth:`flush` the minimum interval allows."""
        if t_ns == self.last_ns:
            return
        now = time.monotonic_ns()
        if now - self._sent_at >= self._interval_ns:
            self._send(t_ns, now)
        else:
            self._pending = t_ns

    def flush(self):
        """Send a held-back value once the minimum interval has passed."""
        if self._pending is not None and self._pending != self.last_ns:
            now = time.monotonic_ns()
            if now - self._sent_at >= self._interval_ns:
                self._send(self._pending, now)

    def _send(self, t_ns, now):
        msg = Time()
        msg.sec, msg.nanosec = divmod(int(t_ns), NS)
        self._pub.publish(msg)
        self.last_ns = t_ns
        self._pending = None
        self._sent_at = now


class ProgressGate:
    """The simulator's side: the slowest acknowledged progress of the named consumers.

    The subscriptions stay out of the executor (:class:`PolledGroup`); the
    owner takes the acknowledgements with :meth:`poll`, from any one thread
    (the simulator's stepping thread does, before each block, and so spares
    the executor a wake-up per acknowledgement).

    Parameters
    ----------
    node : rclpy.node.Node
    consumers : sequence of str
        Node names whose ``/crane/_progress/<name>`` must be heard.
    """

    def __init__(self, node, consumers):
        self.consumers = tuple(consumers)
        self.progress = dict.fromkeys(self.consumers)
        group = PolledGroup()
        self._handlers = [(node.create_subscription(Time, progress_topic(c), _never_called, PROGRESS_QOS,
                                                    callback_group=group), self._taker(c))
                          for c in self.consumers]

    def _taker(self, name):
        def take(msg, _info):
            self.progress[name] = time_ns(msg)
        return take

    def poll(self) -> int:
        """Take the queued acknowledgements; their number."""
        return sum(drain(sub, handler) for sub, handler in self._handlers)

    @property
    def heard_all(self) -> bool:
        """Every consumer has announced itself (its subscriptions exist)."""
        return all(v is not None for v in self.progress.values())

    def missing(self):
        return [c for c, v in self.progress.items() if v is None]

    @property
    def slowest_ns(self):
        """The smallest acknowledged time [ns]; None if a consumer was not heard (no consumers: +inf)."""
        if not self.consumers:
            return float("inf")
        if not self.heard_all:
            return None
        return min(self.progress.values())

    def allows(self, t_ns: int) -> bool:
        """May data up to ``t_ns`` be published (every consumer at or past ``t_ns``)?"""
        slowest = self.slowest_ns
        return slowest is not None and slowest >= t_ns


def publishers_matched(node, publishers, consumers) -> bool:
    """Is every publisher matched with every subscription that the nodes
    ``consumers`` have (in the graph) on its topic?

    The graph (discovery) shows a consumer's subscriptions; the publisher's
    matched count says DDS will actually deliver to them. Only when both
    agree may volatile messages be published without loss.
    """
    names = set(consumers)
    for pub in publishers:
        wanted = sum(1 for info in node.get_subscriptions_info_by_topic(pub.topic_name)
                     if info.node_name in names)
        if pub.get_subscription_count() < wanted:
            return False
    return True


def unheard_listeners(node, publishers, names) -> str | None:
    """What the nodes ``names`` still lack before they may hear the first block; None once ready.

    Each must have, in the graph, a subscription on the topic of one of
    ``publishers`` at least, and every such subscription must be matched
    (:func:`publishers_matched`): a node not yet discovered has no
    subscription to wait for, so an empty graph would otherwise let the
    run start before it.
    """
    absent = [name for name in names
              if not any(info.node_name == name for pub in publishers
                         for info in node.get_subscriptions_info_by_topic(pub.topic_name))]
    if absent:
        topics = ", ".join(sorted({pub.topic_name for pub in publishers}))
        return f"a subscription of {', '.join(absent)} on one of {topics}"
    if not publishers_matched(node, publishers, names):
        return f"DDS matching of the subscriptions of {', '.join(names)}"
    return None


class PolledGroup(CallbackGroup):
    """A callback group the executor never runs: its subscriptions stay out of
    the wait set (``Executor.can_execute`` asks the group) and a :class:`Poller`
    takes their messages instead."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class NodeThread:
    """A node's worker thread whose failure surfaces in the executor's thread.

    ``target()`` runs in the thread. An exception it raises is kept and a
    guard condition wakes the executor, whose callback (:meth:`raise_error`)
    raises it there, so the node fails as it would in a callback; the guard
    also fires when ``target`` returns of its own accord (the run ended),
    and :meth:`wake` fires it on demand, so that run_node sees ``finished``
    at once. ``target`` should return soon after :attr:`stop_event` is set.

    Parameters
    ----------
    node : rclpy.node.Node
    target : callable()
    name : str
        Thread name.
    """

    def __init__(self, node, target, name):
        self.stop_event = threading.Event()
        self._target = target
        self._error = None
        self._wake = node.create_guard_condition(self.raise_error)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        _join_before_destroy(node, self)

    def start(self):
        self._thread.start()

    def wake(self):
        """Wake the executor."""
        self._wake.trigger()

    def raise_error(self):
        """Raise the thread's exception, if it had one (in the calling, i.e. the executor's, thread)."""
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def stop(self, timeout_s=None):
        """Set :attr:`stop_event` and wait for the thread to end (idempotent).

        ``timeout_s`` [s] bounds the wait (None: until the current pass is
        over); the node's ``destroy_node`` waits without a bound anyway.
        """
        self.stop_event.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=timeout_s)

    def _run(self):
        try:
            self._target()
        except BaseException as error:
            # An entity that went away while stopping loses nothing (that pass
            # was the last); anything else is raised again in the executor's thread.
            if not (self.stop_event.is_set() and isinstance(error, InvalidHandle)):
                self._error = error
        finally:
            THREAD_CPU_S[self._thread.name] = time.thread_time()
        if not self.stop_event.is_set():
            self._wake.trigger()


def _join_before_destroy(node, thread):
    """Make ``node.destroy_node()`` stop and join ``thread`` before it destroys anything.

    Why: destroying the node destroys the subscriptions, publishers and
    guard condition the thread uses, and a pass still running then fails
    with ``InvalidHandle: cannot use Destroyable because destruction was
    requested``. The owners stop their threads in their ``shutdown``; this
    covers every other order (a fixture that destroys the node directly, a
    ``shutdown`` whose bounded wait ran out under load, a constructor that
    failed half-way). Done on the instance, so plain ``rclpy`` nodes get it too.
    """
    threads = node.__dict__.get("_crane_twin_threads")
    if threads is None:
        threads = node._crane_twin_threads = []
        destroy = node.destroy_node

        def destroy_node():
            for t in threads:
                t.stop()
            return destroy()
        node.destroy_node = destroy_node
    threads.append(thread)


class Poller:
    """Takes the messages of its subscriptions every ``period_s`` of wall time, in batches, in a thread.

    Why not callbacks: a subscription in the executor's wait set wakes it
    for every message that arrives on its own; when the simulator runs in
    real time, messages trickle in one by one and that overhead alone
    approaches a core. Why not an executor timer either: each wake-up of
    rclpy's executor costs 0.3-0.8 ms of CPU on this kind of machine (it
    rebuilds its wait set in Python), so a 5 ms timer alone took a tenth
    of a core. The poller's thread sleeps ``period_s`` and takes whatever
    has queued (reliable keep-all readers hold it) in one pass, at a cost
    independent of the message rate. The added latency (<= ``period_s``)
    affects no figure: the data carry their own stamps.

    Threads: every pass runs holding :attr:`lock` (re-entrant); the owner's
    executor callbacks that touch what the handlers touch hold it too. An
    exception in a pass stops the thread and is raised in the executor's
    thread (through a guard condition), so the node fails as it would in a
    callback. The owner calls :meth:`start` at the end of its construction
    and :meth:`stop` in its ``shutdown``.

    Parameters
    ----------
    node : rclpy.node.Node
    period_s : float
        Polling period [s of wall time].
    after : callable(), optional
        Called after a pass that took at least one message.
    ready : callable() -> bool, optional
        No pass runs before it returns true (messages wait in the readers),
        e.g. :attr:`crane_twin.nodes.guard.DomainGuard.ready`: a node that may
        yet turn out to share its domain with another run takes and
        publishes nothing.
    """

    def __init__(self, node, period_s=0.005, after=None, ready=None):
        self.node = node
        self.period_s = float(period_s)
        self._ready = ready
        self.group = PolledGroup()
        self.lock = threading.RLock()
        self._entries = []
        self._after = after
        #: Called after every pass, whether or not it took a message (e.g. ProgressPublisher.flush).
        self.every_pass = []
        self._thread = NodeThread(node, self._run, f"{node.get_name()} poller")

    def start(self):
        """Start polling (once the owner is fully built: the handlers may use all of it)."""
        self._thread.start()

    def subscribe(self, msg_type, topic, handler, qos, raw=True, batch=False):
        """A subscription whose messages go to ``handler(msg, info)`` at each poll.

        With ``batch``, ``handler(taken)`` gets all of a pass at once, a
        non-empty list of ``(msg, info)`` (the recorder writes them with one
        lock and one clock reading).
        """
        sub = self.node.create_subscription(msg_type, topic, _never_called, qos, callback_group=self.group, raw=raw)
        with self.lock:
            self._entries.append((sub, handler, batch))
        return sub

    def poll(self):
        """One pass: take everything queued, then ``after`` and ``every_pass``; the number taken."""
        with self.lock:
            taken = 0
            for sub, handler, batch in self._entries:
                if batch:
                    messages = take_all(sub)
                    if messages:
                        handler(messages)
                        taken += len(messages)
                else:
                    taken += drain(sub, handler)
            if taken and self._after is not None:
                self._after()
            for call in self.every_pass:
                call()
            return taken

    def wake(self):
        """Wake the executor (e.g. the node just finished, so that run_node sees it at once)."""
        self._thread.wake()

    def stop(self):
        """End the thread after its current pass (idempotent)."""
        self._thread.stop()

    def _run(self):
        while not self._thread.stop_event.wait(self.period_s):
            if self._ready is None or self._ready():
                self.poll()


def _never_called(msg):  # pragma: no cover - the executor never runs a PolledGroup
    raise AssertionError("a polled subscription's callback was called")
