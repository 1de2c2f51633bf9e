"""Comfort node: the streaming ISO 2631-1 / BS 6841 evaluation of the acceleration topics.

Subscribes to one acceleration topic per location (sensor_msgs/Imu by
default; geometry_msgs AccelStamped or Vector3Stamped by parameter), feeds
:class:`crane_twin.comfort.ComfortEvaluator` in lock step over the
locations, and publishes

- ``/crane/comfort`` (diagnostic_msgs/DiagnosticArray) every
  1/``publish_rate_hz`` of simulation time (header stamps): per location the
  running RMS, MTVV, VDV and RMS so far per axis, PV_RMS, PV_VDV and the
  comfort class of PV_RMS; one whole-seat status with SV_RMS, SV_VDV and T15.
  Level from the ISO 2631-1 Annex C class (:func:`crane_twin.nodes.convert.comfort_level`);
- ``/crane/comfort/weighted/<location>`` (geometry_msgs/Vector3Stamped),
  the frequency-weighted accelerations (factors not applied), one per sample;
- ``/crane/comfort/running_rms/<location>`` (geometry_msgs/Vector3Stamped),
  the running RMS per axis [m/s²] at every diagnostics instant: the same
  figures as the diagnostics' ``running_rms_<axis>`` values, as numbers a
  plot (Foxglove's, PlotJuggler's) can draw, live and from the bag;
- the final report (the report.json dict, ``crane_twin.comfort/1``) at
  ``report_at_s`` (the paper's t = 13 s) or at the end of ``duration_s``,
  whichever is first, as JSON on the latched ``/crane/comfort/report``
  (std_msgs/String) and in ``report_file``.

Samples are fed in header-stamp order and the batches are split exactly at
the publishing and report instants, so every published figure is
deterministic. Progress is acknowledged on ``/crane/_progress/comfort``.
"""
from __future__ import annotations

import bisect
import json
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import AccelStamped, Vector3Stamped
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from sensor_msgs.msg import Imu
from std_msgs.msg import String

from crane_twin.bag.encode import stamped_float64_template
from crane_twin.comfort import STANDARDS, ComfortEvaluator, combine, comfort_scale
from crane_twin.comfort.presets import LOCATIONS
from crane_twin.constants import COMFORT_BLOCK_S
from crane_twin.cycle import CYCLE_END_S
from crane_twin.errors import ConfigError, CraneTwinError, SignalError
from crane_twin.nodes.convert import (
    NS,
    VECTOR_OFFSET,
    cdr_frame_id,
    cdr_stamped_vector,
    comfort_level,
    diagnostic_status,
    publish_encoded,
    time_msg,
)
from crane_twin.nodes.flow import Poller, ProgressGate, ProgressPublisher, progress_topic, publishers_matched
from crane_twin.nodes.guard import declare_guard
from crane_twin.nodes.params import ParameterSet, check_choice
from crane_twin.nodes.qos import LATCHED_QOS, STREAM_QOS, overridable
from crane_twin.nodes.runtime import EXIT_USER_ERROR, reject_undeclared_parameters
from crane_twin.outputs import atomic_write_text

__all__ = ["ComfortNode", "main", "MESSAGE_TYPES"]

#: Accepted acceleration message types (their vector: Imu.linear_acceleration,
#: AccelStamped.accel.linear, Vector3Stamped.vector).
MESSAGE_TYPES = {
    "sensor_msgs/msg/Imu": Imu,
    "geometry_msgs/msg/AccelStamped": AccelStamped,
    "geometry_msgs/msg/Vector3Stamped": Vector3Stamped,
}
AXES = ("x", "y", "z")


