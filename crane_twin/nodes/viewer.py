"""Viewer node: the run's topics, live, to Foxglove over its WebSocket protocol.

A bridge, as foxglove_bridge is one, but in the pip-only set-up too: raw
(serialized) subscriptions to the twin's topics, each message passed on
unchanged to a :class:`crane_twin.view.server.FoxgloveView` channel
(``ros2msg`` schema, ``cdr``), stamped with its header stamp (simulation
time) and ``/clock`` broadcast as the server's time. Where no live ``/tf``
exists (no ``tf2_msgs``: ``derive_tf`` auto), ``/tf`` and ``/tf_static`` are
computed from ``/crane/joint_states`` exactly as the recorder writes them
into the bag (:class:`crane_twin.view.tf.TfSource`), so Foxglove's 3D panel
shows the crane (``/robot_description`` + TF) either way.

The viewer never slows the run: it is no flow-control consumer, and its
stream subscriptions are best effort (a reliable publisher does not wait for
a best-effort reader), taken in batches by a :class:`crane_twin.nodes.flow.Poller`.
Nor does it weaken the run's no-loss start: the simulator starts once each
stream publisher's DDS matched count reaches the number of its consumers'
subscriptions, and a viewer subscription matched early could stand in for a
consumer's not yet matched. With ``after_progress`` (``crane-twin run`` sets
it to the recorder) the viewer subscribes to the streams only once that
consumer acknowledged data, i.e. after the simulator's start; the latched
topics (robot model, static TF, trajectory, report) at once.
Open ``ws://127.0.0.1:8765`` in Foxglove (Open connection -> Foxglove
WebSocket) with the layout ``foxglove/crane_twin.json``.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from crane_twin.bag.decode import decode_joint_state
from crane_twin.bag.encode import TF_MESSAGE
from crane_twin.cases import CASE_NAMES, DEFAULT_CASE
from crane_twin.errors import ConfigError
from crane_twin.nodes.flow import Poller, cdr_stamp_ns, progress_topic
from crane_twin.nodes.guard import declare_guard
from crane_twin.nodes.msgtypes import message_class
from crane_twin.nodes.params import ParameterSet, check_choice
from crane_twin.nodes.qos import PROGRESS_QOS
from crane_twin.nodes.recorder import (
    DERIVE_TF,
    JOINT_STATES,
    LATCHED_SUB_QOS,
    LATCHED_TOPICS,
    LIVE_TF_TOPICS,
    RUN_TOPICS,
)
from crane_twin.nodes.runtime import reject_undeclared_parameters
from crane_twin.robot.frames import LOAD_TOPICS
from crane_twin.view.server import DEFAULT_PORT, FoxgloveView
from crane_twin.view.tf import TF_STATIC_TOPIC, TF_TOPIC, tf2_msgs_available

__all__ = ["ViewerNode", "main", "VIEW_TOPICS", "STAMPED_TYPES"]

#: What the viewer serves by default: every topic of the run but /clock (it becomes the server's time)
#: and the loads topics (7 x 200 Hz: recorded, not forwarded, so the viewer's CPU stays what it was).
VIEW_TOPICS = [t for t in RUN_TOPICS if t != "/clock" and t not in LOAD_TOPICS]
#: Types whose serialized form starts with a header stamp (the log time sent with them).
STAMPED_TYPES = frozenset({"sensor_msgs/msg/Imu", "sensor_msgs/msg/JointState", "geometry_msgs/msg/Vector3Stamped",
                           "diagnostic_msgs/msg/DiagnosticArray", "trajectory_msgs/msg/JointTrajectory"})
#: Stream subscriptions: best effort (never slows a reliable publisher), a deep history for bursts.
VIEW_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)


class ViewerNode(Node):
    """Serve the twin's topics to Foxglove (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("viewer", **kwargs)
        ps = ParameterSet(self)
        self.port = ps.declare("port", DEFAULT_PORT, "TCP port of the Foxglove WebSocket server; 0: any free "
                               "port", int_range=(0, 65535))
        self.host = ps.declare("host", "127.0.0.1", "address to listen on (127.0.0.1: this machine only)")
        self.topic_list = [t for t in ps.declare("topics", VIEW_TOPICS, "topics to serve") if t]
        self.case = ps.declare("case", DEFAULT_CASE, "load case, for the TF derived from the joint states",
                               check=lambda n, v: check_choice(n, v, CASE_NAMES))
        self.crane_config = ps.declare("crane_config", "", "crane parameter file, for the derived TF")
        self.derive_tf = ps.declare("derive_tf", "auto", "serve /tf and /tf_static computed from "
                                    "/crane/joint_states: auto (when tf2_msgs is not importable), on, off",
                                    check=lambda n, v: check_choice(n, v, DERIVE_TF))
        self.poll_period_s = ps.declare("poll_period_s", 0.01, "how often queued messages are taken [s of wall "
                                        "time]", float_range=(0.0005, 1.0))
        self.after_progress = ps.declare("after_progress", "", "subscribe to the streams only once this "
                                         "consumer (e.g. recorder) acknowledged data; '': at once")
        # Publishes nothing of its own; the guard still stops it when a younger run claims the domain.
        self.guard = declare_guard(self, ps, [])
        reject_undeclared_parameters(self)
        derive = self.derive_tf == "on" or (self.derive_tf == "auto" and not tf2_msgs_available())
        if derive:
            self.topic_list = [t for t in self.topic_list if t not in LIVE_TF_TOPICS]
        self.view = FoxgloveView(self.host, self.port)
        self.clock_ns = 0
        self.served = 0
        self._poller = Poller(self, self.poll_period_s, after=self._after_pass)
        self._start_streams = False
        self._streams = []
        for topic in self.topic_list:
            type_name = RUN_TOPICS.get(topic) or LIVE_TF_TOPICS.get(topic)
            if type_name is None:
                continue  # a topic of unknown type: not ours to guess
            self.view.add_topic(topic, type_name, latched=topic in LATCHED_TOPICS)
            if topic in LATCHED_TOPICS:
                self._serve(topic, type_name)
            else:
                self._streams.append((topic, type_name))
        self._streams_pending = bool(self.after_progress)
        if self._streams_pending:
            time_type = message_class("builtin_interfaces/msg/Time", ConfigError, "view")
            self._poller.subscribe(time_type, progress_topic(self.after_progress),
                                   self._on_progress, PROGRESS_QOS)
        else:
            self._serve_streams()
        self._tf = self._tf_source() if derive else None
        self._pending = ([], [])  # stamps, joint positions, for the derived /tf
        self.view.start()  # every channel exists: a client gets them all in its first advertisement
        self._poller.start()
        self.get_logger().info(f"Foxglove: open {self.view.url} (Foxglove WebSocket), layout "
                               f"foxglove/crane_twin.json; serving {len(self.view.topics)} topics"
                               f"{', /tf derived from the joint states' if derive else ''}")

    def _tf_source(self):
        from crane_twin.model.parameters import load_parameters
        from crane_twin.view.tf import TfSource
        source = TfSource(load_parameters(self.crane_config or None), self.case)
        self.view.add_topic(TF_STATIC_TOPIC, TF_MESSAGE, latched=True)
        self.view.add_topic(TF_TOPIC, TF_MESSAGE)
        self.view.log(TF_STATIC_TOPIC, source.static_message(0), 0)
        return source

    def _serve_streams(self):
        for topic, type_name in self._streams:
            self._serve(topic, type_name)
        self._poller.subscribe(message_class("rosgraph_msgs/msg/Clock", ConfigError, "view"), "/clock", self._on_clock, VIEW_QOS)

    def _on_progress(self, data, _info):
        if self._streams_pending and cdr_stamp_ns(data) > 0:
            self._streams_pending = False
            self._start_streams = True

    def _serve(self, topic, type_name):
        latched = topic in LATCHED_TOPICS
        stamped = type_name in STAMPED_TYPES
        joint_states = topic == JOINT_STATES
        view = self.view

        def forward(data, _info):
            stamp = cdr_stamp_ns(data) if stamped else self.clock_ns
            view.log(topic, data, stamp)
            self.served += 1
            if joint_states and self._tf is not None:
                stamp_ns, names, position = decode_joint_state(data)
                order = self._tf.order_of(names)
                if order is not None:
                    self._pending[0].append(stamp_ns)
                    self._pending[1].append(position[order])

        self._poller.subscribe(message_class(type_name, ConfigError, "view"), topic, forward,
                               LATCHED_SUB_QOS if latched else VIEW_QOS)

    def _on_clock(self, data, _info):
        self.clock_ns = cdr_stamp_ns(data)

    def _after_pass(self):
        if self._start_streams:  # (not inside the pass's loop over the subscriptions)
            self._start_streams = False
            self._serve_streams()
            self.get_logger().info(f"{self.after_progress} acknowledged data: serving the streams")
        stamps, rows = self._pending
        if rows:
            for stamp, data in zip(stamps, self._tf.moving_messages(stamps, np.array(rows))):
                self.view.log(TF_TOPIC, data, stamp)
            self._pending = ([], [])
        if self.clock_ns:
            self.view.broadcast_time(self.clock_ns)

    def shutdown(self):
        """Stop taking messages, then the server."""
        self._poller.stop()
        self.view.close()


def main(args=None):
    from crane_twin.nodes.runtime import run_node
    raise SystemExit(run_node(ViewerNode, "viewer", args))


if __name__ == "__main__":
    main()
