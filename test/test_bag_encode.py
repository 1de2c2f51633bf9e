"""The message templates (crane_twin.bag.encode.MessageTemplate) against rclpy's own serialization.

What the simulator and the comfort node publish as bytes must be what rclpy
would have serialized from the message object: the same length, the same
bytes everywhere but in the alignment gaps (rmw leaves whatever its buffer
held there; ours are zeros), and the same message when rclpy reads it back.
Values are seeded random floats, with NaN, infinities and -0.0 mixed in, bit
for bit; frame ids and joint names of every length mod 8, non-ASCII included.
"""
import math

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import AccelStamped, Vector3Stamped, WrenchStamped  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402

from crane_twin.bag import BagWriter, open_bag  # noqa: E402
from crane_twin.bag.encode import clock_template, joint_state_template, stamped_float64_template  # noqa: E402
from crane_twin.nodes.convert import ImuFiller, imu_template, joint_state_msg, time_msg, wrench_template  # noqa: E402

FRAMES = ["", "a", "ab", "crane/seat", "crane/seat_mount", "fü", "ünïcødé/€/木", "x" * 7, "y" * 8, "z" * 9]
NS = 1_000_000_000


def _values(rng, shape):
    v = rng.normal(scale=10.0, size=shape)
    flat = v.reshape(-1)
    special = rng.choice(flat.size, size=min(4, flat.size), replace=False)
    flat[special] = [math.nan, math.inf, -math.inf, -0.0][:special.size]
    return v


def _stamps(rng, n):
    # Up to the end of int32 seconds, nanoseconds of every size.
    return np.sort(rng.integers(0, 2**31 - 1, n)) * NS + rng.integers(0, NS, n)


def _assert_same(ours: bytes, msg, template):
    theirs = serialize_message(msg)
    assert len(ours) == len(theirs) == template.size
    mask = np.ones(len(ours), bool)
    for start, end in template.padding:
        mask[start:end] = False
    a, b = np.frombuffer(ours, np.uint8), np.frombuffer(theirs, np.uint8)
    assert np.array_equal(a[mask], b[mask])
    assert not a[~mask].any()  # our gaps are zeros
    back = deserialize_message(ours, type(msg))
    assert np.array_equal(np.frombuffer(serialize_message(back), np.uint8)[mask], b[mask])


@pytest.mark.parametrize("frame", FRAMES)
def test_imu_template_equals_rclpy_serialization(frame):
    rng = np.random.default_rng(len(frame.encode()) + 1)
    variances = rng.choice([0.0, -1.0, 0.25, 1e-9], 3)
    template = imu_template(frame, *variances)
    stamps = _stamps(rng, 7)
    values = _values(rng, (7, 10))
    filler = ImuFiller(frame, *variances)
    for data, t, v in zip(template.encode(stamps, values), stamps.tolist(), values.tolist()):
        _assert_same(data, filler.fill(t, v[7:10], v[4:7], v[0:4]), template)


@pytest.mark.parametrize("frame", FRAMES)
def test_stamped_vector_wrench_and_accel_templates_equal_rclpy(frame):
    rng = np.random.default_rng(100 + len(frame))
    stamps = _stamps(rng, 5)
    values = _values(rng, (5, 6))
    for cls, width in ((Vector3Stamped, 3), (WrenchStamped, 6), (AccelStamped, 6)):
        # WrenchStamped through the simulator's hook for joint loads (issue 17)
        template = wrench_template(frame) if cls is WrenchStamped else stamped_float64_template(frame, [width])
        for data, t, v in zip(template.encode(stamps, values[:, :width]), stamps.tolist(), values.tolist()):
            msg = cls()
            msg.header.frame_id = frame
            msg.header.stamp = time_msg(t)
            if cls is Vector3Stamped:
                msg.vector.x, msg.vector.y, msg.vector.z = v[:3]
            elif cls is WrenchStamped:
                f, m = msg.wrench.force, msg.wrench.torque
                f.x, f.y, f.z, m.x, m.y, m.z = v
            else:
                a, w = msg.accel.linear, msg.accel.angular
                a.x, a.y, a.z, w.x, w.y, w.z = v
            _assert_same(data, msg, template)


@pytest.mark.parametrize("n_joints", [1, 2, 19])
def test_joint_state_template_equals_rclpy(n_joints):
    rng = np.random.default_rng(7 * n_joints)
    names = [("j" * (k % 9)) + ("ä" if k % 3 == 0 else "") + str(k) for k in range(n_joints)]
    template = joint_state_template("", names)
    stamps = _stamps(rng, 4)
    values = _values(rng, (4, 3 * n_joints))
    for data, t, v in zip(template.encode(stamps, values), stamps.tolist(), values.tolist()):
        msg = joint_state_msg(names, t, v[:n_joints], v[n_joints:2 * n_joints], v[2 * n_joints:])
        _assert_same(data, msg, template)
    back = deserialize_message(template.encode(stamps[:1], values[:1])[0], JointState)
    assert list(back.name) == names


def test_clock_template_equals_rclpy_and_refuses_negative_stamps():
    rng = np.random.default_rng(3)
    stamps = _stamps(rng, 6)
    template = clock_template()
    for data, t in zip(template.encode(stamps), stamps.tolist()):
        _assert_same(data, Clock(clock=time_msg(t)), template)
    with pytest.raises(ValueError, match=">= 0"):
        template.encode([-1])


def test_values_survive_bit_for_bit():
    rng = np.random.default_rng(11)
    values = _values(rng, (50, 10))
    data = imu_template("crane/feet", 0.0, 0.0, 0.0).encode(np.arange(50), values)
    for row, d in zip(values, data):
        msg = deserialize_message(d, Imu)
        got = np.array([msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w,
                        msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z,
                        msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z])
        assert np.array_equal(got.view(np.uint64), row.view(np.uint64))


def test_write_many_gives_the_bag_write_gives(tmp_path):
    """One call per batch (the recorder's path) and one call per message write the same bag contents."""
    rng = np.random.default_rng(5)
    data = imu_template("crane/seat", 0.0, 0.0, 0.0).encode(_stamps(rng, 30), _values(rng, (30, 10)))
    batches = [(data[:10], 1000), (data[10:11], 2000), (data[11:], 2000)]
    paths = []
    for how in ("one", "many"):
        path = tmp_path / how / "run.mcap"
        with BagWriter(path) as bag:
            bag.add_topic("/crane/seat/imu", "sensor_msgs/msg/Imu")
            for k, (chunk, log_ns) in enumerate(batches):
                publish = [log_ns - 10 * k - i for i in range(len(chunk))]
                if how == "one":
                    for d, p in zip(chunk, publish):
                        bag.write("/crane/seat/imu", d, log_ns, p)
                else:
                    bag.write_many("/crane/seat/imu", chunk, log_ns, publish)
        paths.append(path)
    one, many = (list(open_bag(p).messages(["/crane/seat/imu"])) for p in paths)
    assert one == many and len(one) == 30
    assert [m[2] for m in one] == data
    assert open_bag(paths[1]).message_counts() == {"/crane/seat/imu": 30}
