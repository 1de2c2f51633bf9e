"""Simulator node: the crane at 10 kHz, publishing ``/clock``, joint states and four Imu streams.

Determinism: simulation time comes from the integrator, never from message
arrival. By default the node waits (with a deadline) for the drive
trajectory on ``/crane/drive_setpoints`` (the trajectory node publishes the
whole cycle ahead of time, latched) and for its consumers, then integrates
with the same interpolator and decimators as ``crane-twin simulate``
(:class:`crane_twin.runtime.pipeline.TwinStream`). Later JointTrajectory
messages replace the rest of earlier ones (ros2_control's semantics; a zero
``header.stamp`` means "now", the current simulation time). With
``wait_for_setpoints: false`` it starts at once, holding the first knot.

Flow control (:mod:`crane_twin.nodes.flow`): the node never runs more than
``flow_window_s`` of simulation time ahead of the slowest consumer named in
``consumers``, and finishes once all have acknowledged the end.

Stepping: a thread of its own integrates and publishes block after block,
taking the consumers' acknowledgements (polled) before each; as fast as
possible the next block follows at once while they allow it, in real time
when the wall clock reaches its start (as a real-time Gazebo steps and then
waits). Simulation time then leads the wall clock by up to one block right
after a publication and trails it by the time one block takes just before
the next; the lag statistics record both extremes. Why a thread and not
executor callbacks: every wake-up of rclpy's executor costs ~0.5 ms of CPU
here, so a 1 ms timer alone took a third of a core, and a callback per
acknowledgement (~400 per second) a fifth; a sleeping thread wakes within
~0.1 ms at almost no cost. The executor keeps the setpoint subscription,
the parameter services and the watchdog; a lock keeps the setpoint
replacement and the integration apart.

Lock-step (``lockstep: true``, :mod:`crane_twin.nodes.lockstep`): every
joint state is a tick, and the stepping thread integrates no further until
the controller's answer to it is in.
"""
from __future__ import annotations

import gc
import json
import sys
import threading
import time

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory

from crane_twin.bag.encode import clock_template, joint_state_template
from crane_twin.cases import CASE_NAMES, DEFAULT_CASE, parse_case
from crane_twin.constants import LOCATIONS, STEP_NS
from crane_twin.cycle import RUN_DURATION_S
from crane_twin.errors import CraneTwinError
from crane_twin.model.loads import LOADS_DECIMATION
from crane_twin.nodes.convert import (
    NS,
    imu_template,
    publish_encoded,
    publish_serialized,
    trajectory_knots,
    wrench_template,
)
from crane_twin.nodes.flow import NodeThread, ProgressGate, publishers_matched, unheard_listeners
from crane_twin.nodes.guard import declare_guard
from crane_twin.nodes.lockstep import LockStep, lockstep_block_steps
from crane_twin.nodes.params import ParameterSet, check_choice, check_rate
from crane_twin.nodes.qos import SETPOINT_QOS, STREAM_QOS, overridable
from crane_twin.nodes.rtsched import (
    BUSY_CPU_SHARE,
    IDLE_CPU_SHARE,
    REAL_TIME_PRIORITY,
    allowed_cpus,
    busy_cpu,
    check_cpu_affinity,
    cpu_busy_shares,
    cpu_times,
    helper_priority,
    pin_threads,
    raise_threads,
    set_fifo,
)
from crane_twin.nodes.runtime import reject_undeclared_parameters
from crane_twin.nodes.visuals import TwinVisuals
from crane_twin.robot.frames import LOAD_TOPICS
from crane_twin.runtime.pipeline import STEP_RATE_HZ, TwinStream

__all__ = ["SimulatorNode", "main", "imu_topic", "IMU_FRAME"]

DT_NS = STEP_NS
#: Check interval of the start-up watchdog [s of wall time]; each wake-up of
#: rclpy's executor costs ~0.5 ms of CPU per node it holds, so not much more often.
WATCHDOG_S = 0.05
#: ... and of the stall watchdog once integrating: the stall timeout is seconds,
#: and the stepping thread's errors wake the executor by themselves (NodeThread).
RUNNING_WATCHDOG_S = 0.5


