"""Replay node: publish a bag's messages on their topics with the recorded timing.

Messages are published as the recorded CDR bytes (no decode), at wall times
``(log_time - first_log_time - start_offset) / rate`` after the start.
``/clock`` is published from the bag's log time (at ``clock_hz``, and before
the first message) so that nodes with ``use_sim_time`` follow the bag; a
``/clock`` topic recorded in the bag is not replayed as-is, since it would
contradict the replayed clock when a start offset or loop is used.

Publishers are reliable and volatile (keep last, depth 1000): a reliable
publisher matches both reliable and best-effort subscriptions.

A topic whose Python interface is not installed (``tf2_msgs`` in a pip-only
set-up) cannot be published: when no ``--topic`` was named it is left out
with a note (:attr:`ReplayNode.unpublishable`) instead of failing the
replay. With a viewer (``crane-twin replay --view``) every message, those
included, also goes to a :class:`crane_twin.view.server.FoxgloveView` at
its scheduled time, with the bag's own schema text.
"""
import sys
import time
from dataclasses import dataclass

import rclpy
import rclpy.duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from crane_twin.bag.rosbag2_meta import qos_offers
from crane_twin.errors import BagError, ConfigError
from crane_twin.nodes.msgtypes import message_class, valid_type_name
from crane_twin.report.analysis import open_input

CLOCK_TOPIC = "/clock"


# A reliable keep-last writer overwrites samples its readers have not yet
# acknowledged: a subscriber stalled for longer than depth / rate loses
# messages. 10 000 covers 2.5 s of four 1 kHz topics (at most ~16 MiB of Imu
# samples held).
REPLAY_HISTORY_DEPTH = 10_000


@dataclass(frozen=True)
class ReplayOptions:
    """How to replay.

    Attributes
    ----------
    rate : float
        Playback speed factor (2.0 = twice as fast) [-], > 0.
    start_offset_s : float
        Bag time skipped at the start [s], ≥ 0.
    loop : bool
        Start over at the end, until interrupted.
    clock_hz : float
        ``/clock`` rate in bag time [Hz]; 0 publishes ``/clock`` before every message.
    topics : tuple of str
        Topics to replay; empty = all.
    wait_for_subscribers_s : float
        Before playing, wait up to this long [s] for every publisher to have a
        subscriber (0 = do not wait).
    """

    rate: float = 1.0
    start_offset_s: float = 0.0
    loop: bool = False
    clock_hz: float = 100.0
    topics: tuple = ()
    wait_for_subscribers_s: float = 0.0

    def __post_init__(self):
        if not self.rate > 0:
            raise ConfigError(f"--rate must be > 0, got {self.rate}")
        if self.start_offset_s < 0:
            raise ConfigError(f"--start-offset must be ≥ 0 s, got {self.start_offset_s}")
        if self.clock_hz < 0:
            raise ConfigError(f"--clock-hz must be ≥ 0, got {self.clock_hz}")


