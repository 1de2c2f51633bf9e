"""``crane-twin run`` end to end over real DDS on localhost (short runs).

The run of a case equals the in-process ``simulate`` (accelerations and
comfort figures), twice the same; per topic the MCAP holds exactly what was
published; the bag reads back with ``rosbags`` and ``mcap``; SIGINT mid-run
leaves a valid bag; a failing node fails the run with its message.
"""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from crane_twin.bag import open_bag, read_vectors
from crane_twin.comfort import evaluate
from crane_twin.model.parameters import load_parameters
from crane_twin.model.simulator import LOCATIONS, simulate
from crane_twin.robot.frames import LOAD_TOPICS

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"
CASE = "D1-F2-d20-F"
DURATION_S = 2.0
INDICES = ("rms", "crest_factor", "rmq", "kurtosis", "vdv", "t15", "mtvv")


def crane_twin_run(out, *args, timeout=300):
    return subprocess.run([sys.executable, "-c", CLI, "run", "--case", CASE, "--out", str(out), "--quiet", *args],
                          capture_output=True, text=True, timeout=timeout, env=dict(os.environ))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same short run twice."""
    out = []
    for i in range(2):
        d = tmp_path_factory.mktemp(f"run{i}")
        result = crane_twin_run(d, "--duration", str(DURATION_S))
        assert result.returncode == 0, result.stderr[-3000:]
        out.append(d)
    return out


@pytest.fixture(scope="module")
def reference():
    return simulate(load_parameters(), CASE, duration_s=DURATION_S)


def _close(a, b, rel=1e-9):
    if a is None or b is None:
        return a is None and b is None
    return a == pytest.approx(b, rel=rel, abs=1e-15)


def test_ros_run_equals_in_process_simulate(runs, reference):
    reader = open_bag(runs[0] / "run.mcap")
    for loc in LOCATIONS:
        stamps, _, values = read_vectors(reader, f"/crane/{loc}/imu")
        np.testing.assert_array_equal(stamps, reference.accel_time_ns)
        np.testing.assert_allclose(values, reference.acceleration[loc], rtol=1e-9, atol=0)
    online = json.loads((runs[0] / "report.json").read_text())
    offline = evaluate(reference.acceleration, reference.accel_rate_hz)
    assert online["duration_s"] == pytest.approx(offline["duration_s"], rel=1e-12)
    for loc in LOCATIONS:
        for axis in "xyz":
            for index in INDICES:
                assert _close(online["locations"][loc][axis][index], offline["locations"][loc][axis][index]), \
                    (loc, axis, index)
        for index in ("pv_rms", "pv_vdv"):
            assert _close(online["locations"][loc][index], offline["locations"][loc][index])
    for index in ("sv_rms", "sv_vdv", "t15"):
        assert _close(online[index], offline[index]), index
    assert online["comfort_class"] == offline["comfort_class"]
    assert online["run"]["case"] == CASE


def test_loads_topics_equal_simulates_loads(runs, reference):
    """/crane/loads/<joint> carries simulate's reaction force and moment, link frame, stamps and all."""
    reader = open_bag(runs[0] / "run.mcap")
    assert reference.loads_time_ns.size == int(DURATION_S * 200)
    for j, topic in enumerate(LOAD_TOPICS):
        for field, expected in (("wrench.force", reference.reaction_force), ("wrench.torque", reference.reaction_moment)):
            stamps, _, values = read_vectors(reader, topic, field)
            np.testing.assert_array_equal(stamps, reference.loads_time_ns)
            np.testing.assert_allclose(values, expected[:, j], rtol=1e-9, atol=0)
    frames = {}
    for topic, _type, data, _log in reader.messages():
        if topic in LOAD_TOPICS and topic not in frames:
            # CDR: 4-byte encapsulation, stamp (sec, nanosec), then frame_id as length + bytes + NUL
            length = int.from_bytes(data[12:16], "little")
            frames[topic] = bytes(data[16:16 + length - 1]).decode()
    assert frames == LOAD_TOPICS