def imu_topic(location: str) -> str:
    return f"/crane/{location}/imu"


#: frame_id of each location's Imu messages (the sensor's frame).
IMU_FRAME = {loc: f"crane/{loc}" for loc in LOCATIONS}



#: As fast as possible: how far ahead of its slowest consumer [s of simulation time]; the
#: consumers take a batch every 20 ms of wall time, so it spans a few of their passes.
FAST_FLOW_WINDOW_S = 0.2
#: RK4 steps per block as fast as possible: 20 ms of simulation time (a block's fixed cost,
#: ~0.4 ms of Python per block, is then a tenth of its integration).
FAST_BLOCK_STEPS = 200
REAL_TIME_FLOW_WINDOW_S = 1.0
#: How soon a step blocked by flow control looks again [s of wall time].
RETRY_S = 0.001
#: RK4 steps per block in real time: simulation time leads the wall clock by
#: up to one block after a publication, so 2 ms keeps |sim - wall| well
#: inside 5 ms; a shorter block costs more CPU per simulated second.
REAL_TIME_BLOCK_STEPS = 20
#: In real time the consumers' acknowledgements are taken once per 50 ms of simulation time
#: rather than before every 2 ms block (a take per consumer, ~120 µs of CPU per look, against
#: a block's ~0.9 ms): the flow window they serve is 1 s. A blocked step takes them at every retry.
REAL_TIME_GATE_POLL_NS = 50_000_000
#: Longest sleep of the pacing thread before it looks at its stop flag [s]: a block is due
#: within 2 ms, so this only bounds a stop during a long wait (the start).
PACING_SLEEP_MAX_S = 0.05
#: Real time, ``share_busy_cpu``: how long the CPUs' load is sampled at the start [s of wall time]
#: (a busy loop shows as 100 % within a few scheduler ticks; the start waits this long).
BUSY_CPU_SAMPLE_S = 0.2
#: Python's GIL switch interval in real time [s] (default 0.005).
GIL_SWITCH_INTERVAL_S = 0.0005