class ReplayNode(Node):
    """Publishes one bag's messages; call ``play()`` from the main thread.

    Parameters
    ----------
    bag_path : path-like
        Bare ``.mcap`` or rosbag2 directory.
    options : ReplayOptions
    """

    def __init__(self, bag_path, options=ReplayOptions(), view=None):
        super().__init__("replay")
        self.bag_path = bag_path
        self.options = options
        self.reader = open_input(bag_path)
        available = self.reader.topics()
        wanted = list(options.topics) or [t for t in available if t != CLOCK_TOPIC]
        unknown = [t for t in wanted if t not in available]
        if unknown:
            raise BagError(f"topic(s) {', '.join(unknown)} not in {bag_path}; the bag has: "
                           f"{', '.join(sorted(available)) or '(no topics)'}")
        self.topic_publishers = {}
        #: Topics of a valid type whose Python interface is missing here (tf2_msgs in a
        #: pip-only set-up): {topic: type}; left out with a note, still served to a viewer.
        self.unpublishable = {}
        for topic in wanted:
            try:
                cls = message_class(available[topic])
            except BagError as error:
                if options.topics:  # asked for by name: an error
                    raise
                if valid_type_name(available[topic]):
                    self.unpublishable[topic] = available[topic]
                else:
                    # The bag names the type: one that cannot be trusted is an
                    # unsupported topic, not the end of the replay.
                    self.reader.warnings.append(f"{topic} not replayed: {error}")
                continue
            self.topic_publishers[topic] = self.create_publisher(cls, topic, self.recorded_qos(topic))
        # Only topics of a trusted type are replayed or viewed.
        wanted = [t for t in wanted if t in self.topic_publishers or t in self.unpublishable]
        if not self.topic_publishers and view is None:
            raise BagError(f"no topic of {bag_path} can be replayed: "
                           + "; ".join(w for w in self.reader.warnings if " not replayed: " in w))
        self.view = view
        self.played_topics = list(wanted)  # published and/or viewed
        self._derived_tf = None
        if view is not None:
            for t in wanted:
                view.add_topic(t, available[t], latched=self._latched(t), schema_text=self.reader.schema_text(t))
            self._derived_tf = self._derive_tf(view, available, wanted)
        self.clock_publisher = self.create_publisher(Clock, CLOCK_TOPIC, 10)
        self.published = 0
        self.lateness_sum_s = 0.0  # sum over messages of (publish call - scheduled time) [s]
        self.interrupted = False

    def _derive_tf(self, view, available, wanted):
        """A bag of ours without /tf (older, or derive_tf off): the viewer gets TF from its joint states."""
        from crane_twin.bag.encode import TF_MESSAGE
        from crane_twin.view.tf import TF_STATIC_TOPIC, TF_TOPIC, tf_source_from_metadata

        if TF_TOPIC in available or "/crane/joint_states" not in wanted or not self.reader.crane_twin:
            return None
        source = tf_source_from_metadata(self.reader.crane_twin)
        if source is not None:
            view.add_topic(TF_STATIC_TOPIC, TF_MESSAGE, latched=True)
            view.add_topic(TF_TOPIC, TF_MESSAGE)
            view.log(TF_STATIC_TOPIC, source.static_message(0), 0)
        return source

    def _view_tf(self, data):
        from crane_twin.bag.decode import decode_joint_state
        from crane_twin.errors import BagError

        try:
            stamp, names, position = decode_joint_state(data)
        except BagError:
            return
        order = self._derived_tf.order_of(names)
        if order is not None:
            self.view.log("/tf", self._derived_tf.moving_messages([stamp], position[order][None])[0], stamp)

    def _latched(self, topic):
        offers, _problem = qos_offers(self.reader.channel_metadata(topic).get("offered_qos_profiles", ""))
        return bool(offers) and all(o.get("durability") == "transient_local" for o in offers)

    def recorded_qos(self, topic):
        """The QoS to publish ``topic`` with: as rosbag2's play does, the
        reliability and durability its recorded publishers offered (so a
        latched topic stays latched), reliable and volatile if the bag does
        not say; a deep keep-last history so bursts are not dropped. Profiles
        that cannot be used, for whatever reason, are replaced with a warning."""
        text = self.reader.channel_metadata(topic).get("offered_qos_profiles", "")
        offers, problem = qos_offers(text)
        if problem is not None:
            shown = repr(text[:80]) + (f" ({len(text)} characters)" if len(text) > 80 else "")
            self.reader.warnings.append(f"{topic}: offered_qos_profiles {shown} {problem}; "
                                        "published reliable and volatile")
        qos = QoSProfile(depth=REPLAY_HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        if offers and all(o.get("reliability") == "best_effort" for o in offers):
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
        if offers and all(o.get("durability") == "transient_local" for o in offers):
            qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
        return qos

    @property
    def mean_lateness_s(self):
        """Mean delay of each publish call after the message's scheduled wall time [s]."""
        return self.lateness_sum_s / self.published if self.published else 0.0

    def wait_for_subscribers(self):
        """Wait (bounded) until each publisher has a subscriber; True if all do."""
        deadline = time.monotonic() + self.options.wait_for_subscribers_s
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in self.topic_publishers.values()):
                return True
            time.sleep(0.01)
        return False

    def _publish_clock(self, t_ns):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
        self.clock_publisher.publish(msg)

    def play_once(self):
        """One pass over the bag; returns the number of messages published."""
        opts = self.options
        wanted = self.topic_publishers
        first_ns = None
        start_wall = None
        next_clock_ns = None
        before = self.published
        clock_step_ns = int(1e9 / opts.clock_hz) if opts.clock_hz > 0 else 0
        view = self.view
        topics = self.played_topics if view is not None else list(wanted)
        for topic, _type, data, log_ns in self.reader.messages(topics):
            if first_ns is None:
                first_ns = log_ns
            bag_ns = log_ns - first_ns - int(opts.start_offset_s * 1e9)
            if bag_ns < 0:
                continue
            if start_wall is None:
                start_wall = time.perf_counter()
                self._publish_clock(log_ns)
                next_clock_ns = log_ns + clock_step_ns
            target = start_wall + bag_ns * 1e-9 / opts.rate
            delay = target - time.perf_counter()
            if delay > 0:
                # Spin-waiting the last fraction of a ms was tried: it did not
                # improve the arrival timing measured by a subscriber (the DDS
                # publish after a sleep costs 0.1-1.5 ms either way) and
                # costs a core.
                time.sleep(delay)
            if not self.context.ok():
                # rclpy's SIGINT handler shut the context down: stop cleanly.
                raise ExternalShutdownException()
            if clock_step_ns == 0:
                self._publish_clock(log_ns)
            else:
                while next_clock_ns <= log_ns:
                    self._publish_clock(next_clock_ns)
                    next_clock_ns += clock_step_ns
            self.lateness_sum_s += time.perf_counter() - target
            if view is not None:
                view.log(topic, data, log_ns)
                view.broadcast_time(log_ns)
                if self._derived_tf is not None and topic == "/crane/joint_states":
                    self._view_tf(data)
            if topic in wanted:
                wanted[topic].publish(bytes(data))
                self.published += 1
        return self.published - before

    def play(self):
        """Play once, or until interrupted with ``loop``; returns messages published."""
        if self.options.wait_for_subscribers_s > 0 and not self.wait_for_subscribers():
            lonely = [t for t, p in self.topic_publishers.items() if p.get_subscription_count() == 0]
            self.get_logger().warning(f"no subscriber after {self.options.wait_for_subscribers_s} s on: "
                                      f"{', '.join(lonely)}; playing anyway")
        while True:
            if self.play_once() == 0:
                raise BagError(f"{self.bag_path}: no message to replay after the start offset "
                               f"of {self.options.start_offset_s} s")
            if not self.options.loop:
                self.flush()
                return self.published

    def flush(self, timeout_s=2.0):
        """Wait (bounded) until reliable subscribers acknowledged every message,
        so that ending the process right after the last one does not drop it."""
        deadline = rclpy.duration.Duration(seconds=timeout_s)
        for publisher in (*self.topic_publishers.values(), self.clock_publisher):
            publisher.wait_for_all_acked(deadline)


def run(bag_path, options, ros_args=None, view_port=None):
    """Init rclpy, replay, shut down (the node ``main()`` of the style guide).

    ``view_port``: also serve the replay to Foxglove on this port (None: no viewer).

    Returns
    -------
    ReplayNode
        After playing, with ``published`` and ``reader.warnings``.
    """
    view = None
    if view_port is not None:
        from crane_twin.view.server import FoxgloveView
        view = FoxgloveView(port=view_port)
    rclpy.init(args=ros_args)
    node = None
    try:
        node = ReplayNode(bag_path, options, view=view)
        if view is not None:
            view.start()  # with every channel of the bag
            print(f"crane-twin replay: Foxglove: open {view.url} (Foxglove WebSocket), layout "
                  "foxglove/crane_twin.json", file=sys.stderr, flush=True)
        node.play()
        return node
    except (KeyboardInterrupt, ExternalShutdownException):
        if node is not None:
            node.interrupted = True
        return node
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        if view is not None:
            view.close()