def test_two_runs_give_the_same_figures(runs):
    a, b = (open_bag(r / "run.mcap") for r in runs)
    for topic in [f"/crane/{loc}/imu" for loc in LOCATIONS] + [f"/crane/comfort/weighted/{loc}" for loc in LOCATIONS]:
        va, vb = read_vectors(a, topic), read_vectors(b, topic)
        np.testing.assert_array_equal(va.stamps_ns, vb.stamps_ns)
        np.testing.assert_array_equal(va.values, vb.values)
    ra, rb = (json.loads((r / "report.json").read_text()) for r in runs)
    for key in ("run", "online"):
        ra.pop(key), rb.pop(key)
    assert ra == rb


def test_no_message_is_lost(runs):
    reader = open_bag(runs[0] / "run.mcap")
    counts = {}
    for topic, _type, _data, _log in reader.messages():
        counts[topic] = counts.get(topic, 0) + 1
    n_acc, n_joint = int(DURATION_S * 1000), int(DURATION_S * 100)
    expected = {"/clock": int(DURATION_S * 100), "/crane/joint_states": n_joint, "/crane/drive_setpoints": 1,
                "/crane/comfort": int(DURATION_S * 10), "/crane/comfort/report": 1,
                **{f"/crane/{loc}/imu": n_acc for loc in LOCATIONS},
                **{f"/crane/comfort/weighted/{loc}": n_acc for loc in LOCATIONS},
                # the viewers' topics: running RMS with the diagnostics, TF per joint sample (derived
                # from the joint states where tf2_msgs is missing), markers at 30 Hz from t = 1 ms on
                **{f"/crane/comfort/running_rms/{loc}": int(DURATION_S * 10) for loc in LOCATIONS},
                "/tf": n_joint, "/tf_static": 1, "/robot_description": 1, "/crane/markers": int(DURATION_S * 30) + 1,
                **dict.fromkeys(LOAD_TOPICS, int(DURATION_S * 200))}
    assert counts == expected
    # and each stream is complete and in order: consecutive stamps one period apart
    stamps, _, _ = read_vectors(reader, "/crane/seat/imu")
    assert np.all(np.diff(stamps) == 1_000_000)


def test_bag_metadata_names_the_case_and_parameters(runs):
    reader = open_bag(runs[0] / "run.mcap")
    meta = reader.crane_twin
    assert meta["case"] == CASE
    assert "package_version" in meta
    assert meta["parameters"]["crane"]  # the full crane parameter set
    assert any(path.endswith("nodes.yaml") for path in meta["parameters"]["nodes"])


