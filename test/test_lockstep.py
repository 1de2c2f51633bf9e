"""Lock-step with a controller (issue 15 items 3-4): reproducible runs, and every way an answer can be wrong.

In-process (no DDS): the wait's rules (which times are ticks, zero and past
stamps, one answer per tick, the checks, the timeout, the stop) on a
simulator node that is never spun. Over real DDS (``crane-twin run
--without trajectory --lockstep`` with a controller of
test/lockstep_controllers.py in a process of its own): two runs of the
example controller, the second beside a busy core, and one stamping with
``get_clock().now()`` under ``use_sim_time``, record bit-identical joint
states and seat Imu messages, equal to the in-process pipeline fed the
recorded answers at their ticks; each bad answer ends the run with exit 2,
one line naming it and the tick, and a finished bag; SIGINT during a wait
leaves a finished bag and exit 130.
"""
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from crane_twin.bag import open_bag
from crane_twin.bag.check import inspect_bag
from crane_twin.cycle import DRIVE_NAMES
from crane_twin.errors import ConfigError
from crane_twin.examples.controller import F_CASE_START

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"
CONTROLLERS = Path(__file__).with_name("lockstep_controllers.py")
CASE = "D1-F2-d20-F"
MS = 1_000_000


def trajectory(stamp_ns, positions=F_CASE_START, names=DRIVE_NAMES):
    from crane_twin.nodes.convert import trajectory_msg
    pos = np.asarray([positions], float)
    return trajectory_msg(names, [50 * MS], pos, 0 * pos, 0 * pos, stamp_ns=stamp_ns)


# ---------------------------------------------------------------- in-process: the wait's rules
@pytest.fixture
def sim(context):
    from rclpy.parameter import Parameter

    from crane_twin.nodes.simulator import SimulatorNode
    node = SimulatorNode(context=context, parameter_overrides=[
        Parameter("lockstep", value=True), Parameter("lockstep_timeout_s", value=0.2),
        Parameter("consumers", value=[""]), Parameter("duration_s", value=0.05)])
    yield node
    node.destroy_node()


def test_a_tick_waits_for_an_answer_stamped_at_or_after_it(sim):
    from crane_twin.nodes.lockstep import LockstepError
    ls, stop = sim.lockstep, threading.Event()
    assert sim.block_steps == 100 and ls.tick_ns == 10 * MS
    assert ls.wait(0, stop) and ls.wait(5 * MS, stop)  # no tick: the start, inside a tick
    ls._on_answer(trajectory(5 * MS))  # stamped before the tick: ignored, counted
    ls._on_answer(trajectory(0))       # zero: answers the tick, starts at it
    assert ls.wait(10 * MS, stop)
    assert ls.stats()["stale_answers"] == 1 and ls.stats()["ticks"] == 1
    times = sim.stream.interpolator.knots[0]
    assert times[-2:].tolist() == [10 * MS, 60 * MS]  # replaced from the tick on (ros2_control)
    assert ls.wait(10 * MS, stop)  # answered already (the retry after flow control)
    ls._on_answer(trajectory(35 * MS))  # a later stamp answers too, starting there
    assert ls.wait(20 * MS, stop)
    assert sim.stream.interpolator.knots[0][-2:].tolist() == [35 * MS, 85 * MS]
    assert ls.wait(50 * MS, stop)  # the run's end (duration 0.05 s) needs no answer
    ls._on_answer(trajectory(5 * MS))
    started = time.monotonic()
    with pytest.raises(LockstepError) as err:
        ls.wait(30 * MS, stop)
    assert 0.2 <= time.monotonic() - started < 2.0
    text = str(err.value)
    for words in ("/crane/drive_setpoints", "t = 0.030 s", "within 0.2 s", "lockstep_timeout_s",
                  "--lockstep-timeout", "1 answer arrived stamped before its tick (the last stamped 0.005 s"):
        assert words in text, text
    stop.set()
    assert ls.wait(40 * MS, stop) is False  # SIGINT / the end of the node: the wait ends at once


