"""run a case through the ROS 2 nodes and record MCAP

``crane-twin run`` starts the four nodes in one child process (a
component container, :mod:`crane_twin.nodes.container`: one interpreter to
start, and Fast DDS delivers between the nodes of one process without
sockets; with ``--real-time`` two, :data:`REAL_TIME_PROCESSES`), waits for
the cycle to end, stops them cleanly (SIGINT, then a deadline, then
SIGKILL) and leaves in DIR:

- ``run.mcap`` (+ rosbag2's ``metadata.yaml``): every topic of the run;
- ``report.json``: the comfort report at t = 13 s (or the end of a shorter
  run), the schema ``crane-twin analyze`` writes, plus a ``run`` block;
- ``logs/nodes.log`` (real time: ``simulator.log``, ``consumers.log``): the
  nodes' output; ``logs/run_params.yaml``: the
  parameters the run set per node (after ``config/nodes.yaml`` and ``--params``).

Nothing in DIR changes until the run is complete: the nodes write into a
staging folder beside it, which replaces DIR whole at the end (a DIR holding
files that are not a run's is refused, or with ``--overwrite`` only the run's
own files are replaced: :func:`crane_twin.outputs.commit_directory`). A failed or
interrupted run leaves DIR as it was; what it did write (a finished bag,
the logs) goes to DIR itself if DIR was empty or absent, else to
``DIR.partial`` beside it (docs/failure.md). The bag's state is checked on
disk before it is reported, and an unfinished one is rewritten finished.

Domain: a ROS domain of its own is leased (as ``study`` does), unless
``--domain-id`` or ``ROS_DOMAIN_ID`` chooses one (to share it with live
controllers); two runs that meet on one domain stop the younger
(:mod:`crane_twin.nodes.guard`).

The child gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and (unless set)
``RMW_FASTRTPS_PUBLICATION_MODE`` (:func:`child_env` says which and why).
"""
from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from crane_twin.cases import DEFAULT_CASE, parse_case
from crane_twin.cli.options import add_out_arguments, number
from crane_twin.cycle import RUN_DURATION_S
from crane_twin.errors import ConfigError, CraneTwinError
from crane_twin.nodes.rtsched import REAL_TIME_PRIORITY, RECEIVE_PRIORITY_OPTION, helper_priority
from crane_twin.nodes.runid import new_run_id
from crane_twin.outputs import check_target, commit_directory, new_staging, partial_folder
from crane_twin.share import share_file
from crane_twin.stop import STOP_SIGNALS, StopSignals, die_with_parent, mark_reported, signal_label
from crane_twin.study.domains import lease_domain, share_domain

# Built in this order, shut down in this order: the simulator (the source) first, the
# recorder (which records the others) after the comfort node and the trajectory.
NODES = ("simulator", "trajectory", "comfort", "recorder")
#: The processes of a run, ``(log name, nodes)``. As fast as possible: one
#: (an interpreter to start, and Fast DDS delivers within a process without
#: sockets: a third of the CPU of four processes). In real time the consumers
#: get a process of their own: sharing the pacing thread's interpreter, their
#: bursts of intake held the GIL when a block was due (|sim - wall| p99 18 ms
#: against 9 ms in separate processes, docs/ros.md "One process").
ONE_PROCESS = (("nodes", NODES + ("viewer",)),)
REAL_TIME_PROCESSES = (("simulator", ("simulator", "trajectory")), ("consumers", ("comfort", "recorder", "viewer")))
#: Processes started SCHED_BATCH and niced in real time (see _batch_and_die_with_parent), whose
#: Fast DDS receive threads run at the simulator's helper priority (consumers_receive_priority).
REAL_TIME_BATCH = ("consumers",)
#: Their nice value: they yield to ordinary processes (a user's controller) when the cores are
#: short; what they take is buffered (keep-all, a 1 s flow window), what a controller misses is lost.
CONSUMERS_NICE = 5
#: Wall time [s] the nodes get to exit after SIGINT before they are killed.
STOP_GRACE_S = 10.0
#: ROS domain IDs a user may choose (rmw_fastrtps accepts 0-232).
DOMAIN_ID_MIN, DOMAIN_ID_MAX = 0, 232


