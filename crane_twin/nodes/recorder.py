"""Recorder node: raw subscriptions to every topic of the run, one MCAP in rosbag2's layout.

Messages are taken serialized (``raw=True``) and written unchanged through
:class:`crane_twin.bag.BagWriter` (profile ``ros2``, ``ros2msg`` schemas,
``cdr``, ``offered_qos_profiles`` of the publishers per channel, the
rosbag2 metadata record, and our ``crane_twin`` record: case, full
parameter set, package version). Publish time is the DDS source timestamp.
Log time (parameter ``log_time``): ``clock``, the latest ``/clock`` the
recorder has taken (simulation time, what ``ros2 bag record
--use-sim-time`` stamps; 0 before the first), read from the ``/clock``
messages it records, which each poller pass takes before the other topics;
``node``, the node's own clock (wall time, or simulation time with
``use_sim_time``). Why not ``use_sim_time``: rclpy's time source takes
``/clock`` through the executor, a wake-up per message (100 per second of
simulation), which cost the recorder ~0.4 CPU-s per 14 s run here, a sixth
of its CPU after the other cuts.

Topics: the ``topics`` list (types of the twin's own topics are known; any
other is looked up in the graph), plus, with ``discover: true``, every
topic that appears in the graph and does not match ``exclude``.

TF: every bag holds ``/robot_description``, ``/tf_static`` and ``/tf``.
Where ``tf2_msgs`` is importable the simulator publishes live TF and it is
recorded like any topic; otherwise (parameter ``derive_tf`` = ``auto``, a
pip-only set-up) the recorder computes them from the ``/crane/joint_states``
it records (:class:`crane_twin.nodes.tfrecord.JointStateTf`), one ``/tf``
message per sample.

Progress (:mod:`crane_twin.nodes.flow`): the smallest header stamp reached
over ``progress_topics`` is acknowledged on ``/crane/_progress/recorder``;
with ``end_time_s > 0`` the node finishes by itself once every progress
topic reached the end and every ``wait_for_topics`` topic delivered a
message (plus ``linger_s`` of wall time for stragglers). SIGINT/SIGTERM
close the file properly; a SIGKILL leaves the finished chunks, which
:func:`crane_twin.bag.recover_bag` gets back.
"""
from __future__ import annotations

import re
import sys
import time
from pathlib import Path

from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from crane_twin.bag import BagWriter, qos_profiles_yaml
from crane_twin.cases import CASE_NAMES, DEFAULT_CASE
from crane_twin.constants import LOCATIONS
from crane_twin.errors import ConfigError
from crane_twin.nodes.convert import NS
from crane_twin.nodes.flow import Poller, ProgressPublisher, cdr_stamp_ns, progress_topic
from crane_twin.nodes.guard import declare_guard
from crane_twin.nodes.msgtypes import message_class
from crane_twin.nodes.params import ParameterSet, check_choice
from crane_twin.nodes.qos import STREAM_QOS
from crane_twin.nodes.runtime import reject_undeclared_parameters
from crane_twin.robot.frames import LOAD_TOPICS
from crane_twin.safeyaml import load_yaml_file
from crane_twin.share import share_file
from crane_twin.view.tf import TF_STATIC_TOPIC, TF_TOPIC, tf2_msgs_available

__all__ = ["RecorderNode", "main", "RUN_TOPICS", "LATCHED_TOPICS"]

_LOCS = LOCATIONS
#: The twin's topics and their types.
RUN_TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/crane/drive_setpoints": "trajectory_msgs/msg/JointTrajectory",
    "/crane/joint_states": "sensor_msgs/msg/JointState",
    **{f"/crane/{loc}/imu": "sensor_msgs/msg/Imu" for loc in _LOCS},
    "/crane/comfort": "diagnostic_msgs/msg/DiagnosticArray",
    "/crane/comfort/report": "std_msgs/msg/String",
    **{f"/crane/comfort/weighted/{loc}": "geometry_msgs/msg/Vector3Stamped" for loc in _LOCS},
    **{f"/crane/comfort/running_rms/{loc}": "geometry_msgs/msg/Vector3Stamped" for loc in _LOCS},
    "/robot_description": "std_msgs/msg/String",
    "/crane/markers": "visualization_msgs/msg/MarkerArray",
    # each crane link's wrench at its joint (crane_twin.robot.frames.LOAD_TOPICS), at the loads rate
    **dict.fromkeys(LOAD_TOPICS, "geometry_msgs/msg/WrenchStamped"),
}
#: Live TF, published by the simulator where tf2_msgs is importable.
LIVE_TF_TOPICS = {TF_STATIC_TOPIC: "tf2_msgs/msg/TFMessage", TF_TOPIC: "tf2_msgs/msg/TFMessage"}
if tf2_msgs_available():
    RUN_TOPICS.update(LIVE_TF_TOPICS)