class SimulatorNode(Node):
    """The crane simulator node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("simulator", **kwargs)
        ps = ParameterSet(self)
        self.case = ps.declare("case", DEFAULT_CASE, "load case Dx-Fy-dz-L (see `crane-twin cases`)",
                               check=lambda n, v: check_choice(n, v, CASE_NAMES),
                               constraints="one of the paper's 24 cases")
        self.crane_config = ps.declare("crane_config", "", "crane parameter file (config/crane.yaml format); "
                                       "empty: the package's config/crane.yaml")
        self.duration_s = ps.declare("duration_s", RUN_DURATION_S, "simulated time [s]; 0: run until stopped",
                                     float_range=(0.0, 1e6))
        self.accel_rate_hz = ps.declare("accel_rate_hz", 1000, "Imu rate [Hz], divides 10 kHz "
                                        "(anti-aliased before decimation)", check=check_rate)
        self.joint_rate_hz = ps.declare("joint_rate_hz", 100, "JointState rate [Hz], divides 10 kHz",
                                        check=check_rate)
        self.clock_rate_hz = ps.declare("clock_rate_hz", 100, "/clock rate [Hz], divides 10 kHz",
                                        check=check_rate)
        self.loads_rate_hz = ps.declare("loads_rate_hz", STEP_RATE_HZ // LOADS_DECIMATION,
                                        "/crane/loads/<joint> rate [Hz], divides 10 kHz (anti-aliased "
                                        "before decimation; docs/model.md says why 200 Hz)", check=check_rate)
        self.real_time = ps.declare("real_time", False, "pace simulation time to the wall clock")
        self.block_steps = ps.declare("block_steps", 0, "RK4 steps per published block; 0: "
                                      f"{FAST_BLOCK_STEPS} ({FAST_BLOCK_STEPS // 10} ms) as fast as possible, "
                                      f"{REAL_TIME_BLOCK_STEPS} ({REAL_TIME_BLOCK_STEPS // 10} ms) in real time",
                                      int_range=(0, 100_000))
        self.wait_for_setpoints = ps.declare("wait_for_setpoints", True, "wait for a trajectory on "
                                             "/crane/drive_setpoints before integrating")
        self.setpoint_timeout_s = ps.declare("setpoint_timeout_s", 30.0, "deadline for the first trajectory "
                                             "and for the consumers [s of wall time]", float_range=(0.1, 3600.0))
        lockstep = ps.declare("lockstep", False, "lock-step with a controller: after each /crane/joint_states "
                              "message stamped t, integrate no further until a JointTrajectory stamped >= t "
                              "(or zero) arrives on /crane/drive_setpoints; replaces wait_for_setpoints")
        lockstep_timeout_s = ps.declare("lockstep_timeout_s", 10.0, "lock-step: longest wait for one tick's "
                                        "answer [s of wall time]", float_range=(0.1, 3600.0))
        self.consumers = list(ps.declare("consumers", ["recorder", "comfort"], "node names whose "
                                         "/crane/_progress/<name> acknowledgements throttle the simulator; "
                                         "empty: no flow control"))
        self.wait_for_nodes = [n for n in ps.declare(
            "wait_for_nodes", [""], "node names (e.g. your controller) that must subscribe to one of the "
            "simulator's streams, matched by DDS, before it integrates, so they hear the run from its "
            "first block; empty: none") if n]
        self.flow_window_s = ps.declare("flow_window_s", 0.0, "how far the simulator may run ahead of "
                                        "its slowest consumer [s of simulation time]; 0: automatic "
                                        f"({FAST_FLOW_WINDOW_S:g} s as fast as possible, "
                                        f"{REAL_TIME_FLOW_WINDOW_S:g} s in real time)",
                                        read_only=False, float_range=(0.0, 10.0))
        self.stall_timeout_s = ps.declare("stall_timeout_s", 30.0, "error when a consumer acknowledges "
                                          "nothing for this long [s of wall time]", float_range=(0.1, 3600.0))
        var = {}
        for name, what in (("orientation_variance", "orientation [rad²]"),
                           ("angular_velocity_variance", "angular velocity [(rad/s)²]"),
                           ("linear_acceleration_variance", "linear acceleration [(m/s²)²]")):
            var[name] = ps.declare(name, 0.0, f"Imu {what} variance on the covariance diagonal "
                                   "(REP 145); negative: not provided (element 0 = -1)",
                                   read_only=False, float_range=(-1.0, 1e6))
        self.lag_file = ps.declare("lag_file", "", "write real-time lag statistics (JSON) here at the end")
        self.real_time_priority = ps.declare("real_time_priority", REAL_TIME_PRIORITY,
                                             "real time: SCHED_FIFO priority of the pacing thread (1-99), "
                                             "the process's other threads 5 below it (needs CAP_SYS_NICE "
                                             "or an rtprio limit, else a warning and normal scheduling); "
                                             "0: normal scheduling",
                                             int_range=(0, 99))
        self.cpu_affinity = list(ps.declare(
            "cpu_affinity", [-1], "real time: the CPUs the simulator's process runs on, every thread of it "
            "(beside a busy core, the busy one: the twin's SCHED_FIFO threads preempt it there and a "
            "controller keeps the other core); [-1]: any (see share_busy_cpu)", check=check_cpu_affinity))
        self.share_busy_cpu = ps.declare(
            "share_busy_cpu", True, "real time, with cpu_affinity [-1] and the pacing thread at SCHED_FIFO: when "
            f"at the start one CPU is taken by a CPU-bound process (>= {BUSY_CPU_SHARE:.0%} busy in both halves of "
            f"{BUSY_CPU_SAMPLE_S:g} s while another is <= {IDLE_CPU_SHARE:.0%}), the simulator's process runs on "
            "that CPU: its SCHED_FIFO threads then preempt that work, not a controller's, which keeps the other "
            "CPUs; false: any CPU")
        markers_rate_hz = ps.declare("markers_rate_hz", 30.0, "/crane/markers rate [Hz of simulation "
                                     "time]; 0: no markers", float_range=(0.0, 1000.0))
        marker_scale = ps.declare("marker_scale", 0.2, "acceleration arrows of /crane/markers [m per m/s²]",
                                  float_range=(0.0, 100.0))
        self.guard = declare_guard(self, ps, [*(imu_topic(loc) for loc in IMU_FRAME), "/crane/joint_states",
                                              "/crane/markers", "/clock", *LOAD_TOPICS])
        reject_undeclared_parameters(self)
        if self.consumers == [""]:
            self.consumers = []

        from crane_twin.model.parameters import load_parameters
        self.params = load_parameters(self.crane_config or None)
        self.stream = TwinStream(self.params, parse_case(self.case), STEP_RATE_HZ // self.accel_rate_hz,
                                 STEP_RATE_HZ // self.joint_rate_hz, STEP_RATE_HZ // self.loads_rate_hz)
        self.end_ns = int(round(self.duration_s * NS / DT_NS)) * DT_NS if self.duration_s > 0 else None
        if lockstep:
            self.block_steps = lockstep_block_steps(self.block_steps, self.joint_rate_hz, self.clock_rate_hz,
                                                    self.real_time)
            self.wait_for_setpoints = False  # the controller's answers are the setpoints
        if self.block_steps == 0:
            self.block_steps = REAL_TIME_BLOCK_STEPS if self.real_time else FAST_BLOCK_STEPS
        self._set_flow_window(self.flow_window_s)
        self._clock_period_ns = NS // self.clock_rate_hz
        self._next_clock_ns = self._clock_period_ns

        # Every stream is published as CDR bytes laid out once
        # (crane_twin.bag.encode.MessageTemplate, ~1 µs a message from numpy)
        # instead of message objects that rclpy converts field by field: 21
        # against 55 µs of CPU per Imu message on this machine.
        self._imu = []
        for loc in self.stream.locations:
            pub = self.create_publisher(Imu, imu_topic(loc), STREAM_QOS, qos_overriding_options=overridable())
            self._imu.append((loc, pub))
        self._imu_templates = self._make_imu_templates(var)
        self._joint_template = joint_state_template("", self.stream.coordinate_names)
        self._clock_template = clock_template()
        self._joint_pub = self.create_publisher(JointState, "/crane/joint_states", STREAM_QOS,
                                                qos_overriding_options=overridable())
        self._clock_pub = self.create_publisher(Clock, "/clock", STREAM_QOS, qos_overriding_options=overridable())
        # Each crane link's wrench at its joint, in the link's frame (crane_twin.robot.frames.LOAD_TOPICS).
        self._loads = [(self.create_publisher(WrenchStamped, topic, STREAM_QOS, qos_overriding_options=overridable()),
                        wrench_template(frame)) for topic, frame in LOAD_TOPICS.items()]
        # The viewers' topics: robot model, TF (where tf2_msgs exists), markers (crane_twin.nodes.visuals).
        self.visuals = TwinVisuals(self, self.params, self.case, self.stream.locations, markers_rate_hz, marker_scale)
        self._streams = ([p for _, p in self._imu] + [self._joint_pub, self._clock_pub] + [p for p, _ in self._loads]
                         + self.visuals.streams)
        self.add_post_set_parameters_callback(self._after_set)

        self.gate = ProgressGate(self, self.consumers)
        self._wall = RosClock(clock_type=ClockType.STEADY_TIME)
        self._watchdog = self.create_timer(WATCHDOG_S, self._watch, clock=self._wall)
        self._stepper = NodeThread(self, self._step_loop, "crane_twin stepper")
        self._stop = self._stepper.stop_event
        self._lock = threading.Lock()
        if lockstep:  # answers are taken by the stepping thread at each tick, never by a callback
            self.lockstep = LockStep(self, self.stream, self._lock, self.joint_rate_hz, lockstep_timeout_s,
                                     [self._joint_pub, self._clock_pub], self.consumers, self.end_ns)
        else:
            self.lockstep = None
            self.create_subscription(JointTrajectory, "/crane/drive_setpoints", self._on_setpoints, SETPOINT_QOS)
        self.state = "waiting"
        self.have_setpoints = False
        self.finished = False
        #: It finishes by itself (at duration_s): a container of several nodes waits for it.
        self.has_end = self.end_ns is not None
        self.exit_code = 0
        self._t_created = time.monotonic()
        self._t_blocked = None
        self._t0 = None
        self.lags_ns = []      # per block: wall - simulation time just before its publication [ns]
        self.leads_ns = []     # per block: simulation - wall time just after it [ns]
        self.published = {"imu": 0, "joint_states": 0, "clock": 0, "loads": 0}
        self.get_logger().info(
            f"case {self.case}, {self.duration_s:g} s, Imu {self.accel_rate_hz} Hz, joints "
            f"{self.joint_rate_hz} Hz, clock {self.clock_rate_hz} Hz, "
            f"{'real time' if self.real_time else 'lock-step' if lockstep else 'as fast as possible'}; waiting for "
            f"{'setpoints and ' if self.wait_for_setpoints else 'a controller and ' if lockstep else ''}"
            f"consumers {self.consumers}"
            + (f" and the subscriptions of {self.wait_for_nodes}" if self.wait_for_nodes else ""))

    # ------------------------------------------------------------ inputs
    def _on_setpoints(self, msg):
        try:
            with self._lock:
                knots = trajectory_knots(msg, self.stream.drive_names, self.stream.time_ns)
                self.stream.replace(*knots)
        except ValueError as error:
            self.get_logger().error(f"rejected trajectory on /crane/drive_setpoints: {error}")
            return
        self.have_setpoints = True
        self.get_logger().info(f"trajectory of {len(msg.points)} points from t = {knots[0] / NS:.4f} s")

    def _set_flow_window(self, value):
        # In real time the consumers (keep-all, reliable) may fall behind for a
        # moment without loss; a short window would make the simulator wait
        # on them and lose the wall clock, so the automatic window is longer.
        if value == 0.0:
            value = REAL_TIME_FLOW_WINDOW_S if self.real_time else FAST_FLOW_WINDOW_S
        self.flow_window_s = value

    def _after_set(self, params):
        for p in params:
            if p.name == "flow_window_s":
                self._set_flow_window(p.value)
            elif p.name.endswith("_variance"):
                vals = {q: self.get_parameter(q).value for q in
                        ("orientation_variance", "angular_velocity_variance", "linear_acceleration_variance")}
                templates = self._make_imu_templates(vals)
                with self._lock:
                    self._imu_templates = templates

    # ------------------------------------------------------------ start-up and watchdog
    def _consumers_matched(self):
        """Every consumer announced itself and every stream publisher is matched with its subscriptions."""
        return self.gate.heard_all and publishers_matched(self, self._streams, self.consumers)

    def _watch(self):
        now = time.monotonic()
        self._stepper.raise_error()
        if self.state == "waiting":
            self.gate.poll()
            controller = self.lockstep.missing() if self.lockstep is not None else None
            listeners = unheard_listeners(self, self._streams, self.wait_for_nodes) if self.wait_for_nodes else None
            ready = (self.guard.ready and (self.have_setpoints or not self.wait_for_setpoints)
                     and self._consumers_matched() and controller is None and listeners is None)
            if ready:
                self._start()
            elif now - self._t_created > self.setpoint_timeout_s:
                missing = [controller] if controller else []
                if listeners:
                    missing.append(f"{listeners} (wait_for_nodes; start them, or leave them out)")
                if self.wait_for_setpoints and not self.have_setpoints:
                    missing.append("a trajectory on /crane/drive_setpoints (start the trajectory node, or "
                                   "set wait_for_setpoints:=false to start holding the first setpoint)")
                if not self.gate.heard_all:
                    missing.append(f"progress from consumers {self.gate.missing()} (start them, or set "
                                   "consumers:=[''] for no flow control)")
                elif not self._consumers_matched():
                    missing.append("DDS matching of the consumers' subscriptions")
                raise CraneTwinError(f"gave up after {self.setpoint_timeout_s:g} s waiting for "
                                     + " and ".join(missing))
        elif self._t_blocked is not None and now - self._t_blocked > self.stall_timeout_s:
            slow = {c: (v / NS if v is not None else None) for c, v in self.gate.progress.items()}
            raise CraneTwinError(f"consumers stopped acknowledging for {self.stall_timeout_s:g} s at "
                                 f"t = {self.stream.time_ns / NS:.3f} s (progress [s]: {slow})")

    def _start(self):
        self.state = "running"
        self._watchdog.timer_period_ns = int(RUNNING_WATCHDOG_S * NS)
        self.get_logger().info("consumers matched, integrating")
        # The first block carries one-time costs (first calls into the compiled
        # kernel and the filters, the consumers' first messages); the wall
        # clock is anchored after it, so pacing starts warm.
        with self._lock:
            self._t0 = time.monotonic_ns()
            self._one_block()
        # run_node froze what start-up allocated; the first block loaded the
        # remaining compiled functions (kernel, filters), so freeze once more
        # and no full collection (~50-100 ms with numba, scipy and rclpy
        # loaded, stopping every thread) comes due mid-run.
        gc.collect()
        gc.freeze()
        if self.real_time:
            # A thread waiting for the GIL asks for it after the switch interval
            # (5 ms by default); the pacing thread must not wait that long
            # behind the executor's Python code.
            sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
            # The stepping thread anchors the wall clock anew once it is ready (_step_loop).
            self.lags_ns.clear()
            self.leads_ns.clear()
        self._stepper.start()

    # ------------------------------------------------------------ stepping
    def _step_loop(self):
        """The stepping thread: block after block, then the end.

        As fast as possible, the next block follows at once while the
        consumers allow it; in real time, when the wall clock reaches its
        start. Either way the consumers' acknowledgements are taken here
        (polled) before each block, and a blocked step looks again after
        ``RETRY_S``: one short sleep costs ~0.06 ms of CPU, one
        wake-up of rclpy's executor per acknowledgement ~0.5 ms.
        """
        poll_every_ns = 0
        if self.real_time:
            self._pin_cpus(fifo=self._raise_priority())
            poll_every_ns = REAL_TIME_GATE_POLL_NS
            # Wall = simulation time from now on: the thread's start and its
            # priorities (a few ms) would otherwise make the first blocks late.
            self._t0 = time.monotonic_ns() - self.stream.time_ns
        next_poll_ns = 0
        while self.state == "running" and not self._stop.is_set():
            if self.real_time:
                # time.sleep, not the stop event's wait: the event's timed wait
                # builds a lock and a condition per call, ~60 µs of CPU per block
                # against ~5; the flag is looked at once the block is due.
                delay = self._t0 + self.stream.time_ns - time.monotonic_ns()
                if delay > 0:
                    time.sleep(min(delay / NS, PACING_SLEEP_MAX_S))
                    if self._stop.is_set():
                        return
                    if delay / NS > PACING_SLEEP_MAX_S:
                        continue
            # Late (real time): the next block at once, block by block until caught up.
            if self.stream.time_ns >= next_poll_ns:
                self.gate.poll()
                next_poll_ns = self.stream.time_ns + poll_every_ns
            if self.lockstep is not None and not self.lockstep.wait(self.stream.time_ns, self._stop):
                return
            with self._lock:
                advanced = self._one_block()
            if not advanced and self.state == "running":
                next_poll_ns = 0
                self._stop.wait(RETRY_S)  # a consumer is behind: look again shortly
        while self.state == "finishing" and not self._stop.is_set():
            self.gate.poll()
            if self.gate.allows(self.end_ns):
                self._finish()
                break
            self._stop.wait(RETRY_S)

    def _raise_priority(self) -> bool:
        """SCHED_FIFO for the calling (pacing) thread, if asked for and permitted, and just below
        it for every other thread of the process: the GIL and Fast DDS's locks it waits on are
        held by those (:mod:`crane_twin.nodes.rtsched`). Whether the pacing thread got it."""
        if self.real_time_priority <= 0:
            return False
        try:
            set_fifo(0, self.real_time_priority)
        except (AttributeError, OSError) as error:
            self.get_logger().warning(f"real_time_priority {self.real_time_priority} refused ({error}); "
                                      "pacing with normal scheduling (grant CAP_SYS_NICE or an rtprio "
                                      "limit, see docs/ros.md)")
            return False
        helpers = helper_priority(self.real_time_priority)
        raised, refused = raise_threads(helpers, skip={threading.get_native_id()})
        self.get_logger().info(
            f"pacing thread at SCHED_FIFO priority {self.real_time_priority}; the process's {len(raised)} other "
            f"threads (executor, Fast DDS) at {helpers}" + (f"; refused: {', '.join(refused)}" if refused else ""))
        return True

    def _pin_cpus(self, fifo: bool):
        """Every thread of the process onto ``cpu_affinity`` if given, else (``share_busy_cpu``,
        with the pacing thread at SCHED_FIFO: ``fifo``) onto the CPU a CPU-bound process takes,
        if one does (real time)."""
        cpus, why = self.cpu_affinity, "cpu_affinity"
        if cpus == [-1]:
            # At normal priority the pacing thread would only share that CPU with the busy process.
            cpu = self._busy_cpu() if self.share_busy_cpu and fifo else None
            if cpu is None:
                return
            cpus, why = [cpu], "share_busy_cpu"
        refused = pin_threads(cpus)
        self.get_logger().info(f"the process's threads on CPU {', '.join(map(str, cpus))} ({why})"
                               + (f"; refused: {', '.join(refused)}" if refused else ""))

    def _busy_cpu(self):
        """The CPU a CPU-bound process takes (``rtsched.busy_cpu``) in both halves of
        ``BUSY_CPU_SAMPLE_S``, or None. Two halves: a consumer or a controller taking the first
        block's messages is busy for a moment, a CPU-bound process all along."""
        allowed = allowed_cpus()
        readings = [cpu_times()]
        for _ in range(2):
            if readings[-1] is None or self._stop.wait(BUSY_CPU_SAMPLE_S / 2):
                return None
            readings.append(cpu_times())
        if readings[-1] is None:
            return None
        halves = [cpu_busy_shares(a, b) for a, b in zip(readings, readings[1:])]
        chosen = {busy_cpu(shares, allowed) for shares in halves}
        cpu = chosen.pop() if len(chosen) == 1 else None
        whole = cpu_busy_shares(readings[0], readings[-1])
        load = ", ".join(f"CPU {c} {whole[c]:.0%}" for c in allowed if c in whole) or "no reading"
        if cpu is None:
            self.get_logger().info(f"busy at the start: {load}; no CPU taken by a CPU-bound process, the "
                                   "process's threads on any CPU")
        else:
            self.get_logger().info(f"busy at the start: {load}; CPU {cpu} is taken by a CPU-bound process, "
                                   "the pacing thread preempts that work there and leaves a controller the "
                                   "other CPUs (share_busy_cpu: false, or cpu_affinity, to choose otherwise)")
        return cpu

    def shutdown(self):
        """Stop the stepping thread before the node's entities go (SIGINT, an error, the end)."""
        self._stepper.stop(timeout_s=2.0)

    def _one_block(self) -> bool:
        """Integrate and publish one block if the consumers allow; False if blocked or done."""
        t = self.stream.time_ns
        if self.end_ns is not None and t >= self.end_ns:
            self.state = "finishing"
            self._t_blocked = time.monotonic()
            return False
        if not self.gate.allows(t - int(self.flow_window_s * NS)):
            if self._t_blocked is None:
                self._t_blocked = time.monotonic()
            return False
        self._t_blocked = None
        n = self.block_steps
        if self.end_ns is not None:
            n = min(n, (self.end_ns - t) // DT_NS)
        before_ns = self.stream.time_ns
        b = self.stream.advance(n)
        if self.lockstep is not None:
            self._publish_clock(b.end_ns)  # /clock reaches the tick before its joint state does
        self._publish(b)
        if self._t0 is not None and self.real_time:
            wall = time.monotonic_ns() - self._t0
            self.lags_ns.append(wall - before_ns)
            self.leads_ns.append(self.stream.time_ns - wall)
        return True

    def _make_imu_templates(self, variances):
        """One Imu template per location with the covariances of ``variances`` (the three parameters)."""
        return {loc: imu_template(IMU_FRAME[loc], variances["orientation_variance"],
                                  variances["angular_velocity_variance"],
                                  variances["linear_acceleration_variance"])
                for loc in self.stream.locations}

    def _publish(self, b):
        """Publish one block: per sample the four Imu, then joint states, viewers' topics, /clock.

        Serialized a stream at a time from the block's arrays; published in
        the order the messages had when each was built on its own.
        """
        # Values go to the encoder as column blocks (views of the block's arrays), not stacked.
        imu = [self._imu_templates[loc].encode(b.accel_time_ns, (b.orientation[loc], b.angular_velocity[loc],
                                                                 b.acceleration[loc]))
               for loc, _ in self._imu]
        self.published["imu"] += publish_serialized([pub for _, pub in self._imu], imu)
        self.published["joint_states"] += publish_encoded(self._joint_pub, self._joint_template, b.joint_time_ns,
                                                          (b.q, b.qd, b.effort))
        if len(b.loads_time_ns):  # 200 Hz: most 2 ms blocks have none
            for j, (pub, template) in enumerate(self._loads):
                self.published["loads"] += publish_encoded(pub, template, b.loads_time_ns,
                                                           (b.force[:, j], b.moment[:, j]))
        self.visuals.publish(b)
        self._publish_clock(b.end_ns)

    def _publish_clock(self, end_ns):
        """``/clock`` up to ``end_ns`` [ns] at ``clock_rate_hz``."""
        if end_ns < self._next_clock_ns:  # at 100 Hz, four 2 ms blocks in five have no tick
            return
        ticks = np.arange(self._next_clock_ns, end_ns + 1, self._clock_period_ns, dtype=np.int64)
        self._next_clock_ns += ticks.size * self._clock_period_ns
        self.published["clock"] += publish_encoded(self._clock_pub, self._clock_template, ticks)

    def _finish(self):
        self.state = "done"
        self.finished = True
        wall = (time.monotonic_ns() - self._t0) / NS
        sim = self.stream.time_ns / NS
        msg = (f"done: {sim:g} s simulated in {wall:.2f} s wall (real-time factor {sim / wall:.2f}); "
               f"published {self.published}")
        if self.lags_ns:
            behind = np.asarray(self.lags_ns) / 1e6
            ahead = np.asarray(self.leads_ns) / 1e6
            # |simulation - wall time| at its two extremes in each block's cycle:
            # just before a publication (behind) and just after it (ahead).
            lag = np.maximum(behind, ahead)

            def summary(x):
                return {"p50_ms": float(np.percentile(x, 50)), "p99_ms": float(np.percentile(x, 99)),
                        "max_ms": float(x.max())}
            block_s = self.block_steps * DT_NS / NS
            stats = {**summary(lag), "blocks": int(lag.size), "block_ms": block_s * 1e3,
                     # when the worst block ended [s of simulation time] (the first paced block ends at 2 blocks)
                     "max_at_s": round((int(np.argmax(lag)) + 2) * block_s, 6),
                     "behind": summary(behind), "ahead": summary(ahead),
                     # blocks whose |sim - wall| went past 5 ms (the twin's real-time target)
                     "blocks_over_5ms": int(np.count_nonzero(lag > 5.0)),
                     # a profile of the lag: every 0.5 s of simulation time
                     "profile_ms": lag[:: max(1, int(round(0.5e9 / (self.block_steps * DT_NS))))].round(3).tolist()}
            msg += (f"; real-time lag |sim - wall| p50 {stats['p50_ms']:.3f} ms, p99 {stats['p99_ms']:.3f} ms, "
                    f"max {stats['max_ms']:.3f} ms")
        else:
            stats = None
        if self.lockstep is not None and self.lockstep.waits_s:
            waits = self.lockstep.stats()["wait_ms"]
            msg += (f"; lock-step: {len(self.lockstep.waits_s)} ticks answered, wait for an answer p50 "
                    f"{waits['p50']:.2f} ms, max {waits['max']:.2f} ms, {waits['total_s']:.2f} s in all")
        if self.lag_file:
            with open(self.lag_file, "w") as f:
                json.dump({"wall_s": wall, "sim_s": sim, "real_time_factor": sim / wall, "lag": stats,
                           "published": self.published,
                           "lockstep": self.lockstep.stats() if self.lockstep is not None else None}, f, indent=2)
        self.get_logger().info(msg)


def main(args=None):
    from crane_twin.nodes.runtime import run_node
    raise SystemExit(run_node(SimulatorNode, "simulator", args))


if __name__ == "__main__":
    main()