class ComfortNode(Node):
    """Online comfort evaluation (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("comfort", **kwargs)
        ps = ParameterSet(self)
        self.standard = ps.declare("standard", "iso2631-1", "weightings and factors: iso2631-1 or bs6841",
                                   check=lambda n, v: check_choice(n, v, STANDARDS))
        self.fs = ps.declare("sample_rate_hz", 1000.0, "rate of the acceleration topics [Hz]",
                             float_range=(1.0, 1e6))
        self.locations = list(ps.declare("locations", list(LOCATIONS), "evaluated locations, one per topic"))
        topics = list(ps.declare("topics", [""], "acceleration topic of each location (same order); "
                                 "['']: /crane/<location>/imu"))
        self.message_type = ps.declare("message_type", "sensor_msgs/msg/Imu", "type of the acceleration topics",
                                       check=lambda n, v: check_choice(n, v, list(MESSAGE_TYPES)))
        self.publish_rate_hz = ps.declare("publish_rate_hz", 10.0, "/crane/comfort rate [Hz of simulation time]",
                                          float_range=(0.01, 1000.0))
        self.report_at_s = ps.declare("report_at_s", CYCLE_END_S, "time of the final report [s of simulation time] "
                                      "(the paper's indices use t = 13 s); 0: at the end only",
                                      float_range=(0.0, 1e6))
        self.duration_s = ps.declare("duration_s", 0.0, "length of the run [s]; the report is made at "
                                     "min(report_at_s, duration_s); 0: unknown (report at report_at_s or "
                                     "at shutdown)", float_range=(0.0, 1e6))
        self.block_s = ps.declare("block_s", COMFORT_BLOCK_S, "evaluation block [s of simulation time]: samples are fed "
                                  "in blocks ending on this grid (and at publications, the report and the "
                                  "end), so the figures do not depend on message arrival", float_range=(0.001, 1.0))
        self.poll_period_s = ps.declare("poll_period_s", 0.02, "how often queued samples are taken [s of wall "
                                        "time] (crane_twin.nodes.flow.Poller)", float_range=(0.0005, 1.0))
        self.report_file = ps.declare("report_file", "", "write the final report (JSON) here")
        self.publish_weighted = ps.declare("publish_weighted", True, "publish /crane/comfort/weighted/<location>")
        self.tau_s = ps.declare("tau_s", 1.0, "running-RMS integration time [s] (ISO 2631-1 6.3.1)",
                                float_range=(0.001, 3600.0))
        self.daily_exposure_h = ps.declare("daily_exposure_h", 8.0, "daily exposure for the health guidance [h]",
                                           float_range=(0.001, 24.0))
        if topics == [""]:
            topics = [f"/crane/{loc}/imu" for loc in self.locations]
        if len(topics) != len(self.locations):
            raise ConfigError(f"parameter 'topics' has {len(topics)} entries for {len(self.locations)} "
                              f"locations {self.locations}; give one topic per location")
        try:
            self.evaluator = ComfortEvaluator(self.fs, self.standard, self.locations, tau_s=self.tau_s,
                                              daily_exposure_h=self.daily_exposure_h)
        except CraneTwinError as error:
            raise ConfigError(f"comfort evaluator: {error}") from None
        ends = [t for t in (self.report_at_s, self.duration_s) if t > 0]
        self.report_ns = int(round(min(ends) * NS)) if ends else None
        self._period_ns = int(round(NS / self.publish_rate_hz))
        self._chunk_ns = int(round(self.block_s * NS))
        self._next_chunk_ns = self._chunk_ns
        self.end_ns = int(round(self.duration_s * NS)) if self.duration_s > 0 else None
        self._next_diag_ns = self._period_ns
        self.report = None
        self.finished = False  # set when no report can be made (run_node then exits)
        self.exit_code = 0
        self.topics = dict(zip(self.locations, topics))
        self._skipped = None  # blocks the evaluator refused (see _skip)

        msg_class = MESSAGE_TYPES[self.message_type]
        self._offset = VECTOR_OFFSET[self.message_type]
        self._stamps = {loc: [] for loc in self.locations}
        self._values = {loc: [] for loc in self.locations}
        self._subs = {}
        owned = ["/crane/comfort", "/crane/comfort/report", progress_topic(self.get_name())]
        if self.publish_weighted:
            owned += [f"/crane/comfort/weighted/{loc}" for loc in self.locations]
        self.guard = declare_guard(self, ps, owned)
        self._poller = Poller(self, self.poll_period_s, after=self._process, ready=lambda: self.guard.ready)
        for loc, topic in zip(self.locations, topics):
            # Raw: the node needs the stamp and three doubles of each message.
            self._subs[loc] = self._poller.subscribe(msg_class, topic, self._taker(loc), STREAM_QOS, raw=True)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/crane/comfort", STREAM_QOS,
                                               qos_overriding_options=overridable())
        self._report_pub = self.create_publisher(String, "/crane/comfort/report", LATCHED_QOS,
                                                 qos_overriding_options=overridable())
        self._weighted = {}
        self._frame_pending = set(self.locations)
        self._running = {loc: (self.create_publisher(Vector3Stamped, f"/crane/comfort/running_rms/{loc}", STREAM_QOS,
                                                     qos_overriding_options=overridable()), Vector3Stamped())
                         for loc in self.locations}
        if self.publish_weighted:
            # Published as CDR bytes from the evaluator's arrays (a template per
            # location, crane_twin.bag.encode): ~1 µs a message to lay out,
            # where rclpy's conversion of a message object cost ~30 µs.
            for loc in self.locations:
                self._weighted[loc] = [self.create_publisher(Vector3Stamped, f"/crane/comfort/weighted/{loc}",
                                                             STREAM_QOS, qos_overriding_options=overridable()),
                                       stamped_float64_template("", [3])]
        self.consumers = [c for c in ps.declare("consumers", ["recorder"], "nodes that record this node's "
                                                "outputs: it announces itself only once its publishers "
                                                "are matched with their subscriptions") if c]
        reject_undeclared_parameters(self)
        self.processed_ns = 0
        self.progress = ProgressPublisher(self)
        self._poller.every_pass.append(self.progress.flush)
        # Announce (progress 0, which the simulator waits for) only when the
        # outputs reach the consumers, so that no weighted sample is lost.
        self._gate = ProgressGate(self, self.consumers)
        self._announcer = self.create_timer(0.02, self._announce,
                                            clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self._poller.start()
        self.get_logger().info(f"{self.standard} at {self.fs:g} Hz on {dict(zip(self.locations, topics))}; "
                               f"report at {self.report_ns / NS if self.report_ns else 'shutdown'} s")

    def _announce(self):
        outputs = [self._diag_pub, *[pub for pub, _ in (*self._weighted.values(), *self._running.values())]]
        self._gate.poll()
        if self.guard.ready and self._gate.heard_all and publishers_matched(self, outputs, self.consumers):
            with self._poller.lock:
                self.progress.publish(0)
            self._announcer.cancel()

    # ------------------------------------------------------------ input
    def _taker(self, loc):
        stamps, values, offset = self._stamps[loc], self._values[loc], self._offset

        def take(data, _info=None):
            stamp, vector = cdr_stamped_vector(data, offset)
            stamps.append(stamp)
            values.append(vector)
            if loc in self._frame_pending:
                self._set_weighted_frame(loc, data)
        return take

    def _set_weighted_frame(self, loc, data):
        """The weighted topic of ``loc`` takes its input's frame id (the axes it is evaluated in)."""
        self._frame_pending.discard(loc)
        frame = cdr_frame_id(data)
        self._running[loc][1].header.frame_id = frame
        if loc in self._weighted:
            self._weighted[loc][1] = stamped_float64_template(frame, [3])

    # ------------------------------------------------------------ evaluation
    def _next_boundary(self):
        """Next instant at which a block ends: the evaluation grid, a publication, the report, the end."""
        b = min(self._next_chunk_ns, self._next_diag_ns)
        if self.report is None and self.report_ns is not None:
            b = min(b, self.report_ns)
        if self.end_ns is not None and self.processed_ns < self.end_ns:
            b = min(b, self.end_ns)
        return b

    def _process(self):
        """Feed complete blocks: samples in (previous boundary, boundary], once a sample at or past it arrived.

        The blocks depend on the stamps only, never on how messages arrived,
        so every figure is reproducible bit for bit.
        """
        n = min(len(s) for s in self._stamps.values())
        if n == 0:
            return
        first = self._stamps[self.locations[0]]
        start = 0
        while start < n:
            boundary = self._next_boundary()
            if first[n - 1] < boundary:
                break
            stop = bisect.bisect_right(first, boundary, start, n)
            if stop > start:
                self._feed(start, stop)
                start = stop
            self._event(boundary)
        if start:
            for loc in self.locations:
                del self._stamps[loc][:start]
                del self._values[loc][:start]
            self.progress.publish(self.processed_ns)

    def _feed(self, start, stop):
        block = {loc: np.asarray(self._values[loc][start:stop]) for loc in self.locations}
        stamps = self._stamps[self.locations[0]][start:stop]
        self.processed_ns = stamps[-1]
        try:
            weighted = self.evaluator.update_all(block)
        except SignalError as error:
            # update_all checks every location before it touches its state, so
            # the block is left out whole and the evaluation goes on with the
            # next one; the report says what is missing (docs/ros.md).
            self._skip(block, stamps, error)
            return
        if not self.context.ok():  # the last block after SIGINT: nobody left to receive it
            return
        for loc, (pub, template) in self._weighted.items():
            publish_encoded(pub, template, stamps, weighted[loc])

    def _skip(self, block, stamps, error):
        """Leave out a block the evaluator refused: log, publish an ERROR diagnostic, remember for the report."""
        # Our decode yields three doubles per message, so what the evaluator
        # can refuse is a non-finite sample: name the topics that carry one.
        bad = [loc for loc, x in block.items() if not np.isfinite(x).all()] or list(block)
        where = ", ".join(self.topics[loc] for loc in bad)
        n = len(stamps)
        first = self._skipped is None
        if first:
            self._skipped = {"blocks": 0, "samples": 0, "first_s": stamps[0] / NS, "topics": [],
                             "first_error": f"{where}: {error}"}
        sk = self._skipped
        sk["blocks"] += 1
        sk["samples"] += n
        sk["last_s"] = stamps[-1] / NS
        sk["topics"] = sorted(set(sk["topics"]) | {self.topics[loc] for loc in bad})
        text = (f"input refused on {where}: {error}; block t = {stamps[0] / NS:.6g}..{stamps[-1] / NS:.6g} s "
                f"({n} samples per location) left out of every index")
        if first:
            self.get_logger().error(text)
        else:
            self.get_logger().error(text, throttle_duration_sec=1.0)
        if self.context.ok():
            msg = DiagnosticArray(status=[self._input_status()])
            msg.header.stamp = time_msg(stamps[-1])
            self._diag_pub.publish(msg)

    def _input_status(self):
        sk = self._skipped
        return diagnostic_status("comfort/input", "crane_twin", DiagnosticStatus.ERROR, sk["first_error"],
                                 {"skipped_blocks": sk["blocks"], "skipped_samples": sk["samples"],
                                  "skipped_s": sk["samples"] / self.fs, "first_skipped_s": sk["first_s"],
                                  "last_skipped_s": sk["last_s"], "topics": " ".join(sk["topics"])})

    def _event(self, event_ns):
        while self._next_chunk_ns <= event_ns:
            self._next_chunk_ns += self._chunk_ns
        if event_ns == self._next_diag_ns:
            self._publish_diagnostics(event_ns)
            self._next_diag_ns += self._period_ns
        if self.report is None and self.report_ns is not None and event_ns >= self.report_ns:
            self._make_report()

    def _publish_diagnostics(self, stamp_ns):
        running = self.evaluator.running()
        statuses = [self._input_status()] if self._skipped else []
        pv = {}
        for loc in self.locations:
            entry = running[loc]
            pv_rms, pv_vdv = entry["pv_rms"], entry["pv_vdv"]
            pv[loc] = (pv_rms, pv_vdv)
            scale = comfort_scale(pv_rms)
            values = {"time_s": entry["time_s"]}
            for ax in AXES:
                for key in ("running_rms", "mtvv", "vdv", "rms"):
                    values[f"{key}_{ax}"] = entry[ax][key]
            values.update(pv_rms=pv_rms, pv_vdv=pv_vdv, comfort_class=scale["label"])
            self._publish_running(loc, stamp_ns, entry)
            statuses.append(diagnostic_status(f"comfort/{loc}", "crane_twin", comfort_level(scale["classes"]),
                                              scale["label"] or "", values))
        sv_locs = [loc for loc in self.evaluator.sv_locations if loc in pv]
        if sv_locs:
            sv_rms = combine.sv(pv[loc][0] for loc in sv_locs)
            sv_vdv = combine.sv(pv[loc][1] for loc in sv_locs)
            t = max(running[loc]["time_s"] for loc in sv_locs)
            scale = comfort_scale(sv_rms)
            t15 = combine.t15(sv_vdv, t) if t > 0 else None
            statuses.append(diagnostic_status("comfort/whole seat", "crane_twin", comfort_level(scale["classes"]),
                                              scale["label"] or "", {"time_s": t, "sv_rms": sv_rms,
                                                                     "sv_vdv": sv_vdv, "t15_s": t15,
                                                                     "comfort_class": scale["label"]}))
        msg = DiagnosticArray(status=statuses)
        msg.header.stamp = time_msg(stamp_ns)
        self._diag_pub.publish(msg)

    def _publish_running(self, loc, stamp_ns, entry):
        pub, msg = self._running[loc]
        msg.header.stamp = time_msg(stamp_ns)
        v = msg.vector
        v.x, v.y, v.z = (float(entry[ax]["running_rms"]) for ax in AXES)
        pub.publish(msg)

    def _make_report(self, interrupted=False):
        try:
            report = self.evaluator.report()
        except CraneTwinError as error:
            if interrupted:
                self.get_logger().error(f"no comfort report: {error}")
                return
            # The report instant has passed: no later sample can make this report,
            # so the node ends (exit 2) instead of leaving its callers waiting.
            self.get_logger().error(f"no comfort report at t = {self.processed_ns / NS:g} s: {error}")
            self.exit_code = EXIT_USER_ERROR
            self.finished = True
            self._poller.wake()
            return
        report["online"] = {"node": self.get_fully_qualified_name(), "report_time_s": self.processed_ns / NS,
                            "interrupted": interrupted}
        if self._skipped:
            sk = self._skipped
            report["online"]["skipped"] = dict(sk)
            report.setdefault("notes", []).append(
                f"error: {sk['blocks']} input block(s), {sk['samples']} samples per location "
                f"({sk['samples'] / self.fs:g} s), between t = {sk['first_s']:.6g} and {sk['last_s']:.6g} s "
                f"were refused and left out of every index (first: {sk['first_error']}); the figures "
                f"cover the remaining {report.get('duration_s')} s only")
        self.report = report
        text = json.dumps(report, indent=2)
        if self.report_file:
            atomic_write_text(self.report_file, text + "\n")  # a reader never sees half a file
        if self.context.ok():  # not after SIGINT shut the context down
            self._report_pub.publish(String(data=text))
        sv = report.get("sv_rms")
        log = self.get_logger().info if self.context.ok() else (
            lambda text: print(f"[comfort] {text}", file=sys.stderr, flush=True))
        log(f"comfort report at t = {self.processed_ns / NS:g} s: SV_RMS "
                               f"{sv if sv is None else f'{sv:.4g}'} m/s², {report.get('comfort_class')}")

    def shutdown(self):
        """At SIGINT before the report instant: report what was received (if long enough)."""
        self._poller.stop()
        if self.report is None and self.exit_code == 0:  # (a failed report was said already)
            n = min(len(s) for s in self._stamps.values())
            if n:
                self._feed(0, n)  # the last, incomplete block
            if self.processed_ns > 0:
                self._make_report(interrupted=True)


def main(args=None):
    from crane_twin.nodes.runtime import run_node
    raise SystemExit(run_node(ComfortNode, "comfort", args))


if __name__ == "__main__":
    main()