@pytest.mark.parametrize("msg, words", [
    (lambda: trajectory(10 * MS, [0.0, math.nan, 1.0, 4.0, 0.0]), ["nan in positions of point 0 (joint psi_c2)"]),
    (lambda: trajectory(10 * MS, names=("psi_c1", "psi_c2", "psi_c3", "z_c4", "psi_c9")),
     ["psi_c9", "must be exactly the drives"]),
], ids=["nan", "unknown-joint"])
def test_a_bad_answer_is_named_with_its_tick(sim, msg, words):
    from crane_twin.nodes.lockstep import LockstepError
    before = [k.copy() for k in sim.stream.interpolator.knots]
    sim.lockstep._on_answer(msg())
    with pytest.raises(LockstepError) as err:
        sim.lockstep.wait(10 * MS, threading.Event())
    assert "the answer to the tick at t = 0.010 s on /crane/drive_setpoints" in str(err.value)
    for word in words:
        assert word in str(err.value), str(err.value)
    for mine, theirs in zip(sim.stream.interpolator.knots, before):
        np.testing.assert_array_equal(mine, theirs)  # nothing applied


def test_lockstep_parameters_are_checked():
    from crane_twin.nodes.lockstep import lockstep_block_steps
    assert lockstep_block_steps(0, 100, 100, False) == 100
    assert lockstep_block_steps(20, 100, 1000, False) == 20
    assert lockstep_block_steps(0, 50, 100, False) == 200
    for args, word in (((0, 100, 100, True), "real_time"), ((0, 100, 50, False), "clock_rate_hz"),
                       ((30, 100, 100, False), "block_steps")):
        with pytest.raises(ConfigError, match=word):
            lockstep_block_steps(*args)


# ---------------------------------------------------------------- over DDS
def lockstep_run(out, mode, *args, duration=1.5, busy=False, timeout_s=10.0):
    """``crane-twin run --without trajectory --lockstep`` beside controller ``mode``; (result, controller log)."""
    env = dict(os.environ)
    controller = subprocess.Popen([sys.executable, str(CONTROLLERS), mode], stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True, env=env)
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy else None
    try:
        result = subprocess.run([sys.executable, "-c", CLI, "run", "--case", CASE, "--out", str(out), "--quiet",
                                 "--duration", str(duration), "--without", "trajectory", "--lockstep",
                                 "--lockstep-timeout", str(timeout_s), *args],
                                capture_output=True, text=True, timeout=300, env=env)
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
        controller.send_signal(signal.SIGINT)
        log, _ = controller.communicate(timeout=60)
    return result, log