class RunError(CraneTwinError):
    """A node of the run failed or the run did not finish in time."""


def add_arguments(parser):
    parser.add_argument("--case", default=DEFAULT_CASE, help=f"load case (default {DEFAULT_CASE}; see `crane-twin cases`)")
    add_out_arguments(parser, "output folder: run.mcap, metadata.yaml, report.json, logs/")
    parser.add_argument("--duration", type=number("duration"), default=RUN_DURATION_S,
                        help=f"simulated time [s] (default {RUN_DURATION_S:g}; comfort indices at t = 13 s "
                             "or the end of a shorter run)")
    parser.add_argument("--without", action="append", default=[], choices=["trajectory"],
                        help="do not start this node: `--without trajectory` lets an external controller "
                             "drive /crane/drive_setpoints (the simulator starts holding the first setpoint)")
    parser.add_argument("--real-time", action="store_true", help="pace simulation time to the wall clock")
    parser.add_argument("--lockstep", action="store_true",
                        help="with --without trajectory: after each /crane/joint_states message (stamped t) the "
                             "simulator waits for your controller's JointTrajectory on /crane/drive_setpoints "
                             "stamped >= t (or zero), so the run is reproducible (docs/ros.md, Lock-step)")
    parser.add_argument("--lockstep-timeout", type=number("lockstep_timeout"), default=10.0, metavar="S",
                        help="--lockstep: longest wait for one answer [s of wall time] (default 10)")
    parser.add_argument("--wait-for", action="append", default=[], metavar="NODE",
                        help="a node (e.g. your controller) that must subscribe to one of the simulator's topics, "
                             "matched by DDS, before the simulator integrates, so it hears the run from the first "
                             "block (repeatable; the simulator's wait_for_nodes)")
    parser.add_argument("--config", type=Path, default=None, help="crane parameter file (config/crane.yaml format)")
    parser.add_argument("--params", type=Path, action="append", default=[],
                        help="extra ROS parameter file (node_name: ros__parameters: ...), after config/nodes.yaml")
    parser.add_argument("--timeout", type=number("timeout"), default=None,
                        help="wall-clock limit of the run [s] (default 120 + 10 x duration)")
    parser.add_argument("--quiet", action="store_true", help="do not print the comfort table")
    parser.add_argument("--view", action="store_true",
                        help="serve the run live to Foxglove (WebSocket, ws://127.0.0.1:PORT): robot model, "
                             "TF, markers, accelerations, comfort; add --real-time to watch at the crane's pace")
    parser.add_argument("--view-port", type=number("view_port"), default=8765, metavar="PORT",
                        help="TCP port of the --view server (default 8765)")
    parser.add_argument("--domain-id", type=number("domain_id"), default=None,
                        help=f"ROS domain of the nodes ({DOMAIN_ID_MIN}-{DOMAIN_ID_MAX}; default: ROS_DOMAIN_ID "
                             "if set, else a free domain leased for the run)")


def nodes_config_path() -> Path:
    """The package's ``config/nodes.yaml`` (source tree or installed share dir)."""
    return share_file("config/nodes.yaml")