def test_independent_readers_decode_every_message(runs):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    bag_dir = runs[0]
    total = 0
    with AnyReader([bag_dir]) as reader:
        for connection, _timestamp, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            total += 1
    assert total == sum(1 for _ in open_bag(bag_dir / "run.mcap").messages()) > 0
    with open(bag_dir / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        n = sum(1 for _ in reader.iter_decoded_messages())
        assert reader.get_summary().statistics.message_count == n == total


def test_without_trajectory_the_twin_holds_its_equilibrium(tmp_path):
    result = crane_twin_run(tmp_path, "--duration", "1.2", "--without", "trajectory")
    assert result.returncode == 0, result.stderr[-3000:]
    reader = open_bag(tmp_path / "run.mcap")
    assert "/crane/drive_setpoints" not in reader.topics() or not list(reader.messages(["/crane/drive_setpoints"]))
    _, _, seat = read_vectors(reader, "/crane/seat/imu")
    assert len(seat) == 1200 and np.abs(seat).max() < 1e-6


def test_sigint_mid_run_leaves_a_valid_bag(tmp_path):
    """Started as ``crane-twin run ... &`` in a script would be, with SIGINT ignored: SIGINT still
    stops it (issue 11), and its last line says what is on disk, as checked."""
    proc = subprocess.Popen([sys.executable, "-c", CLI, "run", "--case", CASE, "--out", str(tmp_path), "--quiet",
                             "--duration", "30"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ), preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    deadline = time.monotonic() + 120

    def log_text():  # the run writes beside --out until it is complete
        logs = list(tmp_path.parent.glob(f".staging-{tmp_path.name}-*/logs/nodes.log"))
        return logs[0].read_text() if logs else ""
    while time.monotonic() < deadline and "integrating" not in log_text():
        time.sleep(0.1)
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    reader = open_bag(tmp_path / "run.mcap")
    assert reader.complete and not reader.warnings
    n = sum(1 for _ in reader.messages(["/crane/seat/imu"]))
    assert 0 < n < 30_000
    from mcap.reader import make_reader
    with open(tmp_path / "run.mcap", "rb") as f:
        total = make_reader(f).get_summary().statistics.message_count
    assert total > n
    assert f"kept what it wrote in {tmp_path}: run.mcap: finished MCAP, {total} messages (checked" in err


def test_a_failing_node_fails_the_run_with_its_message(tmp_path):
    params = tmp_path / "bad.yaml"
    params.write_text("comfort:\n  ros__parameters:\n    standard: iso9999\n")
    result = crane_twin_run(tmp_path / "out", "--duration", "1", "--params", str(params), timeout=120)
    assert result.returncode == 2
    assert "node comfort exited with code 2" in result.stderr and "standard" in result.stderr
    assert "Traceback" not in result.stderr


def test_a_run_too_short_for_a_report_ends_at_once_with_the_reason(tmp_path):
    """Shorter than one running-RMS integration time (1 s): no report can be made, so the
    comfort node ends (exit 2) at the report instant instead of leaving the run waiting
    for --timeout; the bag written so far stays readable."""
    from mcap.reader import make_reader
    started = time.monotonic()
    result = crane_twin_run(tmp_path, "--duration", "0.3", timeout=120)
    assert result.returncode == 2
    assert "record too short" in result.stderr and "need at least 1000" in result.stderr
    assert "Traceback" not in result.stderr
    assert time.monotonic() - started < 60
    with open(tmp_path / "run.mcap", "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count > 0


def test_bad_arguments_are_refused(tmp_path):
    result = crane_twin_run(tmp_path, "--duration", "-3")
    assert result.returncode == 2 and "--duration" in result.stderr
    result = subprocess.run([sys.executable, "-c", CLI, "run", "--case", "D9-F1-d0-F", "--out", str(tmp_path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "D1-F2-d20-F" in result.stderr


@pytest.mark.wallclock  # asserts wall-clock timing: make test runs it after the parallel part, alone
def test_real_time_mode_paces_simulation_to_the_wall_clock(tmp_path):
    result = crane_twin_run(tmp_path, "--duration", "1.5", "--real-time")
    assert result.returncode == 0, result.stderr[-3000:]
    stats = json.loads((tmp_path / "report.json").read_text())["run"]["simulator"]
    lag = stats["lag"]
    assert lag["blocks"] == 749 and 0 <= lag["p50_ms"] <= lag["p99_ms"] <= lag["max_ms"]
    # Paced as a real-time Gazebo: a block is integrated once the wall clock reaches
    # its start, so simulation time leads by at most one block (2 ms), never more.
    assert lag["block_ms"] == 2.0 and lag["ahead"]["max_ms"] <= lag["block_ms"]
    assert 0 <= lag["blocks_over_5ms"] <= lag["blocks"]
    assert stats["wall_s"] >= 1.5 - lag["block_ms"] / 1e3
    # The threads the pacing thread waits on (the GIL's, Fast DDS's locks) are raised just below it.
    log = (tmp_path / "logs" / "simulator.log").read_text()
    if "SCHED_FIFO priority 50" in log:  # where SCHED_FIFO is permitted (see the test below)
        m = re.search(r"the process's (\d+) other threads \(executor, Fast DDS\) at 45(; refused: .*)?$", log, re.M)
        assert m and int(m.group(1)) >= 5 and not m.group(2), log[-3000:]
        # ... and so are the consumers' shared-memory receive threads, which hold their port's lock.
        consumers = (tmp_path / "logs" / "consumers.log").read_text()
        m = re.search(r"^\[comfort\+recorder\] Fast DDS receive threads at SCHED_FIFO 45: (.*)$", consumers, re.M)
        assert m and "dds.shm." in m.group(1) and "refused" not in m.group(1), consumers[-3000:]


def test_the_consumers_process_in_real_time_is_batch_scheduled_and_niced():
    """What crane-twin run starts its consumers with in real time: SCHED_BATCH (no wake-up
    preemption of the pacing thread) and nice 5 (a controller beside the twin comes first)."""
    from crane_twin.cli.run import CONSUMERS_NICE, _batch_and_die_with_parent
    probe = "import os; print(os.sched_getscheduler(0) == os.SCHED_BATCH, os.nice(0))"
    out = subprocess.run([sys.executable, "-c", probe], preexec_fn=_batch_and_die_with_parent, capture_output=True,
                         text=True, timeout=60)
    assert out.stdout.split() == ["True", str(min(19, os.nice(0) + CONSUMERS_NICE))], out.stderr


def test_the_consumers_receive_threads_get_the_simulators_helper_priority(tmp_path):
    """Below the pacing thread's real_time_priority as rclpy resolves it from the parameter files
    (a later file overrides an earlier one; the node's own section beats a wildcard in any file);
    none if it is 0."""
    from crane_twin.cli.run import consumers_receive_priority as from_trees
    from crane_twin.cli.run import nodes_config_path
    from crane_twin.nodes.paramfile import load_ros_parameter_file

    def consumers_receive_priority(files):
        return from_trees([load_ros_parameter_file(f) for f in files])
    base = nodes_config_path()  # simulator: real_time_priority: 50
    assert consumers_receive_priority([base]) == 45
    mine = tmp_path / "mine.yaml"
    mine.write_text("simulator:\n  ros__parameters:\n    real_time_priority: 80\n")
    assert consumers_receive_priority([base, mine]) == 75
    off = tmp_path / "off.yaml"
    off.write_text("simulator:\n  ros__parameters:\n    real_time_priority: 0\n")
    assert consumers_receive_priority([base, mine, off]) == 0
    # A wildcard does not beat the simulator's own section in config/nodes.yaml (rclpy's rule) ...
    wild = tmp_path / "wild.yaml"
    wild.write_text("/**:\n  ros__parameters:\n    real_time_priority: 80\n")
    assert consumers_receive_priority([base, wild]) == 45
    # ... nor does a later file's wildcard beat an earlier file's own section.
    assert consumers_receive_priority([base, mine, wild]) == 75
    nested = tmp_path / "nested.yaml"
    nested.write_text("/:\n  simulator:\n    ros__parameters:\n      real_time_priority: 60\n")
    assert consumers_receive_priority([base, nested]) == 55


def _simulator_alone(*params, prefix=(), timeout=120):
    """``crane_twin.nodes.simulator`` by itself for 0.3 s (no consumers, no setpoints), with ``-p`` params."""
    argv = [*prefix, sys.executable, "-m", "crane_twin.nodes.simulator", "--ros-args", "-p", "consumers:=['']",
            "-p", "wait_for_setpoints:=false", "-p", "duration_s:=0.3"]
    for p in params:
        argv += ["-p", p]
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=dict(os.environ))


@pytest.mark.wallclock  # asserts wall-clock timing: make test runs it after the parallel part, alone
@pytest.mark.skipif(shutil.which("setpriv") is None, reason="needs util-linux setpriv to drop CAP_SYS_NICE")
def test_real_time_without_the_right_to_sched_fifo_warns_and_paces_anyway(tmp_path):
    """Where SCHED_FIFO is refused (no CAP_SYS_NICE, no rtprio limit) the simulator says so
    in one warning naming the parameter and the remedy, and paces with normal scheduling."""
    lag_file = tmp_path / "lag.json"
    result = _simulator_alone("real_time:=true", f"lag_file:={lag_file}",
                              prefix=("setpriv", "--bounding-set", "-sys_nice", "--inh-caps", "-sys_nice"))
    assert result.returncode == 0, result.stderr[-3000:]
    log = result.stdout + result.stderr
    assert "real_time_priority 50 refused" in log and "CAP_SYS_NICE" in log
    assert "SCHED_FIFO priority 50" not in log
    assert "busy at the start" not in log  # share_busy_cpu only with SCHED_FIFO
    lag = json.loads(lag_file.read_text())["lag"]
    assert lag["blocks"] == 149 and lag["ahead"]["max_ms"] <= lag["block_ms"]


@pytest.mark.wallclock  # runs SCHED_FIFO threads in real time: alone, after the parallel part
def test_cpu_affinity_puts_every_thread_of_the_simulator_on_the_cpus_given():
    cpu = sorted(os.sched_getaffinity(0))[-1]
    result = _simulator_alone("real_time:=true", f"cpu_affinity:=[{cpu}]")
    assert result.returncode == 0, result.stderr[-3000:]
    log = result.stdout + result.stderr
    assert f"the process's threads on CPU {cpu} (cpu_affinity)\n" in log and "refused" not in log, log[-3000:]


@pytest.mark.wallclock  # a busy loop and SCHED_FIFO threads in real time: alone, after the parallel part
@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="a CPU to choose needs two")
def test_beside_a_busy_loop_the_simulator_runs_on_its_cpu_unless_told_otherwise():
    cpu = sorted(os.sched_getaffinity(0))[-1]
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        os.sched_setaffinity(hog.pid, {cpu})  # not preexec_fn: unsafe in a process with threads
        chosen = _simulator_alone("real_time:=true")
        left = _simulator_alone("real_time:=true", "share_busy_cpu:=false")
    finally:
        hog.kill()
        hog.wait()
    assert chosen.returncode == 0 and left.returncode == 0, (chosen.stderr + left.stderr)[-3000:]
    log = chosen.stdout + chosen.stderr
    assert f"CPU {cpu} is taken by a CPU-bound process" in log, log[-3000:]
    assert f"the process's threads on CPU {cpu} (share_busy_cpu)\n" in log, log[-3000:]
    assert "busy at the start" not in left.stdout + left.stderr and "threads on CPU" not in left.stdout + left.stderr


def test_a_cpu_this_process_may_not_use_is_refused_in_one_line():
    allowed = sorted(os.sched_getaffinity(0))
    result = _simulator_alone(f"cpu_affinity:=[{max(allowed) + 1}]")
    assert result.returncode == 2
    assert f"parameter 'cpu_affinity' = [{max(allowed) + 1}]: give distinct CPUs from {allowed}" in result.stderr
    assert "Traceback" not in result.stderr


def test_recorder_discovers_foreign_topics_with_their_qos(tmp_path):
    """``discover: true``: a topic that is in no list is recorded, with its publisher's QoS."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from crane_twin.bag.rosbag2_meta import parse_qos_yaml
    bag = tmp_path / "foreign.mcap"
    rec = subprocess.Popen([sys.executable, "-m", "crane_twin.nodes.recorder", "--ros-args", "-p", f"output:={bag}",
                            "-p", "discover:=true", "-p", "topics:=['']"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=dict(os.environ))
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("foreign_talker", context=context)
        latched = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        pub = node.create_publisher(String, "/foreign/chatter", latched)
        for i in range(5):
            pub.publish(String(data=f"hello {i}"))
        # transient-local: the recorder gets all five whenever it subscribes
        deadline = time.monotonic() + 60
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pub.get_subscription_count() == 1, "the recorder never subscribed"
        time.sleep(1.0)
    finally:
        rec.send_signal(signal.SIGINT)
        out, _ = rec.communicate(timeout=60)
        rclpy.try_shutdown(context=context)
    assert rec.returncode == 0, out
    reader = open_bag(bag)
    assert reader.topics() == {"/foreign/chatter": "std_msgs/msg/String"}
    assert sum(1 for _ in reader.messages()) == 5
    offered = parse_qos_yaml(reader.channel_metadata("/foreign/chatter")["offered_qos_profiles"])
    # (DDS discovery carries no history depth: rosbag2 records 0 there too)
    assert offered[0]["durability"] == "transient_local" and offered[0]["reliability"] == "reliable"


def test_published_bytes_are_what_rclpy_serializes_of_the_same_message(runs):
    """The simulator's and comfort node's template bytes, recorded raw, equal rclpy's serialization of
    the decoded message (every message of each stream; alignment gaps aside, which rmw leaves as its
    buffer held them) and hold the in-process run's values bit for bit."""
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState

    reader = open_bag(runs[0] / "run.mcap")
    types = {"/clock": Clock, "/crane/joint_states": JointState,
             **{f"/crane/{loc}/imu": Imu for loc in LOCATIONS},
             **{f"/crane/comfort/weighted/{loc}": Vector3Stamped for loc in LOCATIONS}}
    seen = dict.fromkeys(types, 0)
    for topic, _type, data, _log in reader.messages(list(types)):
        theirs = serialize_message(deserialize_message(data, types[topic]))
        assert len(theirs) == len(data), topic
        differ = np.flatnonzero(np.frombuffer(theirs, np.uint8) != np.frombuffer(data, np.uint8))
        # only padding may differ: ours is zero there
        assert not np.frombuffer(data, np.uint8)[differ].any(), (topic, differ)
        seen[topic] += 1
    assert all(seen.values()), seen
