"""run a case through the ROS 2 nodes and record MCAP

``crane-twin run`` starts the four nodes as child processes (one
interpreter each, so that the simulator, the recorder and the comfort node
use both cores and none stalls the others' executors), waits for the cycle
to end, stops everything cleanly (SIGINT, then a deadline, then SIGKILL)
and leaves in DIR:

- ``run.mcap`` (+ rosbag2's ``metadata.yaml``): every topic of the run;
- ``report.json``: the comfort report at t = 13 s (or the end of a shorter
  run), the schema ``crane-twin analyze`` writes, plus a ``run`` block;
- ``logs/<node>.log``: each node's output.

Children get ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and (unless set)
``RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS``, so Fast DDS delivers
samples from its own thread while the simulator integrates.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from crane_twin.cycle import RUN_DURATION_S
from crane_twin.cases import DEFAULT_CASE, parse_case
from crane_twin.errors import ConfigError, CraneTwinError
from crane_twin.cli.options import number
from crane_twin.model.precompile import announce_compile

# The simulator first: it has the longest start-up (model, compiled kernel, equilibrium).
NODES = ("simulator", "recorder", "comfort", "trajectory")
#: Consumers started SCHED_BATCH with --real-time (see _batch_and_die_with_parent).
REAL_TIME_BATCH_NODES = ("comfort", "recorder")
#: Wall time [s] a node gets to exit after SIGINT before it is killed.
STOP_GRACE_S = 10.0


class RunError(CraneTwinError):
    """A node of the run failed or the run did not finish in time."""


def add_arguments(parser):
    parser.add_argument("--case", default=DEFAULT_CASE, help=f"load case (default {DEFAULT_CASE}; see `crane-twin cases`)")
    parser.add_argument("--out", required=True, type=Path, help="output directory (created)")
    parser.add_argument("--duration", type=number("duration"), default=RUN_DURATION_S,
                        help=f"simulated time [s] (default {RUN_DURATION_S:g}; comfort indices at t = 13 s "
                             "or the end of a shorter run)")
    parser.add_argument("--without", action="append", default=[], choices=["trajectory"],
                        help="do not start this node: `--without trajectory` lets an external controller "
                             "drive /crane/drive_setpoints (the simulator starts holding the first setpoint)")
    parser.add_argument("--real-time", action="store_true", help="pace simulation time to the wall clock")
    parser.add_argument("--config", type=Path, default=None, help="crane parameter file (config/crane.yaml format)")
    parser.add_argument("--params", type=Path, action="append", default=[],
                        help="extra ROS parameter file (node_name: ros__parameters: ...), after config/nodes.yaml")
    parser.add_argument("--timeout", type=number("timeout"), default=None,
                        help="wall-clock limit of the run [s] (default 120 + 10 x duration)")
    parser.add_argument("--quiet", action="store_true", help="do not print the comfort table")
    parser.add_argument("--view", action="store_true",
                        help="serve the run live to Foxglove (WebSocket, ws://127.0.0.1:PORT): robot model, "
                             "TF, markers, accelerations, comfort; add --real-time to watch at the crane's pace")
    parser.add_argument("--view-port", type=int, default=8765, metavar="PORT",
                        help="TCP port of the --view server (default 8765)")


def nodes_config_path() -> Path:
    """The package's ``config/nodes.yaml`` (source tree or installed share dir)."""
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / "config" / "nodes.yaml",
                  Path(sys.prefix) / "share" / "crane_twin" / "config" / "nodes.yaml"]
    for path in candidates:
        if path.is_file():
            return path
    raise ConfigError("config/nodes.yaml not found; looked in " + ", ".join(map(str, candidates)))


def _ros_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return "[" + ",".join(_ros_value(v) for v in value) + "]"
    if isinstance(value, str):
        return value if value else "''"
    return repr(value)


def node_overrides(args, out: Path) -> dict:
    """Per node, the parameters ``crane-twin run`` sets from its own options."""
    crane = str(args.config.resolve()) if args.config else ""
    without = set(args.without)
    common = {"case": args.case, "crane_config": crane}
    return {
        "simulator": {**common, "duration_s": float(args.duration), "real_time": bool(args.real_time),
                      "wait_for_setpoints": "trajectory" not in without,
                      "lag_file": str(out / "logs" / "simulator_stats.json")},
        "trajectory": dict(common),
        "comfort": {"duration_s": float(args.duration), "report_file": str(out / "report.json")},
        "recorder": {**common, "output": str(out / "run.mcap"), "end_time_s": float(args.duration)},
        "viewer": {**common, "port": int(getattr(args, "view_port", 8765)), "after_progress": "recorder"},
    }