def run_parameter_file(path: Path, overrides: dict) -> Path:
    """Write ``{node: {parameter: value}}`` as a ROS 2 parameter file (``node: ros__parameters: ...``).

    JSON is YAML's flow syntax, so each value keeps its type for rcl's
    parser (``14.0`` a double, ``true`` a bool, ``"x"`` a string).
    """
    lines = []
    for node, values in overrides.items():
        lines += [f"{node}:", "  ros__parameters:"]
        lines += [f"    {key}: {json.dumps(value)}" for key, value in values.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def node_overrides(args, out: Path) -> dict:
    """Per node, the parameters ``crane-twin run`` sets from its own options."""
    crane = str(args.config.resolve()) if args.config else ""
    without = set(args.without)
    common = {"case": args.case, "crane_config": crane}
    return {
        "simulator": {**common, "duration_s": float(args.duration), "real_time": bool(args.real_time),
                      "wait_for_setpoints": "trajectory" not in without,
                      "lockstep": bool(args.lockstep), "lockstep_timeout_s": float(args.lockstep_timeout),
                      "wait_for_nodes": list(args.wait_for) or [""],
                      "lag_file": str(out / "logs" / "simulator_stats.json")},
        "trajectory": dict(common),
        "comfort": {"duration_s": float(args.duration), "report_file": str(out / "report.json")},
        "recorder": {**common, "output": str(out / "run.mcap"), "end_time_s": float(args.duration)},
        "viewer": {**common, "port": int(getattr(args, "view_port", 8765)), "after_progress": "recorder"},
    }


#: Fast DDS profile of the nodes, a share file: participants announce themselves
#: every 0.25 s (default 3 s) after a 10 x 50 ms initial burst, so nodes started
#: apart find each other at once; reliable writers send heartbeats every 0.1 s
#: (default 3 s), so their samples are acknowledged and let go as they stream
#: instead of 3 s at a time. Transports and everything else keep rmw_fastrtps'
#: defaults.
FASTDDS_PROFILE = "config/fastdds_profile.xml"


def child_env(logs: Path) -> dict:
    """Environment of the nodes: localhost discovery, the Fast DDS profile (fast
    discovery, 0.1 s heartbeats of reliable writers; copied into ``logs``) and the
    Fast DDS publication mode (each unless the user set it).

    Publication mode: synchronous. The nodes share one process, where Fast
    DDS hands a sample to the readers in the publishing call: 9 µs of CPU per
    Imu message published and taken synchronously, 16 µs through the
    asynchronous mode's sending thread (docs/ros.md, "One process"); in
    real time, to a controller in another process, handing each burst to the
    sending thread cost 3x the CPU of sending it in place."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if not (env.get("FASTRTPS_DEFAULT_PROFILES_FILE") or env.get("FASTDDS_DEFAULT_PROFILES_FILE")):
        profile = logs / "fastdds_profile.xml"
        profile.write_bytes(share_file(FASTDDS_PROFILE).read_bytes())
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _batch_and_die_with_parent():
    """preexec_fn of the consumers in real time: :func:`_die_with_parent`, SCHED_BATCH and nice.

    A batch process does not preempt others when it wakes, so the
    simulator's pacing thread is not kept waiting behind a consumer's burst
    of intake; at nice :data:`CONSUMERS_NICE` it also yields its share of the
    CPU to ordinary processes, a controller beside the twin among them (no
    privilege needed for either). Their threads, Fast DDS's included, inherit both.
    """
    _die_with_parent()
    try:
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
    except (AttributeError, OSError):  # not Linux, or refused: normal scheduling
        pass
    with contextlib.suppress(OSError):  # a raise of nice needs no privilege; kept as is if refused
        os.nice(CONSUMERS_NICE)


def consumers_receive_priority(trees) -> int:
    """SCHED_FIFO priority of the consumers' Fast DDS receive threads in real time (0: leave them).

    The simulator's pacing thread waits for a receive thread of theirs that
    holds its shared-memory port's lock (docs/ros.md, "What the pacing
    thread waited for"); at normal priority a busy core preempted it there.
    It gets the priority of the simulator's own helpers, below the pacing
    thread's ``real_time_priority`` as the parameter files set it (``trees``: their
    :func:`crane_twin.nodes.paramfile.load_ros_parameter_file` contents, in the order
    given to the nodes); none if that is 0.
    """
    from crane_twin.nodes.paramfile import node_parameter
    pacing = node_parameter(trees, "simulator", "real_time_priority", REAL_TIME_PRIORITY)
    return helper_priority(pacing) if isinstance(pacing, int) and 0 < pacing <= 99 else 0


def _die_with_parent():
    """preexec_fn: the child gets SIGTERM if crane-twin run dies, and the signals blocked while it
    was spawned (:func:`_spawning`) back (:func:`crane_twin.stop.die_with_parent`)."""
    die_with_parent()


class Child:
    """The nodes' process with its log file.

    ``nodes``: the names of the nodes it holds, whose one-line errors
    (``<node>: error: ...``) name the node that failed.
    """

    def __init__(self, nodes, argv, env, log_path, shown_log_path=None, batch=False):
        self.nodes = tuple(nodes)
        self.log_path = log_path
        #: Where the log will be when the user reads a message (the run's final folder).
        self.shown_log_path = shown_log_path or log_path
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

    def failure(self) -> tuple[str, str]:
        """Why the process exited early: ``(node, text)``, the node's own one-line error (run_nodes'
        ``<node>: error: ...``) if one printed it, else ``(None, the last lines of the log)``."""
        for line in reversed(self.tail(lines=40).splitlines()):
            for node in self.nodes:
                prefix = f"{node}: error: "
                if line.startswith(prefix):
                    return node, f"{line[len(prefix):]} (log: {self.shown_log_path})"
        return None, f"last lines of {self.shown_log_path}:\n{self.tail()}"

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
    if args.lockstep and "trajectory" not in args.without:
        raise ConfigError("--lockstep waits for your controller's answer to each joint state: add --without "
                          "trajectory (the trajectory node publishes the cycle once and answers no tick)")
    if args.lockstep and args.real_time:
        raise ConfigError("--lockstep and --real-time exclude each other: lock-step paces simulation time to "
                          "the controller's answers, --real-time to the wall clock")
    for name in args.wait_for:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
            raise ConfigError(f"--wait-for {name!r}: not a ROS node name (letters, digits and _, not starting "
                              "with a digit; the node's name without its namespace)")
    if args.wait_for and args.domain_id is None and not os.environ.get("ROS_DOMAIN_ID", "").strip():
        # A leased domain is one no other process is on: the wait could only time out.
        raise ConfigError(f"--wait-for {args.wait_for[0]}: without ROS_DOMAIN_ID or --domain-id the run leases "
                          "a free ROS domain of its own, where no node of yours can be; set ROS_DOMAIN_ID (or "
                          "--domain-id) to the domain your node is on")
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
    # Bounded, strict: one line before any node starts. The contents are kept for what the
    # run itself reads from them (consumers_receive_priority).
    trees = [load_ros_parameter_file(p) for p in [nodes_config_path(), *args.params]]
    return check_target(args.out, "run", args.overwrite), trees


@contextlib.contextmanager
def _spawning():
    """Block the stop signals while a child is spawned and registered (the child unblocks them).

    A signal arriving in the middle of Popen would otherwise leave a child
    started but unknown to the stop path; blocked, it is delivered (and
    raises KeyboardInterrupt) right after, with the child in the list.
    """
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


@contextlib.contextmanager
def ros_domain(domain_id=None):
    """The run's ROS domain: ``(id, how chosen, leased)``.

    ``domain_id`` (``--domain-id``) or a set ``ROS_DOMAIN_ID`` is the user's
    choice (a domain shared on purpose, e.g. with live controllers), marked
    in use while the run lasts (:func:`crane_twin.study.domains.share_domain`);
    else a free domain is leased for the run
    (:func:`crane_twin.study.domains.lease_domain`), and ``leased`` is True:
    no other crane-twin run on this host can be on it, so the nodes need not
    wait for other runs' claims (:mod:`crane_twin.nodes.guard`).
    """
    if domain_id is None:
        given = os.environ.get("ROS_DOMAIN_ID", "").strip()
        if given:
            if not given.isdigit() or not DOMAIN_ID_MIN <= int(given) <= DOMAIN_ID_MAX:
                raise ConfigError(f"ROS_DOMAIN_ID={given!r} is not a domain ID; allowed {DOMAIN_ID_MIN}.."
                                  f"{DOMAIN_ID_MAX} (or leave it unset for a free one)")
            domain_id, how = int(given), "ROS_DOMAIN_ID"
    else:
        domain_id, how = int(domain_id), "--domain-id"
    if domain_id is not None:
        with share_domain(domain_id):
            yield domain_id, how, False
        return
    with lease_domain() as leased:
        yield leased, "leased: free on this host; set ROS_DOMAIN_ID or --domain-id to share one", True


def run(args) -> int:
    # First: from here on SIGINT/SIGTERM stop the run through one path.
    with StopSignals() as signals:
        target, param_trees = _check(args)
        with ros_domain(args.domain_id) as (domain, how, leased):
            staging = new_staging(target)
            keep = partial_folder(target)
            try:
                wall, names = _run_nodes(args, staging, target, keep, (domain, how, leased), signals, param_trees)
                return _finish(args, staging, target, wall, names)
            except BaseException as error:
                signals.stopping = True
                _keep_partial(staging, target, keep, error)
                raise


def _run_nodes(args, staging, target, keep, ros, signals, param_trees):
    """Start the nodes with their outputs in ``staging``, wait for the end, stop them all.

    ``ros`` is :func:`ros_domain`'s ``(id, how chosen, leased)``; ``param_trees`` the
    parameter files' contents as :func:`_check` read them. Returns
    the wall time [s] and the node names; raises RunError (a node failed,
    --timeout) or KeyboardInterrupt (SIGINT/SIGTERM) after the stop.
    """
    domain, how, leased = ros
    (staging / "logs").mkdir()
    base = nodes_config_path()
    overrides = node_overrides(args, staging)
    overrides["recorder"]["parameter_files"] = [str(base)] + [str(p.resolve()) for p in args.params]
    run_id = new_run_id()
    env = child_env(staging / "logs")
    env["ROS_DOMAIN_ID"] = str(domain)
    timeout = args.timeout if args.timeout is not None else 120.0 + 10.0 * args.duration
    names = [n for n in NODES if n not in set(args.without)]
    if getattr(args, "view", False):
        from crane_twin.view.server import check_port
        check_port("127.0.0.1", args.view_port)  # a taken port: one line before any node starts
        names.append("viewer")
    guard = {"run_id": run_id, **({"settle_s": 0.0} if leased else {})}
    params = run_parameter_file(staging / "logs" / "run_params.yaml",
                                {name: {**overrides[name], **guard} for name in names})
    files = ["--params-file", str(base)]
    for p in [*(p.resolve() for p in args.params), params]:
        files += ["--params-file", str(p)]
    groups = [(log, [n for n in group if n in names])
              for log, group in (REAL_TIME_PROCESSES if args.real_time else ONE_PROCESS)]
    groups = [(log, group) for log, group in groups if group]
    children = []
    wall0 = time.monotonic()
    try:
        receive = consumers_receive_priority(param_trees) if args.real_time else 0
        for log, group in groups:
            batch = args.real_time and log in REAL_TIME_BATCH
            options = [RECEIVE_PRIORITY_OPTION, str(receive)] if batch and receive else []
            argv = [sys.executable, "-m", "crane_twin.nodes.container", ",".join(group), *options, "--ros-args",
                    *files]
            with _spawning():
                children.append(Child(group, argv, env, staging / "logs" / f"{log}.log",
                                      shown_log_path=keep / "logs" / f"{log}.log",
                                      batch=batch))
        mode = " in real time" if args.real_time else " in lock-step" if args.lockstep else ""
        where = " + ".join(", ".join(group) for _, group in groups)
        print(f"crane-twin run: {args.case}, {args.duration:g} s{mode}, nodes {where} "
              f"({len(groups)} process{'es' if len(groups) > 1 else ''}), ROS domain {domain} ({how}); writing "
              f"beside {target}, moved into place when complete", file=sys.stderr, flush=True)
        _wait(children, staging / "report.json", wall0 + timeout, timeout)
    finally:
        signals.stopping = True  # from here on a signal cannot cut the stop short
        # Nodes without an end of their own (or all, on failure/interrupt): SIGINT, deadline, kill.
        # All at once (each process shuts down in parallel), then one shared deadline.
        for child in children:
            child.interrupt()
        deadline = time.monotonic() + STOP_GRACE_S
        for child in children:
            child.stop(deadline)
    return time.monotonic() - wall0, names


def _keep_partial(staging, target, keep, error):
    """After a failure or an interrupt: make the bag finished (or absent), move what was written
    to ``keep`` and say, from what is on disk, what is where."""
    from crane_twin.bag.check import finish_bag
    bag = finish_bag(staging / "run.mcap")
    replaced = keep != target and keep.exists()
    try:
        commit_directory(staging, keep, "run")
        where = keep
    except CraneTwinError as move_error:
        where = staging
        print(f"crane-twin run: {move_error}; the partial run stays in {staging}", file=sys.stderr)
    what = f"interrupted ({signal_label(error)})" if isinstance(error, KeyboardInterrupt) else "failed"
    old = "" if keep == target else f"; {target} (the earlier run) is unchanged"
    if replaced and where == keep:
        old += f" (an earlier partial run in {keep.name} was replaced)"
    print(f"crane-twin run: {what}; kept what it wrote in {where}: run.mcap: {bag.describe()}{old}",
          file=sys.stderr, flush=True)
    mark_reported(error)


def _finish(args, staging, target, wall, names) -> int:
    """The complete run: check the bag, add the run block to the report, move the folder into place."""
    from crane_twin.bag.check import inspect_bag
    bag = inspect_bag(staging / "run.mcap")
    if not bag.finished:
        raise RunError(f"the recorder exited 0 but left {target / 'run.mcap'} as {bag.describe()}")
    report_path = staging / "report.json"
    report = json.loads(report_path.read_text())
    stats = _read_json(staging / "logs" / "simulator_stats.json")
    report["run"] = {"case": args.case, "duration_s": float(args.duration), "real_time": bool(args.real_time),
                     "wall_s": wall, "bag": str(target / "run.mcap"), "nodes": names,
                     "simulator": stats}
    report_path.write_text(json.dumps(report, indent=2) + "\n")
    commit_directory(staging, target, "run")
    if not args.quiet:
        print(format_report(report))
    rtf = stats.get("real_time_factor") if stats else None
    print(f"crane-twin run: done in {wall:.1f} s wall"
          + (f" (integration real-time factor {rtf:.2f})" if rtf else "")
          + f"; wrote {target / 'run.mcap'} ({bag.describe()}) and {target / 'report.json'}", file=sys.stderr)
    return 0


def _read_json(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _wait(children, report_path, deadline, timeout):
    """Until every process of the nodes ended with 0 and the report exists; RunError on a failure."""
    while True:
        codes = [child.returncode for child in children]
        if all(code == 0 for code in codes) and report_path.is_file():
            return
        for child, code in zip(children, codes):
            if code is None or (code == 0 and any(c is None for c in codes)):
                continue  # running, or done (its nodes' end came) while the others go on
            node, why = child.failure()
            if code == 0:
                raise RunError(f"the nodes exited before the end of the run, without a report: {why}")
            who = f"the process of {', '.join(child.nodes)}" if node is None else f"node {node}"
            raise RunError(f"{who} exited with code {code} before the end of the run: {why}")
        if time.monotonic() > deadline:
            raise RunError(f"the run did not finish within {timeout:g} s of wall time (--timeout); "
                           f"last lines of the log:\n{children[0].tail()}")
        time.sleep(0.05)


def format_report(report) -> str:
    """The comfort report as a text table in the layout of the paper's Tables 6-8."""
    from crane_twin.report.render import format_number, headline, index_table
    header, rows = index_table(report)
    table = [header] + rows
    widths = [max(len(str(r[i])) for r in table) for i in range(len(header))]
    lines = [f"Comfort indices ({report.get('standard')}, {format_number(report.get('duration_s'))} s at "
             f"{format_number(report.get('sample_rate_hz'))} Hz): {headline(report)}"]
    for i, row in enumerate(table):
        lines.append("  ".join(str(c).ljust(w) if j == 0 else str(c).rjust(w) for j, (c, w) in enumerate(zip(row, widths))))
        if i == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)
