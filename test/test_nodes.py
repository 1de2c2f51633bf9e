"""The nodes' pieces without a running graph: numerics pipeline vs simulate,
message conversions, parameter files and parameter handling."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from crane_twin.cycle import DRIVE_NAMES, operating_cycle
from crane_twin.model.simulator import simulate
from crane_twin.runtime.pipeline import TwinStream, allowed_rates

CASE = "D1-F2-d20-F"
ROOT = Path(__file__).resolve().parents[1]


def test_pipeline_equals_simulate_for_any_block_sizes(params):
    """The simulator node's block-by-block numerics give simulate's streams exactly."""
    duration = 0.4
    ref = simulate(params, CASE, duration_s=duration)
    stream = TwinStream(params, CASE)
    cyc = stream.sim.trajectory
    stream.replace(0, cyc.times_ns, cyc.positions, cyc.velocities, cyc.accelerations)
    rng = np.random.default_rng(4)
    blocks, left = [], int(round(duration * 1e4))
    while left:
        n = int(min(left, rng.integers(1, 400)))
        blocks.append(stream.advance(n))
        left -= n
    t = np.concatenate([b.accel_time_ns for b in blocks])
    np.testing.assert_array_equal(t, ref.accel_time_ns)
    for loc in ref.acceleration:
        np.testing.assert_array_equal(np.concatenate([b.acceleration[loc] for b in blocks]), ref.acceleration[loc])
        np.testing.assert_array_equal(np.concatenate([b.angular_velocity[loc] for b in blocks]),
                                      ref.angular_velocity[loc])
        np.testing.assert_array_equal(np.concatenate([b.orientation[loc] for b in blocks]), ref.orientation[loc])
    np.testing.assert_array_equal(np.concatenate([b.joint_time_ns for b in blocks]), ref.joint_time_ns)
    np.testing.assert_array_equal(np.concatenate([b.q for b in blocks]), ref.q)
    np.testing.assert_array_equal(np.concatenate([b.qd for b in blocks]), ref.qd)
    effort = np.concatenate([b.effort for b in blocks])
    driven = [6, 7, 8, 9, 12]  # psi_c1, psi_c2, psi_c3, z_c4, psi_c7 among the 19 coordinates
    np.testing.assert_array_equal(effort[:, driven], ref.drive_effort)
    assert not np.any(np.delete(effort, driven, axis=1))


def test_allowed_rates_divide_the_step_rate():
    rates = allowed_rates()
    assert 1000 in rates and 100 in rates and 300 not in rates
    assert all(10_000 % r == 0 for r in rates)


def test_trajectory_message_round_trip_is_exact(params):
    from rclpy.serialization import deserialize_message, serialize_message
    from trajectory_msgs.msg import JointTrajectory

    from crane_twin.nodes.convert import trajectory_knots, trajectory_msg
    cyc = operating_cycle(CASE, params)
    msg = trajectory_msg(cyc.joint_names, cyc.times_ns, cyc.positions, cyc.velocities, cyc.accelerations)
    msg = deserialize_message(serialize_message(msg), JointTrajectory)
    start, times, pos, vel, acc = trajectory_knots(msg, DRIVE_NAMES, now_ns=123_000_000)
    assert start == 123_000_000  # zero stamp: "now"
    np.testing.assert_array_equal(times - start, cyc.times_ns)
    np.testing.assert_array_equal(pos, cyc.positions)
    np.testing.assert_array_equal(vel, cyc.velocities)
    np.testing.assert_array_equal(acc, cyc.accelerations)
    # Joints in another order are put back in the receiver's order; a stamp is absolute.
    order = [3, 0, 4, 1, 2]
    msg2 = trajectory_msg([cyc.joint_names[i] for i in order], cyc.times_ns, cyc.positions[:, order],
                          cyc.velocities[:, order], cyc.accelerations[:, order], stamp_ns=2_000_000_001)
    start2, times2, pos2, _, _ = trajectory_knots(msg2, DRIVE_NAMES, now_ns=0)
    assert start2 == 2_000_000_001
    np.testing.assert_array_equal(times2, cyc.times_ns + 2_000_000_001)
    np.testing.assert_array_equal(pos2, cyc.positions)
    with pytest.raises(ValueError, match="must be exactly the drives"):
        trajectory_knots(trajectory_msg(["psi_c1"], [0], [[0.0]], [[0.0]], [[0.0]]), DRIVE_NAMES, 0)


def test_cdr_stamp_matches_deserialisation():
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from crane_twin.nodes.convert import ImuFiller, time_msg
    from crane_twin.nodes.flow import cdr_stamp_ns
    rng = np.random.default_rng(1)
    for ns in rng.integers(0, 10**12, size=20).tolist() + [0, 999_999_999, 13_000_000_000]:
        imu = ImuFiller("crane/seat", 0.0, -1.0, 0.0).fill(ns, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (0, 0, 0, 1.0))
        js = JointState(header=imu.header)
        for msg in (imu, js, Clock(clock=time_msg(ns))):
            assert cdr_stamp_ns(serialize_message(msg)) == ns


def test_imu_covariance_follows_rep145():
    from crane_twin.nodes.convert import ImuFiller, imu_covariance
    assert imu_covariance(-1.0)[0] == -1.0 and not any(imu_covariance(-1.0)[1:])
    assert imu_covariance(0.25) == [0.25, 0, 0, 0, 0.25, 0, 0, 0, 0.25]
    msg = ImuFiller("crane/feet", -1.0, 1e-4, 0.0).msg
    assert msg.orientation_covariance[0] == -1.0
    assert list(msg.angular_velocity_covariance[[0, 4, 8]]) == [1e-4] * 3
    assert msg.header.frame_id == "crane/feet"


def test_comfort_level_from_the_comfort_scale():
    from diagnostic_msgs.msg import DiagnosticStatus

    from crane_twin.comfort import comfort_scale
    from crane_twin.nodes.convert import comfort_level
    assert comfort_level(comfort_scale(0.1)["classes"]) == DiagnosticStatus.OK
    assert comfort_level(comfort_scale(0.9)["classes"]) == DiagnosticStatus.WARN
    assert comfort_level(comfort_scale(3.0)["classes"]) == DiagnosticStatus.ERROR


@pytest.fixture(scope="module")
def nodes(tmp_path_factory):
    """All four nodes in one process (no spinning), parameters from their defaults."""
    import rclpy
    from rclpy.parameter import Parameter

    from crane_twin.nodes.comfort import ComfortNode
    from crane_twin.nodes.recorder import RecorderNode
    from crane_twin.nodes.simulator import SimulatorNode
    from crane_twin.nodes.trajectory import TrajectoryNode
    context = rclpy.Context()
    rclpy.init(context=context)
    out = tmp_path_factory.mktemp("rec") / "x.mcap"
    made = {
        "simulator": SimulatorNode(context=context),
        "trajectory": TrajectoryNode(context=context),
        "comfort": ComfortNode(context=context),
        "recorder": RecorderNode(context=context, parameter_overrides=[Parameter("output", value=str(out))]),
    }
    yield made
    made["recorder"].shutdown()
    made["comfort"].shutdown()
    for node in made.values():
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def test_parameter_file_equals_the_built_in_defaults(nodes):
    config = yaml.safe_load((ROOT / "config" / "nodes.yaml").read_text())
    assert set(config) == set(nodes)
    for name, node in nodes.items():
        for key, value in config[name]["ros__parameters"].items():
            if key == "use_sim_time" or (name == "recorder" and key == "output"):
                continue
            actual = node.get_parameter(key).value
            actual = list(actual) if isinstance(actual, (list, tuple)) or hasattr(actual, "tolist") else actual
            assert actual == value, (name, key)


def test_every_parameter_has_a_description(nodes):
    for name, node in nodes.items():
        for pname in node._parameters:
            if pname in ("use_sim_time", "start_type_description_service") or pname.startswith("qos_overrides."):
                continue
            descriptor = node.describe_parameter(pname)
            assert descriptor.description, (name, pname)


def test_bad_values_at_run_time_are_rejected_with_a_reason(nodes):
    from rclpy.parameter import Parameter
    sim = nodes["simulator"]
    result = sim.set_parameters([Parameter("flow_window_s", value=-1.0)])[0]
    assert not result.successful and "flow_window_s" in result.reason
    result = sim.set_parameters([Parameter("case", value="D1-F1-d0-F")])[0]
    assert not result.successful and "read-only" in result.reason
    assert sim.set_parameters([Parameter("flow_window_s", value=0.02)])[0].successful
    assert sim.flow_window_s == 0.02
    result = nodes["comfort"].set_parameters([Parameter("standard", value="iso9999")])[0]
    assert not result.successful


ENV = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


@pytest.mark.parametrize("node, arg, words", [
    ("trajectory", "case:=D3-F9-d0-F", ["case", "D1-F2-d20-F"]),
    ("simulator", "accel_rate_hz:=300", ["accel_rate_hz", "1000", "divides"]),
    ("simulator", "duration_s:=-1.0", ["duration_s", "range"]),
    ("comfort", "standard:=iso9999", ["standard", "iso2631-1", "bs6841"]),
    ("simulator", "accel_decimation:=7", ["accel_decimation", "not declared", "accel_rate_hz"]),
    ("recorder", "outptu:=x.mcap", ["outptu", "not declared", "output"]),
])
def test_a_node_with_a_bad_parameter_exits_with_one_clear_line(node, arg, words):
    result = subprocess.run([sys.executable, "-m", f"crane_twin.nodes.{node}", "--ros-args", "-p", arg],
                            capture_output=True, text=True, timeout=120, env=ENV)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"{node}: error: parameter"), result.stderr
    assert "Traceback" not in result.stderr
    for word in words:
        assert word in lines[0]


def test_simulator_takes_trajectories_with_ros2_control_semantics(nodes, params):
    from crane_twin.nodes.convert import trajectory_msg
    sim = nodes["simulator"]
    # A message that does not name the five drives is refused (logged), nothing changes.
    before = sim.stream.interpolator.knots
    sim._on_setpoints(trajectory_msg(["psi_c1", "bogus"], [0], [[0.0, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]]))
    assert not sim.have_setpoints
    np.testing.assert_array_equal(sim.stream.interpolator.knots[1], before[1])
    # The cycle, stamped zero = now (t = 0 before integrating): exactly simulate's knots.
    cyc = operating_cycle(CASE, params)
    sim._on_setpoints(trajectory_msg(cyc.joint_names, cyc.times_ns, cyc.positions, cyc.velocities,
                                     cyc.accelerations))
    assert sim.have_setpoints
    t, p, v, a = sim.stream.interpolator.knots
    ref = cyc.interpolator().knots
    for mine, theirs in zip((t, p, v, a), ref):
        np.testing.assert_array_equal(mine, theirs)
    # A later trajectory stamped at 5 s replaces the rest of the cycle from 5 s on.
    hold = cyc.positions[-1:]
    sim._on_setpoints(trajectory_msg(cyc.joint_names, [1_000_000_000], hold, 0 * hold, 0 * hold,
                                     stamp_ns=5_000_000_000))
    t2 = sim.stream.interpolator.knots[0]
    assert t2[-1] == 6_000_000_000 and np.all(t2[:-2] < 5_000_000_000) and t2[-2] == 5_000_000_000


def test_cdr_vector_decode_matches_deserialisation():
    from geometry_msgs.msg import AccelStamped, Vector3Stamped
    from rclpy.serialization import serialize_message

    from crane_twin.nodes.convert import VECTOR_OFFSET, ImuFiller, cdr_stamped_vector
    rng = np.random.default_rng(7)
    for frame in ("", "a", "crane/seat", "crane/seat_mount", "x" * 13):
        vec = tuple(rng.normal(size=3).tolist())
        ns = int(rng.integers(0, 10**12))
        imu = ImuFiller(frame, 0.1, 0.2, 0.3).fill(ns, vec, (1.0, 2.0, 3.0), (0.1, 0.2, 0.3, 0.9))
        acc = AccelStamped(header=imu.header)
        acc.accel.linear = imu.linear_acceleration
        v3 = Vector3Stamped(header=imu.header, vector=imu.linear_acceleration)
        for msg, name in ((imu, "sensor_msgs/msg/Imu"), (acc, "geometry_msgs/msg/AccelStamped"),
                          (v3, "geometry_msgs/msg/Vector3Stamped")):
            assert cdr_stamped_vector(serialize_message(msg), VECTOR_OFFSET[name]) == (ns, vec), (frame, name)