def raw(bag, topic):
    return [data for _, _, data, _ in open_bag(bag).messages([topic])]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The example controller twice (the second beside a busy core), and stamping with its sim-time clock."""
    out = {}
    for name, mode, busy in (("a", "example", False), ("b", "example", True), ("clock", "clock", False)):
        d = tmp_path_factory.mktemp(name)
        result, log = lockstep_run(d, mode, busy=busy)
        assert result.returncode == 0, result.stderr[-3000:] + log[-2000:]
        out[name] = d
    return out


def test_lockstep_runs_are_bit_identical(runs):
    for topic in ("/crane/joint_states", "/crane/seat/imu"):
        a = raw(runs["a"] / "run.mcap", topic)
        assert len(a) == {"/crane/joint_states": 150, "/crane/seat/imu": 1500}[topic]
        assert raw(runs["b"] / "run.mcap", topic) == a, f"{topic}: a busy core changed the run"
        assert raw(runs["clock"] / "run.mcap", topic) == a, f"{topic}: get_clock().now() stamps changed the run"


def test_the_example_controller_drives_the_twin_at_its_ticks(runs):
    """The bag equals the in-process pipeline fed the recorded answers at their ticks, and the drive moved."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu, JointState
    from trajectory_msgs.msg import JointTrajectory

    from crane_twin.model.parameters import load_parameters
    from crane_twin.nodes.convert import time_ns, trajectory_knots
    from crane_twin.runtime.pipeline import TwinStream
    bag = runs["a"] / "run.mcap"
    answers = {}
    for data in raw(bag, "/crane/drive_setpoints"):
        msg = deserialize_message(data, JointTrajectory)
        answers[time_ns(msg.header.stamp)] = msg
    ticks = [k * 10 * MS for k in range(1, 150)]  # the last joint state (1.5 s, the end) needs no answer
    assert set(ticks) <= set(answers), "the recorder lost answers"
    stream = TwinStream(load_parameters(), CASE, 10, 100)
    q, seat = [], []
    for _ in range(150):
        block = stream.advance(100)
        q.append(block.q[-1])
        seat.extend(block.acceleration["seat"].tolist())
        if stream.time_ns in ticks:
            stream.replace(*trajectory_knots(answers[stream.time_ns], stream.drive_names, stream.time_ns))
    joints = [deserialize_message(d, JointState) for d in raw(bag, "/crane/joint_states")]
    assert [time_ns(m.header.stamp) for m in joints] == [k * 10 * MS for k in range(1, 151)]
    np.testing.assert_array_equal(np.array([m.position for m in joints]), np.array(q))
    imu = [deserialize_message(d, Imu).linear_acceleration for d in raw(bag, "/crane/seat/imu")]
    np.testing.assert_array_equal(np.array([[v.x, v.y, v.z] for v in imu]), np.array(seat))
    # the move: psi_c1 by 0.3 rad from 0.2 s to 1.2 s, then held (within the drive's compliance)
    slew = np.array([m.position[6] for m in joints])
    assert abs(slew[10]) < 1e-3 and abs(slew[-1] - 0.3) < 0.02


@pytest.mark.parametrize("mode, words", [
    ("silent", ["no answer on /crane/drive_setpoints to the tick at t = 0.010 s", "within 1 s of wall time",
                "sent nothing for this tick", "--lockstep-timeout"]),
    ("past", ["no answer on /crane/drive_setpoints to the tick at t = 0.010 s", "arrived stamped before its tick",
              "the last stamped 0.009 s", "--lockstep-timeout"]),
    ("nan", ["the answer to the tick at t = 0.500 s on /crane/drive_setpoints", "/example_controller",
             "nan in positions of point 0 (joint psi_c2)"]),
    ("unknown", ["the answer to the tick at t = 0.010 s on /crane/drive_setpoints", "psi_c9"]),
    ("two", ["/crane/drive_setpoints has 2 publishers", "/controller_a, /controller_b"]),
])
def test_a_bad_answer_ends_the_run_with_one_line_and_a_finished_bag(tmp_path, mode, words):
    result, log = lockstep_run(tmp_path, mode, duration=1.0, timeout_s=1.0)
    assert result.returncode == 2, result.stderr[-3000:] + log[-2000:]
    assert "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and errors[0].startswith("crane-twin run: error: node simulator exited with code 2"), \
        result.stderr
    for word in words:
        assert word in errors[0], errors[0]
    state = inspect_bag(tmp_path / "run.mcap")
    assert state.finished, state.describe()
    assert f"kept what it wrote in {tmp_path}: run.mcap: finished MCAP" in result.stderr
    if mode in ("silent", "past", "unknown"):  # stopped at the first tick: its joint state is in the bag
        assert len(raw(tmp_path / "run.mcap", "/crane/joint_states")) == 1