#: Topics published transient-local (subscribed likewise, so a late recorder still gets them).
LATCHED_TOPICS = ("/crane/drive_setpoints", "/crane/comfort/report", "/robot_description", TF_STATIC_TOPIC)
JOINT_STATES = "/crane/joint_states"
DERIVE_TF = ("auto", "on", "off")
LOG_TIMES = ("clock", "node")
#: Period of the look for new publishers and topics [s of wall time].
DISCOVER_S = 0.5
CLOCK = "/clock"
#: Streams whose header stamps measure the recorder's progress.
PROGRESS_TOPICS = ["/clock", "/crane/joint_states", *[f"/crane/{loc}/imu" for loc in _LOCS],
                   *[f"/crane/comfort/weighted/{loc}" for loc in _LOCS]]
LATCHED_SUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


class RecorderNode(Node):
    """Record the run's topics to one MCAP (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        ps = ParameterSet(self)
        self.output = ps.declare("output", "run.mcap", "MCAP file to write (its directory is created)")
        self.topic_list = [t for t in ps.declare("topics", list(RUN_TOPICS), "topics to record") if t]
        self.discover = ps.declare("discover", False, "also record every topic that appears in the graph")
        self.exclude = ps.declare("exclude", r"/_|^/rosout$|^/parameter_events$",
                                  "regular expression of topics never recorded (default: hidden topics, "
                                  "whose name has a token starting with _, and rclpy's own)")
        self.progress_topics = [t for t in ps.declare("progress_topics", PROGRESS_TOPICS,
                                                      "stamped streams that measure progress") if t]
        self.end_time_s = ps.declare("end_time_s", 0.0, "finish when every progress topic reached this "
                                     "stamp [s]; 0: record until stopped", float_range=(0.0, 1e6))
        self.wait_for_topics = [t for t in ps.declare("wait_for_topics", ["/crane/comfort/report"],
                                                      "topics that must deliver a message before finishing "
                                                      "(if they have a publisher)") if t]
        self.linger_s = ps.declare("linger_s", 0.3, "wall time to keep recording after the end [s]",
                                   float_range=(0.0, 60.0))
        self.poll_period_s = ps.declare("poll_period_s", 0.02, "how often queued messages are taken [s of wall "
                                        "time] (crane_twin.nodes.flow.Poller)", float_range=(0.0005, 1.0))
        self.case = ps.declare("case", DEFAULT_CASE, "load case, for the metadata record",
                               check=lambda n, v: check_choice(n, v, CASE_NAMES))
        self.crane_config = ps.declare("crane_config", "", "crane parameter file, for the metadata record")
        self.parameter_files = [f for f in ps.declare("parameter_files", [""], "node parameter files of "
                                                      "the run, copied into the metadata record") if f]
        self.log_time = ps.declare("log_time", "clock", "log time of the messages: clock (the latest /clock "
                                   "recorded, simulation time; the node's clock if /clock is not recorded) or "
                                   "node (the node's clock: wall time, or simulation time with use_sim_time)",
                                   check=lambda n, v: check_choice(n, v, LOG_TIMES))
        self.derive_tf = ps.declare("derive_tf", "auto", "write /tf and /tf_static computed from "
                                    "/crane/joint_states: auto (when tf2_msgs is not importable, so no live "
                                    "TF exists), on, off", check=lambda n, v: check_choice(n, v, DERIVE_TF))
        self.guard = declare_guard(self, ps, [progress_topic(self.get_name())])
        reject_undeclared_parameters(self)
        try:
            self._exclude = re.compile(self.exclude)
        except re.error as error:
            raise ConfigError(f"parameter 'exclude' = {self.exclude!r}: not a regular expression ({error})") from None
        if not self.output.endswith(".mcap"):
            raise ConfigError(f"parameter 'output' = {self.output!r}: must end in .mcap")

        crane_file = Path(self.crane_config) if self.crane_config else share_file("config/crane.yaml")
        try:
            # The file as written (values with their units and sources). Read as
            # YAML, not through load_parameters, so that the recorder does not
            # load the compiled model at start-up; the simulator validates it.
            crane = load_yaml_file(crane_file, error=ConfigError, what="crane parameter file")
        except ConfigError as error:
            raise ConfigError(f"parameter 'crane_config': cannot read {crane_file}: {error}") from None
        node_params = {}
        for f in self.parameter_files:
            try:
                node_params[f] = load_yaml_file(f, error=ConfigError, what="ROS parameter file")
            except ConfigError as error:
                raise ConfigError(f"parameter 'parameter_files': cannot read {f}: {error}") from None
        metadata = {"case": self.case, "parameters": {"crane": crane, "crane_file": str(crane_file),
                                                     "nodes": node_params},
                    # The files' order (later ones override earlier ones): the record's
                    # JSON sorts the keys of parameters.nodes.
                    "recorder": {"topics": self.topic_list, "end_time_s": self.end_time_s,
                                 "parameter_files": self.parameter_files}}
        # TF is derived from the joint states this recorder records: without them
        # (a recorder of foreign topics only) there is nothing to derive it from.
        derive = JOINT_STATES in self.topic_list and (
            self.derive_tf == "on" or (self.derive_tf == "auto" and not tf2_msgs_available()))
        if derive:
            # Our own /tf: the live topics (if listed) are not subscribed, so one writer per topic.
            self.topic_list = [t for t in self.topic_list if t not in LIVE_TF_TOPICS]
        metadata["recorder"]["tf"] = "derived from /crane/joint_states" if derive else "as published"
        self.bag = BagWriter(self.output, metadata)
        self._tf = self._joint_state_tf() if derive else None
        try:
            self._start_recording()
        except BaseException:
            # E.g. SIGTERM during start-up: rclpy's handler shut the context
            # down, so the next create_subscription raises RCLError ("context
            # is not valid"). No node is returned for run_node to shut down:
            # close the bag here, so that a signal leaves a finished file.
            poller = getattr(self, "_poller", None)
            if poller is not None:
                poller.stop()
            self.bag.close()
            print(f"[recorder] stopped while starting; closed {self.output}: "
                  f"{sum(self.bag.message_counts.values())} messages", file=sys.stderr, flush=True)
            raise

    def _start_recording(self):
        """Subscriptions, progress, timers and the poller (the bag is open)."""
        self._wall = RosClock(clock_type=ClockType.STEADY_TIME)
        self._subs = {}
        self._types = {}
        self._last = {}
        self._seen = set()
        self._poller = Poller(self, self.poll_period_s, after=self._flush_tf, ready=lambda: self.guard.ready)
        #: Log time from the recorded /clock [ns] (None: the node's clock).
        self._clock_ns = 0 if self.log_time == "clock" and CLOCK in self.topic_list else None
        # /clock first: each pass takes it before the other topics, so their
        # messages get the newest simulation time (RUN_TOPICS lists it first).
        for topic in sorted(self.topic_list, key=lambda t: t != CLOCK):
            if topic in RUN_TOPICS:
                self._subscribe(topic, RUN_TOPICS[topic])
        self.progress = ProgressPublisher(self)
        # Every pass of the poller (which runs once the domain guard has settled): the
        # progress (0 at first, which the simulator waits for; a held-back value once
        # the minimum interval allows) and the end (linger_s after the last stamp),
        # which needs no message to arrive.
        self._poller.every_pass += [self._acknowledge, self._check_done]
        # Rare: topics whose publishers appear late; every executor wake-up costs
        # ~0.5 ms of CPU per node of the process.
        self.create_timer(DISCOVER_S, self._locked(self._discover), clock=self._wall)
        self.create_timer(1.0, self._locked(self.bag.flush), clock=self._wall)
        self.finished = False
        #: It finishes by itself (end_time_s): a container of several nodes waits for it.
        self.has_end = self.end_time_s > 0
        self._done_at = None
        self.exit_code = 0
        self._poller.start()
        self.get_logger().info(f"recording {sorted(self._subs)} to {self.output}")

    def _locked(self, call):
        """``call`` holding the poller's lock: the poller's thread writes the bag and the progress."""
        def locked():
            with self._poller.lock:
                call()
        return locked

    # ------------------------------------------------------------ subscriptions
    def _discover(self):
        """Subscribe to listed topics of unknown type (and any topic, with discover) once the graph shows
        them; declare a channel as soon as its publishers are known, before their messages flow (the
        schema look-up takes a few ms per type, which would otherwise stall the first messages)."""
        for topic in self._subs:
            if topic not in self._seen and self.count_publishers(topic) > 0:
                self._add_channel(topic)
        pending = [t for t in self.topic_list if t not in self._subs]
        if pending or self.discover:
            for topic, types in self.get_topic_names_and_types():
                wanted = topic in pending or (self.discover and not self._exclude.search(topic))
                if wanted and topic not in self._subs and types:
                    self._subscribe(topic, types[0])

    def _subscribe(self, topic, type_name):
        latched = topic in LATCHED_TOPICS
        if topic not in RUN_TOPICS:
            offered = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
            latched = bool(offered) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
        qos = LATCHED_SUB_QOS if latched else STREAM_QOS
        if topic not in RUN_TOPICS:
            if any(q.reliability == ReliabilityPolicy.BEST_EFFORT
                   for q in (i.qos_profile for i in self.get_publishers_info_by_topic(topic))):
                qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
        self._types[topic] = type_name
        stamped = topic in self.progress_topics
        derive = self._tf.add if topic == JOINT_STATES and self._tf is not None else None

        def write(taken):
            # All a pass took of this topic at once: one clock reading (the
            # messages were taken within microseconds of each other) and one
            # bag call, where per message rclpy's clock cost 3.3 µs and the
            # bag's bookkeeping ~1 µs (write 5.5-7.2, write_many 4.8-6.3 µs).
            if topic not in self._seen:
                self._add_channel(topic)
            if self._clock_ns is None:
                log_ns = self.get_clock().now().nanoseconds
            elif topic == CLOCK:
                # Each /clock message at its own time, as rclpy's time source would have
                # set the clock to it the moment it arrived; the others at the newest.
                for data, info in taken:
                    self._clock_ns = max(self._clock_ns, cdr_stamp_ns(data))
                    self.bag.write(topic, data, self._clock_ns, info["source_timestamp"])
                self._last[topic] = cdr_stamp_ns(taken[-1][0])
                return
            else:
                log_ns = self._clock_ns
            self.bag.write_many(topic, [data for data, _ in taken], log_ns,
                                [info["source_timestamp"] for _, info in taken])
            if stamped:
                self._last[topic] = cdr_stamp_ns(taken[-1][0])
            if derive is not None:
                for data, _ in taken:
                    derive(data, log_ns)

        self._subs[topic] = self._poller.subscribe(message_class(type_name, ConfigError, "record"), topic, write, qos, raw=True,
                                                   batch=True)

    def _add_channel(self, topic):
        # The publishers' offered profiles, as rosbag2 stores them (known once a message arrived;
        # none known: "[]", as rosbag2 stores it, rather than an invented default).
        offered = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
        self.bag.add_topic(topic, self._types[topic], qos_profiles_yaml(offered))
        self._seen.add(topic)

    def _joint_state_tf(self):
        from crane_twin.model.parameters import load_parameters
        from crane_twin.nodes.tfrecord import JointStateTf
        from crane_twin.view.tf import TfSource
        return JointStateTf(self.bag, TfSource(load_parameters(self.crane_config or None), self.case))

    # ------------------------------------------------------------ progress and the end
    def _progress_ns(self):
        """Smallest stamp reached over the progress topics that have data or a publisher."""
        values = []
        for topic in self.progress_topics:
            if topic in self._last:
                values.append(self._last[topic])
            elif topic in self._subs and self._subs[topic].get_publisher_count() > 0:
                values.append(0)
        return min(values) if values else 0

    def _flush_tf(self):
        """After a pass that took messages: their /tf, before the pass acknowledges them."""
        if self._tf is not None:
            self._tf.flush()

    def _acknowledge(self):
        self.progress.publish(self._progress_ns())

    def _check_done(self):
        if self.end_time_s <= 0 or self.finished:
            return
        if self._done_at is None:
            end = int(round(self.end_time_s * NS))
            if not self._last or self._progress_ns() < end:
                return
            for topic in self.wait_for_topics:
                sub = self._subs.get(topic)
                if sub is not None and sub.get_publisher_count() > 0 and topic not in self._seen:
                    return
            self._done_at = time.monotonic()
        elif time.monotonic() - self._done_at >= self.linger_s:
            self.finished = True
            self._poller.wake()  # run_node checks `finished` when the executor wakes

    def shutdown(self):
        """Close the bag (also after SIGINT/SIGTERM): summary, indexes, metadata."""
        self._poller.stop()
        if self._tf is not None:
            with self._poller.lock:
                self._tf.flush()
        self.bag.close()
        counts = self.bag.message_counts
        text = f"closed {self.output}: {sum(counts.values())} messages {counts}"
        if self.context.ok():
            self.get_logger().info(text)
        else:  # after SIGINT: rosout is gone with the context
            print(f"[recorder] {text}", file=sys.stderr, flush=True)


def main(args=None):
    from crane_twin.nodes.runtime import run_node
    raise SystemExit(run_node(RecorderNode, "recorder", args))


if __name__ == "__main__":
    main()
