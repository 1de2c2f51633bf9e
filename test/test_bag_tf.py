"""TF and String without their Python interfaces: our CDR against rosbags and mcap_ros2,
the crane's TF from joint states against the robot model, and the bag's TF tree lookups."""
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from crane_twin.bag import BagWriter, message_definition, open_bag, type_hash
from crane_twin.bag.decode import decode_joint_state, decode_string, decode_tf_message
from crane_twin.bag.encode import STRING, TF_MESSAGE, TFEncoder, string_cdr
from crane_twin.bag.transforms import quaternion_matrix, read_transforms
from crane_twin.errors import BagError
from crane_twin.robot import frames
from crane_twin.view.tf import TfSource

TS = get_typestore(Stores.ROS2_JAZZY)
CASES = ("D1-F2-d20-F", "D0-F1-d0-E")


def random_tf(seed, n, k):
    rng = np.random.default_rng(seed)
    r = rng.normal(size=(n, k, 4))
    return rng.integers(0, 20 * 10**9, n), rng.normal(size=(n, k, 3)), r / np.linalg.norm(r, axis=2, keepdims=True)


def random_q(n, seed):
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, (n, 19))
    Q[:, 9] = rng.uniform(2.4, 4.6, n)
    return Q


def test_tf_message_is_byte_identical_to_rosbags():
    parents = ["world", "crane/a", "crane/ab"]
    children = ["crane/a", "crane/ab", "crane/abc_long"]  # frame ids of 1, 2 and 3 mod 4 padding
    stamps, t, r = random_tf(1, 5, 3)
    ours = TFEncoder(parents, children).encode(stamps, t, r)
    for i, data in enumerate(ours):
        msg = TS.deserialize_cdr(data, TF_MESSAGE)
        assert bytes(TS.serialize_cdr(msg, TF_MESSAGE)) == data
        for k, tf in enumerate(msg.transforms):
            assert (tf.header.frame_id, tf.child_frame_id) == (parents[k], children[k])
            assert tf.header.stamp.sec * 10**9 + tf.header.stamp.nanosec == stamps[i]
            v, q = tf.transform.translation, tf.transform.rotation
            assert (v.x, v.y, v.z) == tuple(t[i, k]) and (q.x, q.y, q.z, q.w) == tuple(r[i, k])
        # our decoder, both endiannesses (big endian written by rosbags)
        for raw in (data, bytes(TS.serialize_cdr(msg, TF_MESSAGE, little_endian=False))):
            back = decode_tf_message(raw)
            assert [(b.parent, b.child, b.stamp_ns) for b in back] == [(p, c, stamps[i]) for p, c in zip(parents, children)]
            assert np.array([b.translation for b in back]).tolist() == t[i].tolist()
            assert np.array([b.rotation for b in back]).tolist() == r[i].tolist()


def test_string_and_errors():
    for text in ("", "a", "<robot name='crane'/>é"):
        data = string_cdr(text)
        assert TS.deserialize_cdr(data, STRING).data == text
        assert decode_string(data) == text
    with pytest.raises(BagError, match="not CDR"):
        decode_tf_message(b"\x07\x07")
    with pytest.raises(BagError, match="ends at byte"):
        decode_tf_message(TFEncoder(["world"], ["x"]).encode([0], np.zeros((1, 1, 3)), np.ones((1, 1, 4)))[0][:-8])


def test_joint_state_decoded_as_rosbags_writes_it():
    rng = np.random.default_rng(4)
    T = TS.types
    names = list(frames.COORDINATE_NAMES)
    msg = T["sensor_msgs/msg/JointState"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=3, nanosec=10_000_000),
                                        frame_id="x"),
        name=names, position=rng.normal(size=19), velocity=rng.normal(size=19), effort=np.zeros(19))
    for little in (True, False):
        stamp, got_names, position = decode_joint_state(bytes(TS.serialize_cdr(msg, msg.__msgtype__, little_endian=little)))
        assert stamp == 3_010_000_000 and got_names == names and position.tolist() == msg.position.tolist()