def test_sigint_during_a_lockstep_wait_leaves_a_finished_bag(tmp_path):
    controller = subprocess.Popen([sys.executable, str(CONTROLLERS), "silent"], stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True, env=dict(os.environ))
    try:
        proc = subprocess.Popen([sys.executable, "-c", CLI, "run", "--case", CASE, "--out", str(tmp_path), "--quiet",
                                 "--duration", "1", "--without", "trajectory", "--lockstep",
                                 "--lockstep-timeout", "120"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, env=dict(os.environ))
        deadline = time.monotonic() + 120

        def log_text():
            logs = list(tmp_path.parent.glob(f".staging-{tmp_path.name}-*/logs/nodes.log"))
            return logs[0].read_text() if logs else ""
        while time.monotonic() < deadline and "integrating" not in log_text():
            time.sleep(0.1)
        time.sleep(1.0)  # waiting for the first tick's answer
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=120)
    finally:
        controller.send_signal(signal.SIGINT)
        controller.communicate(timeout=60)
    assert proc.returncode == 130, err[-2000:]
    assert inspect_bag(tmp_path / "run.mcap").finished
    assert len(raw(tmp_path / "run.mcap", "/crane/joint_states")) == 1
    assert f"kept what it wrote in {tmp_path}: run.mcap: finished MCAP" in err


# ---------------------------------------------------------------- real time: a named listener hears the first block
LISTENER = r'''
import sys, time, rclpy
from sensor_msgs.msg import Imu
rclpy.init()
node = rclpy.create_node("late_listener")
stamps = []
node.create_subscription(Imu, "/crane/seat/imu", lambda m: stamps.append(m.header.stamp.nanosec), 1000)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end and len(stamps) < 100:
    rclpy.spin_once(node, timeout_sec=0.05)
print(min(stamps) if stamps else -1, len(stamps), flush=True)
'''


@pytest.mark.wallclock
def test_a_node_waited_for_hears_the_first_block_and_one_never_started_is_named(tmp_path):
    """``--wait-for NODE``: the run integrates only once NODE's subscription is matched, so a
    listener started 2 s after the run still receives the first seat Imu (t = 1 ms); a node that
    never comes ends the run with exit 2 and one line naming it."""
    out = tmp_path / "run"
    run = subprocess.Popen([sys.executable, "-c", CLI, "run", "--case", CASE, "--duration", "1.2", "--quiet",
                            "--real-time", "--wait-for", "late_listener", "--out", str(out)],
                           env=dict(os.environ), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(2.0)
    listener = subprocess.run([sys.executable, "-c", LISTENER, "30"], env=dict(os.environ), capture_output=True,
                              text=True, timeout=60)
    log, _ = run.communicate(timeout=120)
    assert run.returncode == 0, log
    first_ns, count = (int(x) for x in listener.stdout.split())
    assert first_ns == 1 * MS and count == 100, listener.stdout + listener.stderr

    params = tmp_path / "short.yaml"
    params.write_text("simulator:\n  ros__parameters:\n    setpoint_timeout_s: 2.0\n")
    gone = subprocess.run([sys.executable, "-c", CLI, "run", "--case", CASE, "--duration", "0.3", "--quiet",
                           "--wait-for", "never_started", "--params", str(params), "--out", str(tmp_path / "r2")],
                          env=dict(os.environ), capture_output=True, text=True, timeout=120)
    assert gone.returncode == 2, gone.stdout + gone.stderr
    assert "a subscription of never_started on one of" in gone.stderr and "wait_for_nodes" in gone.stderr
    assert "Traceback" not in gone.stderr


def test_wait_for_takes_node_names_only_and_a_shared_domain(tmp_path):
    bad = subprocess.run([sys.executable, "-c", CLI, "run", "--wait-for", "my/controller", "--out",
                          str(tmp_path / "r")], env=dict(os.environ), capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "not a ROS node name" in bad.stderr and "Traceback" not in bad.stderr
    alone = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    leased = subprocess.run([sys.executable, "-c", CLI, "run", "--wait-for", "my_controller", "--out",
                             str(tmp_path / "r")], env=alone, capture_output=True, text=True, timeout=60)
    assert leased.returncode == 2 and "leases a free ROS domain of its own" in leased.stderr, leased.stderr
    assert "set ROS_DOMAIN_ID (or --domain-id)" in leased.stderr and not (tmp_path / "r").exists()