#: Fast DDS participant profile for the children: participants announce
#: themselves every 0.25 s (default 3 s) after a 10 x 50 ms initial burst, so
#: nodes started a few seconds apart (the simulator loads its model for
#: 1-3 s) find each other at once instead of at the next 3 s announcement.
#: Transports and everything else keep rmw_fastrtps' defaults.
FASTDDS_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="crane_twin_fast_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements><count>10</count><period><nanosec>50000000</nanosec></period></initialAnnouncements>
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""


def child_env(logs: Path, real_time: bool = False) -> dict:
    """Environment of the nodes: localhost discovery, fast discovery and the
    Fast DDS publication mode (each unless the user set it).

    Publication mode: asynchronous as fast as possible (publish returns at
    once; a Fast DDS thread sends batches of a fast stream), synchronous in
    real time, where messages come a few at a time every few milliseconds and
    handing each burst to the sending thread costs 3x the CPU of sending it
    in place (measured: ~120 against ~40 µs per Imu message, docs/ros.md)."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if not (env.get("FASTRTPS_DEFAULT_PROFILES_FILE") or env.get("FASTDDS_DEFAULT_PROFILES_FILE")):
        profile = logs / "fastdds_profile.xml"
        profile.write_text(FASTDDS_PROFILE)
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS" if real_time else "ASYNCHRONOUS")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _batch_and_die_with_parent():
    """preexec_fn of a consumer in real time: :func:`_die_with_parent`, and SCHED_BATCH.

    A batch process gets the same share of the CPU but does not preempt
    others when it wakes, so the simulator's pacing thread is not kept
    waiting behind a consumer's burst of intake (no privilege needed).
    """
    _die_with_parent()
    try:
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
    except (AttributeError, OSError):  # not Linux: normal scheduling
        pass


def _die_with_parent():
    """preexec_fn: the child gets SIGTERM if crane-twin run dies (Linux prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except (OSError, AttributeError):  # not Linux: rely on the normal stop path
        pass


class Child:
    """One node process with its log file."""

    def __init__(self, name, argv, env, log_path, batch=False):
        self.name = name
        self.log_path = log_path
        self._log = open(log_path, "w")
        self.proc = subprocess.Popen(argv, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL,
                                     preexec_fn=_batch_and_die_with_parent if batch else _die_with_parent)

    @property
    def returncode(self):
        return self.proc.poll()

    def tail(self, lines=8):
        try:
            text = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join(text[-lines:])

    def interrupt(self):
        """SIGINT if still running (the node closes its files and exits)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)

    def stop(self, deadline):
        """:meth:`interrupt`, wait until ``deadline`` (monotonic [s]), then SIGKILL; returns the exit code."""
        self.interrupt()
        try:
            self.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._log.close()
        return self.proc.returncode


def _check(args):
    parse_case(args.case)
    if not (args.duration > 0 and args.duration < 1e6):
        raise ConfigError(f"--duration must be a positive number of seconds, got {args.duration}")
    if args.config is not None:
        from crane_twin.model.parameters import default_config_path, load_parameters
        if not args.config.is_file():
            raise ConfigError(f"--config {args.config}: no such file; give a crane parameter file in the "
                              f"format of {default_config_path()} (the default when --config is left out)")
        load_parameters(args.config)
    from crane_twin.nodes.paramfile import load_ros_parameter_file
    for p in args.params:
        if not p.is_file():
            raise ConfigError(f"--params {p}: no such file")
    for p in [nodes_config_path(), *args.params]:
        load_ros_parameter_file(p)  # bounded, strict: one line before any node starts
    try:
        (args.out / "logs").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create output directory {args.out}: {exc.strerror}") from None
    for stale in ("report.json", "run.mcap", "metadata.yaml"):
        (args.out / stale).unlink(missing_ok=True)


def _sigterm(signum, frame):
    raise KeyboardInterrupt  # stop the nodes through the same path as Ctrl-C


def run(args) -> int:
    _check(args)
    if hasattr(signal, "SIGTERM"):
        signal.signal(signal.SIGTERM, _sigterm)
    out = args.out.resolve()
    base = nodes_config_path()
    overrides = node_overrides(args, out)
    overrides["recorder"]["parameter_files"] = [str(base)] + [str(p.resolve()) for p in args.params]
    env = child_env(out / "logs", args.real_time)
    timeout = args.timeout if args.timeout is not None else 120.0 + 10.0 * args.duration
    names = [n for n in NODES if n not in set(args.without)]
    if getattr(args, "view", False):
        from crane_twin.view.server import check_port
        check_port("127.0.0.1", args.view_port)  # a taken port: one line before any node starts
        names.append("viewer")
    children = {}
    wall0 = time.monotonic()
    interrupted = False
    try:
        for name in names:
            argv = [sys.executable, "-m", f"crane_twin.nodes.{name}", "--ros-args", "--params-file", str(base)]
            for p in args.params:
                argv += ["--params-file", str(p.resolve())]
            for key, value in overrides[name].items():
                argv += ["-p", f"{key}:={_ros_value(value)}"]
            children[name] = Child(name, argv, env, out / "logs" / f"{name}.log",
                                   batch=args.real_time and name in REAL_TIME_BATCH_NODES)
        print(f"crane-twin run: {args.case}, {args.duration:g} s{' in real time' if args.real_time else ''}, "
              f"nodes {', '.join(names)} (ROS_DOMAIN_ID={env.get('ROS_DOMAIN_ID', '0')}), logs in "
              f"{out / 'logs'}", file=sys.stderr, flush=True)
        announce_compile()  # else the simulator node compiles numba's kernel silently, into its log
        _wait(children, out / "report.json", wall0 + timeout, timeout)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        # Nodes without an end of their own (or all, on failure/interrupt): SIGINT, deadline, kill.
        # All at once (each node shuts down in parallel), then one shared deadline.
        order = [children[n] for n in ("simulator", "trajectory", "comfort", "recorder", "viewer") if n in children]
        for child in order:
            child.interrupt()
        deadline = time.monotonic() + STOP_GRACE_S
        for child in order:
            child.stop(deadline)
    wall = time.monotonic() - wall0
    if interrupted:
        print(f"crane-twin run: interrupted after {wall:.1f} s; the recorder closed {out / 'run.mcap'}",
              file=sys.stderr)
        return 130
    report_path = out / "report.json"
    report = json.loads(report_path.read_text())
    stats = _read_json(out / "logs" / "simulator_stats.json")
    report["run"] = {"case": args.case, "duration_s": float(args.duration), "real_time": bool(args.real_time),
                     "wall_s": wall, "bag": str(out / "run.mcap"), "nodes": names,
                     "simulator": stats}
    tmp = report_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(report, indent=2) + "\n")
    os.replace(tmp, report_path)
    if not args.quiet:
        print(format_report(report))
    rtf = stats.get("real_time_factor") if stats else None
    print(f"crane-twin run: done in {wall:.1f} s wall"
          + (f" (integration real-time factor {rtf:.2f})" if rtf else "")
          + f"; wrote {out / 'run.mcap'} and {report_path}", file=sys.stderr)
    return 0


def _read_json(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _wait(children, report_path, deadline, timeout):
    """Until the simulator and the recorder finished and the report exists; RunError on a failure."""
    while True:
        for name, child in children.items():
            code = child.returncode
            if code is not None and (code != 0 or name in ("comfort", "trajectory")):
                raise RunError(f"node {name} exited with code {code} before the end of the run; "
                               f"last lines of {child.log_path}:\n{child.tail()}")
        sim = children.get("simulator")
        rec = children.get("recorder")
        if (sim.returncode == 0 and (rec is None or rec.returncode == 0) and report_path.is_file()):
            return
        if time.monotonic() > deadline:
            raise RunError(f"the run did not finish within {timeout:g} s of wall time (--timeout); "
                           f"simulator log:\n{sim.tail()}")
        time.sleep(0.05)


def format_report(report) -> str:
    """The comfort report as a text table in the layout of the paper's Tables 6-8."""
    from crane_twin.report.render import format_number, index_table
    header, rows = index_table(report)
    table = [header] + rows
    widths = [max(len(str(r[i])) for r in table) for i in range(len(header))]
    lines = [f"Comfort indices ({report.get('standard')}, {format_number(report.get('duration_s'))} s at "
             f"{format_number(report.get('sample_rate_hz'))} Hz): SV_RMS {format_number(report.get('sv_rms'))} m/s², "
             f"SV_VDV {format_number(report.get('sv_vdv'))} m/s^1.75, T15 {format_number(report.get('t15'))} s, "
             f"{report.get('comfort_class')}"]
    for i, row in enumerate(table):
        lines.append("  ".join(str(c).ljust(w) if j == 0 else str(c).rjust(w) for j, (c, w) in enumerate(zip(row, widths))))
        if i == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)