def test_tf_definition_without_tf2_msgs_installed():
    text = message_definition(TF_MESSAGE)
    assert text.startswith("geometry_msgs/TransformStamped[] transforms\n")
    # nested definitions from the installed geometry_msgs / std_msgs files, rosbag2's layout
    for nested in ("geometry_msgs/TransformStamped", "std_msgs/Header", "builtin_interfaces/Time",
                   "geometry_msgs/Transform", "geometry_msgs/Vector3", "geometry_msgs/Quaternion"):
        assert f"MSG: {nested}\n" in text
    assert type_hash(TF_MESSAGE) == TS.hash_rihs01(TF_MESSAGE)


def test_bag_with_tf_read_by_rosbags_and_mcap_ros2(tmp_path, params):
    source = TfSource(params, "D1-F2-d20-F")
    Q = random_q(30, seed=5)
    stamps = np.arange(1, 31) * 10_000_000
    path = tmp_path / "tf" / "tf.mcap"
    with BagWriter(path) as bag:
        bag.add_topic("/tf_static", TF_MESSAGE)
        bag.add_topic("/tf", TF_MESSAGE)
        bag.add_topic("/robot_description", STRING)
        bag.write("/robot_description", string_cdr("<robot name='crane'/>"), 0)
        bag.write("/tf_static", source.static_message(0), 0)
        for s, data in zip(stamps, source.moving_messages(stamps, Q)):
            bag.write("/tf", data, int(s))
    with AnyReader([path.parent], default_typestore=TS) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {"/tf_static": 1, "/tf": 30, "/robot_description": 1}
        decoded = [reader.deserialize(raw, c.msgtype) for c, _t, raw in reader.messages()]
    assert sum(len(getattr(m, "transforms", [])) for m in decoded) == 30 * 19 + 5
    with open(path, "rb") as f:
        n = 0
        for _schema, channel, _message, ros in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if channel.topic == "/tf":
                assert len(ros.transforms) == 19
                n += 1
            elif channel.topic == "/robot_description":
                assert ros.data == "<robot name='crane'/>"
    assert n == 30
    # the tree read back: world poses equal the robot model's composition
    with open_bag(path.parent) as reader:
        tree = read_transforms(reader)
    world = frames.world_transforms_many(params, "D1-F2-d20-F", Q)
    for i in (0, 17, 29):
        for frame in ("crane/grapple", "crane/seat", "crane/log", "crane/feet"):
            R, p = tree.pose(frame, int(stamps[i]))
            assert np.allclose(R, world[frame][0][i], atol=1e-12) and np.allclose(p, world[frame][1][i], atol=1e-12)
    assert tree.edges["crane/seat"].static and not tree.edges["crane/boom"].static
    with pytest.raises(BagError, match="not in the bag's TF tree"):
        tree.chain("crane/nowhere")


@pytest.mark.parametrize("case", CASES)
def test_tf_source_equals_robot_model(params, case):
    source = TfSource(params, case)
    Q = random_q(40, seed=6)
    t, r = source.transforms(Q)
    ref = frames.link_transforms_many(params, case, Q)
    assert set(source.moving_children) | set(source.static_children) == {c for _p, c in frames.frame_tree(params, case)}
    for k, child in enumerate(source.moving_children):
        assert np.abs(t[:, k] - ref[child][1]).max() < 1e-15
        assert np.abs(r[:, k] - ref[child][2]).max() < 1e-15
    static = decode_tf_message(source.static_message())
    for tf in static:
        assert np.allclose(tf.translation, ref[tf.child][1][0], atol=0) and np.allclose(tf.rotation, ref[tf.child][2][0])


def test_quaternion_matrix_is_orthonormal_and_right_handed():
    _s, _t, r = random_tf(7, 50, 1)
    R = quaternion_matrix(r[:, 0])
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-14)
    assert np.allclose(np.linalg.det(R), 1.0)
    half = np.sqrt(0.5)
    assert np.allclose(quaternion_matrix([0, 0, half, half]), [[0, -1, 0], [1, 0, 0], [0, 0, 1]])  # +90° about z
