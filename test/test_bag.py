"""Bags: our writer against rosbag2's layout, round trips, and other tools' readers/writers.

CDR bytes are made with the ``rosbags`` library (an independent serializer);
decoding is checked against ``rosbags`` and ``mcap_ros2``.
"""
import json

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore

from crane_twin.bag import (
    SUPPORTED_TYPES,
    BagWriter,
    message_definition,
    open_bag,
    qos_profiles_yaml,
    read_vectors,
    type_hash,
)
from crane_twin.bag.msgdefs import SEPARATOR
from crane_twin.errors import BagError

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
IMU = "sensor_msgs/msg/Imu"
ACCEL = "geometry_msgs/msg/AccelStamped"
VEC = "geometry_msgs/msg/Vector3Stamped"
TOPICS = [f"/crane/{loc}/imu" for loc in ("seat_mount", "seat", "backrest", "feet")]


def header(t_ns, frame_id):
    stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)


def vec3(v):
    return T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def imu_msg(t_ns, acc, gyro=(0.1, -0.2, 0.3), quat=(0.0, 0.0, 0.0, 1.0), frame_id="seat"):
    q = T["geometry_msgs/msg/Quaternion"](x=quat[0], y=quat[1], z=quat[2], w=quat[3])
    cov = np.arange(9, dtype=np.float64)
    return T[IMU](header=header(t_ns, frame_id), orientation=q, orientation_covariance=cov,
                  angular_velocity=vec3(gyro), angular_velocity_covariance=cov * 2,
                  linear_acceleration=vec3(acc), linear_acceleration_covariance=cov * 3)


def cdr(msg, type_name, little_endian=True):
    return bytes(TS.serialize_cdr(msg, type_name, little_endian=little_endian))


def sine_bag(path, n=500, rate_hz=1000.0, metadata=None, frame_ids=("seat",), **kwargs):
    """Four Imu topics with known sinusoids; returns {topic: (t_ns, acc (n, 3))}."""
    rng = np.random.default_rng(7)
    expected = {}
    with BagWriter(path, metadata or {"case": "D1-F2-d20-F"}, **kwargs) as writer:
        for topic in TOPICS:
            writer.add_topic(topic, IMU)
        t_ns = (np.arange(n) * (1e9 / rate_hz)).astype(np.int64) + 1_000_000_000
        for i, topic in enumerate(TOPICS):
            freq = 1.0 + i
            acc = np.column_stack([np.sin(2 * np.pi * freq * t_ns * 1e-9 + k) for k in range(3)])
            acc += rng.normal(0, 1e-3, acc.shape)
            expected[topic] = (t_ns, acc)
        for k in range(n):
            for i, topic in enumerate(TOPICS):
                t, acc = expected[topic]
                frame = frame_ids[k % len(frame_ids)]
                writer.write(topic, cdr(imu_msg(int(t[k]), acc[k], frame_id=frame), IMU),
                             int(t[k]) + 1000 * i, publish_time_ns=int(t[k]))
    return expected


# -- message definitions ---------------------------------------------------------------
def test_imu_definition_has_rosbag2_layout():
    text = message_definition(IMU)
    parts = text.split("\n" + SEPARATOR)
    # Root first, then dependencies depth first in sorted order, each once.
    names = [p.split("\n", 1)[0] for p in parts[1:]]
    assert names == ["MSG: geometry_msgs/Quaternion", "MSG: geometry_msgs/Vector3",
                     "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    assert "linear_acceleration" in parts[0] and "MSG:" not in parts[0]
    assert "int32 sec" in parts[4]
    assert message_definition("sensor_msgs/Imu") == text  # short name accepted


def test_nested_dependency_written_once():
    text = message_definition("sensor_msgs/msg/JointState")
    assert text.count("MSG: std_msgs/Header") == 1
    assert text.count("MSG: builtin_interfaces/Time") == 1


def test_missing_definition_is_a_clear_error():
    with pytest.raises(BagError, match=r"no_such_msgs/msg/Thing.*share directories"):
        message_definition("no_such_msgs/msg/Thing")
    with pytest.raises(BagError, match="not of the form"):
        message_definition("Imu")


def test_type_hash_is_the_generated_rihs01():
    assert type_hash(IMU).startswith("RIHS01_") and len(type_hash(IMU)) == 7 + 64
    assert type_hash("no_such_msgs/msg/Thing") == ""


def test_qos_yaml_parses_as_rosbag2_v9():
    from rclpy.qos import qos_profile_sensor_data

    text = qos_profiles_yaml([qos_profile_sensor_data])
    (qos,) = parse_qos(text)
    assert qos.depth == 5
    assert qos.reliability.name == "BEST_EFFORT"
    assert yaml.safe_load(text)[0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}


# -- the file as rosbag2 lays it out ------------------------------------------------------
def test_layout_matches_rosbag2(tmp_path):
    path = tmp_path / "run" / "run.mcap"
    sine_bag(path, n=300, metadata={"case": "D0-F1-d0-E", "parameters": {"mass": 105.0}},
             chunk_size=16384)
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == 4 * 300
        assert summary.statistics.channel_message_counts == {c: 300 for c in summary.channels}
        assert len(summary.chunk_indexes) >= 2 and all(
            ci.compression == "zstd" and ci.message_index_length > 0
            for ci in summary.chunk_indexes)
        (schema,) = summary.schemas.values()
        assert (schema.name, schema.encoding) == (IMU, "ros2msg")
        assert schema.data.decode() == message_definition(IMU)
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert parse_qos(channel.metadata["offered_qos_profiles"])
            assert channel.metadata["topic_type_hash"] == type_hash(IMU)
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    info = yaml.safe_load(records["rosbag2"]["serialized_metadata"])
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == 1200
    assert {t["topic_metadata"]["name"]: t["message_count"]
            for t in info["topics_with_message_count"]} == {t: 300 for t in TOPICS}
    assert json.loads(records["crane_twin"]["parameters"]) == {"mass": 105.0}
    assert records["crane_twin"]["case"] == "D0-F1-d0-E"
    on_disk = yaml.safe_load((path.parent / "metadata.yaml").read_text())
    assert on_disk["rosbag2_bagfile_information"] == info


def test_bag_metadata_has_rosbag2_jazzys_v9_shape(tmp_path):
    """Keys and value shapes of rosbag2 Jazzy's yaml.hpp encoders for version 9: the order of
    BagMetadata's keys, and offered_qos_profiles as a sequence of mappings with string enums
    (version <= 8 wrote one YAML *string*, which Jazzy's v9 decoder refuses)."""
    path = tmp_path / "run" / "run.mcap"
    with BagWriter(path, {"case": "D0-F1-d0-E"}) as writer:
        writer.add_topic("/imu", IMU)
        writer.write("/imu", cdr(imu_msg(5, [0.0, 0.0, 1.0]), IMU), 5)
    info = yaml.safe_load((path.parent / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert list(info) == ["version", "storage_identifier", "duration", "starting_time",
                          "message_count", "topics_with_message_count", "compression_format",
                          "compression_mode", "relative_file_paths", "files", "custom_data",
                          "ros_distro"]
    (topic,) = info["topics_with_message_count"]
    assert list(topic) == ["topic_metadata", "message_count"]
    meta = topic["topic_metadata"]
    assert list(meta) == ["name", "type", "serialization_format", "offered_qos_profiles",
                          "type_description_hash"]
    (qos,) = meta["offered_qos_profiles"]
    assert list(qos) == ["history", "depth", "reliability", "durability", "deadline", "lifespan",
                         "liveliness", "liveliness_lease_duration",
                         "avoid_ros_namespace_conventions"]
    assert (qos["history"], qos["reliability"], qos["durability"], qos["liveliness"]) == \
        ("keep_last", "reliable", "volatile", "automatic")
    assert info["files"] == [{"path": "run.mcap", "starting_time": {"nanoseconds_since_epoch": 5},
                              "duration": {"nanoseconds": 0}, "message_count": 1}]
    assert info["relative_file_paths"] == ["run.mcap"]
    assert info["custom_data"]["crane_twin.case"] == "D0-F1-d0-E"
    # the channel keeps the *string* form (rosbag2_storage_mcap: serialize_rclcpp_qos_vector)
    with open(path, "rb") as f:
        (channel,) = make_reader(f).get_summary().channels.values()
    assert yaml.safe_load(channel.metadata["offered_qos_profiles"]) == [qos]


# -- round trip ---------------------------------------------------------------------------
def test_round_trip_bytes_times_metadata(tmp_path):
    rng = np.random.default_rng(11)
    path = tmp_path / "b.mcap"
    sent = []
    meta = {"case": "D1-F2-d20-F", "parameters": {"seat": {"k": [1.5, 2.5]}}, "note": "x"}
    with BagWriter(path, meta, chunk_size=4096) as writer:
        writer.add_topic("/a", IMU)
        writer.add_topic("/b", VEC, qos_yaml=qos_profiles_yaml([{"reliability": "best_effort"}]))
        for k in range(400):
            topic = "/a" if rng.random() < 0.5 else "/b"
            data = rng.bytes(int(rng.integers(0, 300)))
            log = int(rng.integers(0, 10**12))  # deliberately out of order
            pub = int(rng.integers(0, 10**12))
            writer.write(topic, data, log, pub)
            sent.append((log, k, topic, data, pub))
    reader = open_bag(path)
    assert reader.warnings == [] and reader.complete
    assert reader.topics() == {"/a": IMU, "/b": VEC}
    got = list(reader.records())
    expected = sorted(sent)
    assert [(g[0], g[2], g[3], g[4]) for g in got] == [(e[2], e[3], e[0], e[4]) for e in expected]
    assert reader.crane_twin == {**meta, "package_version": reader.crane_twin["package_version"]}
    assert parse_qos(reader.channel_metadata("/b")["offered_qos_profiles"])[0] \
        .reliability.name == "BEST_EFFORT"
    assert [m[0] for m in reader.messages(["/b"])] == ["/b"] * sum(s[2] == "/b" for s in sent)


def test_writer_rejects_misuse(tmp_path):
    writer = BagWriter(tmp_path / "w.mcap")
    writer.add_topic("/a", IMU)
    with pytest.raises(BagError, match="added topics: /a"):
        writer.write("/nope", b"", 0)
    with pytest.raises(BagError, match="already added"):
        writer.add_topic("/a", IMU)
    with pytest.raises(BagError, match="negative"):
        writer.write("/a", b"", -1)
    with pytest.raises(BagError, match="must be bytes .* got int"):
        writer.write("/a", 5, 0)                 # bytes(5) would be 5 zero bytes
    with pytest.raises(BagError, match="log time .* integer number of ns, got nan"):
        writer.write("/a", b"", float("nan"))
    with pytest.raises(BagError, match="publish time .* integer number of ns"):
        writer.write("/a", b"", 0, 1.5)
    assert writer.message_counts == {"/a": 0}
    writer.close()
    writer.close()  # idempotent
    with pytest.raises(BagError, match="closed"):
        writer.write("/a", b"", 0)
    with pytest.raises(BagError, match="must end in .mcap"):
        BagWriter(tmp_path / "w.db3")
    with pytest.raises(BagError, match="allowed: zstd, lz4, none"):
        BagWriter(tmp_path / "x.mcap", compression="bz2")
    with pytest.raises(BagError, match="flush_interval_s = nan must be a finite number > 0 s"):
        BagWriter(tmp_path / "y.mcap", flush_interval_s=float("nan"))
    with pytest.raises(BagError, match="chunk_size = 4096.0 must be an integer"):
        BagWriter(tmp_path / "z.mcap", chunk_size=4096.0)


@pytest.mark.parametrize("compression", ["lz4", "none"])
def test_other_chunk_compressions(tmp_path, compression):
    expected = sine_bag(tmp_path / "c.mcap", n=200, compression=compression, chunk_size=8192)
    reader = open_bag(tmp_path / "c.mcap")
    stamps, _, values = read_vectors(reader, TOPICS[1])
    np.testing.assert_array_equal(stamps, expected[TOPICS[1]][0])
    np.testing.assert_array_equal(values, expected[TOPICS[1]][1])


# -- our file read by others ----------------------------------------------------------------
def test_rosbags_reads_our_bag_and_decodes_every_message(tmp_path):
    expected = sine_bag(tmp_path / "bag" / "bag.mcap", n=300)
    count = 0
    with AnyReader([tmp_path / "bag"]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {t: IMU for t in TOPICS}
        for connection in reader.connections:
            assert connection.ext.offered_qos_profiles[0].depth == 10
        index = {t: 0 for t in TOPICS}
        for connection, _timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            t, acc = expected[connection.topic]
            k = index[connection.topic]
            index[connection.topic] += 1
            assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t[k]
            a = msg.linear_acceleration
            assert (a.x, a.y, a.z) == tuple(acc[k])
            count += 1
    assert count == 4 * 300


def test_mcap_ros2_decodes_our_bag(tmp_path):
    expected = sine_bag(tmp_path / "m.mcap", n=200)
    seen = {t: 0 for t in TOPICS}
    with open(tmp_path / "m.mcap", "rb") as f:
        for _schema, channel, message, msg in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            t, acc = expected[channel.topic]
            k = seen[channel.topic]
            seen[channel.topic] += 1
            assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t[k]
            assert message.publish_time == t[k]
            a = msg.linear_acceleration
            assert [a.x, a.y, a.z] == list(acc[k])
    assert seen == {t: 200 for t in TOPICS}


# -- others' files read by us ---------------------------------------------------------------
def test_bag_written_by_rosbags_is_read(tmp_path):
    bag = tmp_path / "foreign"
    t_ns = np.arange(250, dtype=np.int64) * 1_000_000 + 5 * 10**9
    acc = np.column_stack([np.sin(t_ns * 1e-9 * k) for k in (1, 2, 3)])
    with RosbagsWriter(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        imu = writer.add_connection("/imu", IMU, typestore=TS)
        acc_conn = writer.add_connection("/accel", ACCEL, typestore=TS)
        vec_conn = writer.add_connection("/vec", VEC, typestore=TS)
        for k, t in enumerate(t_ns.tolist()):
            frame = "x" * (k % 11)  # every padding of the header string
            writer.write(imu, t, cdr(imu_msg(t, acc[k], frame_id=frame), IMU))
            accel = T["geometry_msgs/msg/Accel"](linear=vec3(acc[k]), angular=vec3(-acc[k]))
            writer.write(acc_conn, t + 1,
                         cdr(T[ACCEL](header=header(t, frame), accel=accel), ACCEL))
            writer.write(vec_conn, t + 2, cdr(T[VEC](header=header(t, frame), vector=vec3(acc[k])),
                                              VEC))
    reader = open_bag(bag)
    assert reader.warnings == []
    assert reader.topics() == {"/imu": IMU, "/accel": ACCEL, "/vec": VEC}
    for topic, field, sign in (("/imu", None, 1), ("/accel", None, 1),
                               ("/accel", "accel.angular", -1), ("/vec", None, 1)):
        stamps, log, values = read_vectors(reader, topic, field)
        np.testing.assert_array_equal(stamps, t_ns)
        np.testing.assert_array_equal(values, sign * acc)
        assert np.all(log >= t_ns)
    _, _, gyro = read_vectors(reader, "/imu", "angular_velocity")
    np.testing.assert_array_equal(gyro, np.tile([0.1, -0.2, 0.3], (250, 1)))
    _, _, quat = read_vectors(reader, "/imu", "orientation")
    assert quat.shape == (250, 4) and np.all(quat[:, 3] == 1.0)
    assert [m[3] for m in reader.messages()] == sorted(m[3] for m in reader.messages())


def test_bag_written_by_foxglove_mcap_ros2_is_read(tmp_path):
    from mcap_ros2.writer import Writer as Ros2Writer

    path = tmp_path / "fox.mcap"
    with open(path, "wb") as f:
        writer = Ros2Writer(f)
        schema = writer.register_msgdef(IMU, message_definition(IMU))
        for k in range(100):
            t = 10**9 + k * 10**6
            writer.write_message("/imu", schema, {
                "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": "f"},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                "orientation_covariance": [0.0] * 9,
                "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
                "angular_velocity_covariance": [0.0] * 9,
                "linear_acceleration": {"x": float(k), "y": -float(k), "z": 9.81},
                "linear_acceleration_covariance": [0.0] * 9,
            }, log_time=t, publish_time=t)
        writer.finish()
    reader = open_bag(path)
    stamps, _, values = read_vectors(reader, "/imu")
    np.testing.assert_array_equal(stamps, 10**9 + np.arange(100) * 10**6)
    np.testing.assert_array_equal(values[:, 0], np.arange(100.0))
    assert np.all(values[:, 2] == 9.81)


# -- decoding ----------------------------------------------------------------------------
def test_read_vectors_matches_rosbags_for_both_endiannesses(tmp_path):
    rng = np.random.default_rng(3)
    path = tmp_path / "e.mcap"
    msgs = []
    with BagWriter(path, chunk_size=2048) as writer:
        writer.add_topic("/imu", IMU)
        for k in range(300):
            t = int(rng.integers(0, 2**31 - 1)) * 10**9 + int(rng.integers(0, 10**9))
            msg = imu_msg(t, rng.normal(size=3), rng.normal(size=3),
                          frame_id="f" * int(rng.integers(0, 20)))
            raw = cdr(msg, IMU, little_endian=bool(k % 2))
            writer.write("/imu", raw, k)
            msgs.append(raw)
    stamps, log, values = read_vectors(open_bag(path), "/imu")
    for k, raw in enumerate(msgs):
        ref = TS.deserialize_cdr(raw, IMU)
        assert stamps[k] == ref.header.stamp.sec * 10**9 + ref.header.stamp.nanosec
        a = ref.linear_acceleration
        assert tuple(values[k]) == (a.x, a.y, a.z)
    np.testing.assert_array_equal(log, np.arange(300))


def test_short_messages_are_dropped_with_warning(tmp_path):
    path = tmp_path / "s.mcap"
    with BagWriter(path) as writer:
        writer.add_topic("/imu", IMU)
        good = cdr(imu_msg(10, (1, 2, 3)), IMU)
        writer.write("/imu", good, 1)
        writer.write("/imu", good[:-30], 2)  # cut inside linear_acceleration_covariance
        writer.write("/imu", b"\x00\x05\x00\x00" + good[4:], 3)  # unknown encapsulation
        writer.write("/imu", b"", 4)
        writer.write("/imu", good, 5)
    reader = open_bag(path)
    stamps, log, values = read_vectors(reader, "/imu")
    np.testing.assert_array_equal(log, [1, 5])
    np.testing.assert_array_equal(values, [[1, 2, 3], [1, 2, 3]])
    assert any("3 messages are not valid CDR" in w for w in reader.warnings)


def test_unsupported_type_and_missing_topic(tmp_path):
    path = tmp_path / "u.mcap"
    with BagWriter(path) as writer:
        writer.add_topic("/joints", "sensor_msgs/msg/JointState")
    reader = open_bag(path)
    with pytest.raises(BagError) as err:
        read_vectors(reader, "/joints")
    assert all(t in str(err.value) for t in SUPPORTED_TYPES)
    with pytest.raises(BagError, match=r"'/imu' is not in bag .* /joints \(sensor_msgs/msg/Joint"):
        read_vectors(reader, "/imu")
    with pytest.raises(BagError, match="allowed: linear_acceleration"):
        sine_bag(tmp_path / "v.mcap", n=3)
        read_vectors(open_bag(tmp_path / "v.mcap"), TOPICS[0], "accel.linear")


def test_directory_with_several_files_is_merged_in_time_order(tmp_path):
    bag = tmp_path / "split"
    for part in range(2):
        with BagWriter(bag / f"split_{part}.mcap", write_metadata_yaml=False) as writer:
            writer.add_topic("/vec", VEC)
            for k in range(part, 100, 2):  # interleaved times across the two files
                writer.write("/vec", cdr(T[VEC](header=header(k, ""), vector=vec3((k, 0, 0))),
                                         VEC), k)
    reader = open_bag(bag)
    stamps, log, values = read_vectors(reader, "/vec")
    np.testing.assert_array_equal(log, np.arange(100))
    np.testing.assert_array_equal(values[:, 0], np.arange(100.0))
    assert [m[3] for m in reader.messages()] == list(range(100))


# -- the bytes the recorder will really get: rclpy/rmw serialization ---------------------------
def twin_messages():
    """One rclpy message of each type the twin records, every sequence filled.

    rmw_fastrtps (Fast CDR 2) pads after the length of an *empty* float64
    sequence; rosbags does not expect that padding and rejects such messages
    ("CDR message size mismatch"), while mcap_ros2 accepts them. The twin's
    publishers fill every float64 sequence, so these do too.
    """
    from builtin_interfaces.msg import Duration, Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import Vector3Stamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    stamp = Time(sec=12, nanosec=345)
    joints = JointState(name=["slew", "boom"], position=[0.1, 0.2], velocity=[0.0, 0.3],
                        effort=[10.0, 20.0])
    joints.header.stamp, joints.header.frame_id = stamp, "base"
    point = JointTrajectoryPoint(positions=[0.1, 0.2], velocities=[0.0, 0.1],
                                 accelerations=[0.0, 0.0], effort=[0.0, 0.0],
                                 time_from_start=Duration(sec=2))
    trajectory = JointTrajectory(joint_names=["slew", "boom"], points=[point, point])
    imu = Imu()
    imu.header.stamp, imu.header.frame_id = stamp, "seat_frame"
    imu.linear_acceleration.z = 9.81
    status = DiagnosticStatus(level=DiagnosticStatus.WARN, name="seat", message="a little",
                              values=[KeyValue(key="rms", value="0.41")])
    diag = DiagnosticArray(status=[status])
    diag.header.stamp = stamp
    vec = Vector3Stamped()
    vec.header.stamp, vec.header.frame_id = stamp, "x"
    return {
        "rosgraph_msgs/msg/Clock": Clock(clock=stamp),
        "trajectory_msgs/msg/JointTrajectory": trajectory,
        "sensor_msgs/msg/JointState": joints,
        IMU: imu,
        "diagnostic_msgs/msg/DiagnosticArray": diag,
        VEC: vec,
    }


def test_every_twin_type_round_trips_from_rclpy_bytes(tmp_path):
    """Serialized by rclpy (rmw_fastrtps's CDR), decoded by rosbags and mcap_ros2 from the
    schemas we stored: proves each definition is complete and parseable."""
    from rclpy.serialization import serialize_message

    messages = twin_messages()
    path = tmp_path / "twin" / "twin.mcap"
    with BagWriter(path) as writer:
        for k, (type_name, msg) in enumerate(messages.items()):
            writer.add_topic(f"/t{k}", type_name)
            writer.write(f"/t{k}", serialize_message(msg), 1000 + k)
    with AnyReader([path.parent]) as reader:
        decoded = {c.msgtype: reader.deserialize(raw, c.msgtype)
                   for c, _t, raw in reader.messages()}
    with open(path, "rb") as f:
        fox = {s.name: m for s, _c, _msg, m in make_reader(
            f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()}
    assert set(decoded) == set(fox) == set(messages)
    assert decoded["sensor_msgs/msg/JointState"].effort.tolist() == [10.0, 20.0]
    assert fox["sensor_msgs/msg/JointState"].name == ["slew", "boom"]
    assert decoded["trajectory_msgs/msg/JointTrajectory"].points[1].time_from_start.sec == 2
    assert fox["diagnostic_msgs/msg/DiagnosticArray"].status[0].values[0].value == "0.41"
    assert decoded["rosgraph_msgs/msg/Clock"].clock.nanosec == 345
    assert decoded[IMU].header.frame_id == fox[IMU].header.frame_id == "seat_frame"


def test_read_vectors_on_rclpy_serialized_imu(tmp_path):
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    rng = np.random.default_rng(21)
    acc = rng.normal(size=(64, 3))
    path = tmp_path / "r.mcap"
    with BagWriter(path) as writer:
        writer.add_topic("/imu", IMU)
        for k in range(64):
            msg = Imu()
            msg.header.frame_id = "seat" * (k % 4)
            msg.header.stamp.sec, msg.header.stamp.nanosec = k, 1000 * k
            msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = \
                acc[k].tolist()
            msg.angular_velocity.z = float(k)
            msg.orientation.w = 1.0
            writer.write("/imu", serialize_message(msg), k)
    reader = open_bag(path)
    stamps, _, values = read_vectors(reader, "/imu")
    np.testing.assert_array_equal(stamps, np.arange(64) * 10**9 + np.arange(64) * 1000)
    np.testing.assert_array_equal(values, acc)
    np.testing.assert_array_equal(read_vectors(reader, "/imu", "angular_velocity").values[:, 2],
                                  np.arange(64.0))


def test_crane_twin_record_keeps_strings_that_look_like_json(tmp_path):
    meta = {"case": "D1-F1-d0-F", "note": "123", "list": "[1, 2]", "n": 123, "p": {"a": [1]}}
    with BagWriter(tmp_path / "j.mcap", meta):
        pass
    got = open_bag(tmp_path / "j.mcap").crane_twin
    assert {k: got[k] for k in meta} == meta
    with pytest.raises(BagError, match="not JSON-able"):
        BagWriter(tmp_path / "nan.mcap", {"x": float("nan")})


def test_complete_file_without_repeated_channels(tmp_path):
    """The summary need not repeat channels: they are then found inside the chunks."""
    from mcap.writer import Writer

    path = tmp_path / "norepeat.mcap"
    with open(path, "wb") as f:
        writer = Writer(f, repeat_channels=False, repeat_schemas=False, chunk_size=512)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema(VEC, "ros2msg", message_definition(VEC).encode())
        channel = writer.register_channel("/vec", "cdr", schema, {"offered_qos_profiles": ""})
        for k in range(50):
            writer.add_message(channel, k, cdr(T[VEC](header=header(k, "a"), vector=vec3((k, 1, 2))),
                                               VEC), k)
        writer.finish()
    reader = open_bag(path)
    assert reader.complete and reader.topics() == {"/vec": VEC}
    np.testing.assert_array_equal(read_vectors(reader, "/vec").values[:, 0], np.arange(50.0))


def test_rosbag2_default_preset_file_uncompressed_without_chunk_crc(tmp_path):
    """rosbag2's default mcap preset: uncompressed chunks, chunk CRC 0."""
    from mcap.writer import CompressionType, Writer

    path = tmp_path / "r2.mcap"
    with open(path, "wb") as f:
        writer = Writer(f, compression=CompressionType.NONE, enable_crcs=False, chunk_size=786432)
        writer.start(profile="ros2", library="libmcap 1.4.0")
        schema = writer.register_schema(IMU, "ros2msg", message_definition(IMU).encode())
        channel = writer.register_channel("/imu", "cdr", schema,
                                          {"offered_qos_profiles": qos_profiles_yaml(),
                                           "topic_type_hash": type_hash(IMU)})
        for k in range(100):
            writer.add_message(channel, 10 * k, cdr(imu_msg(10 * k, (k, 0, 0)), IMU), 10 * k)
        writer.finish()
    reader = open_bag(path)
    assert reader.warnings == [] and reader.library == "libmcap 1.4.0"
    stamps, log, values = read_vectors(reader, "/imu")
    np.testing.assert_array_equal(log, 10 * np.arange(100))
    np.testing.assert_array_equal(values[:, 0], np.arange(100.0))


def test_bag_layer_does_not_import_rclpy(tmp_path):
    """`analyze` must work without ROS: writing, reading and decoding never load rclpy."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from crane_twin.bag import BagWriter, open_bag, read_vectors, recover_bag\n"
        f"w = BagWriter({str(tmp_path / 'n.mcap')!r}, {{'case': 'D1-F2-d20-F'}})\n"
        "w.add_topic('/imu', 'sensor_msgs/msg/Imu'); w.close()\n"
        f"read_vectors(open_bag({str(tmp_path)!r}), '/imu')\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosbags', 'mcap_ros2')]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_equal_log_times_keep_file_order_when_a_later_chunk_starts_earlier(tmp_path):
    """A recorder writes derived /tf with the joint states' (earlier) log times, so a
    later chunk can start before the one in front of it; messages of one topic with
    equal log times must still come in file order (an Imu stamp jumped back otherwise)."""
    import struct

    def header(stamp):  # CDR little-endian encapsulation, std_msgs/Header with frame "f"
        sec, nsec = divmod(stamp, 10**9)
        return struct.pack("<4siiI", b"\x00\x01\x00\x00", sec, nsec, 2) + b"f\x00"

    def imu_bytes(stamp):
        head = header(stamp)
        return head + bytes((-(len(head) - 4)) % 8) + np.zeros(37).tobytes()

    def vector_bytes():
        head = header(1)
        return head + bytes((-(len(head) - 4)) % 8) + np.zeros(3).tobytes()

    def cdr_stamp(data):
        sec, nsec = struct.unpack_from("<iI", data, 4)
        return sec * 10**9 + nsec

    path = tmp_path / "late.mcap"
    stamps = []
    with BagWriter(path, {}, chunk_size=2048) as writer:
        writer.add_topic("/imu", IMU)
        writer.add_topic("/late", VEC)
        for k in range(400):
            stamp = 1_000_000 * (k + 1)
            log = 10_000_000 * (k // 10 + 1)  # a 100 Hz clock: ten messages per log time
            writer.write("/imu", imu_bytes(stamp), log, log)
            stamps.append(stamp)
            if k % 10 == 9:  # written late, with an earlier log time
                writer.write("/late", vector_bytes(), log - 5_000_000, log)
    with open_bag(path) as bag:
        assert len(bag._mcaps[0].units) > 4
        vectors = read_vectors(bag, "/imu")
        assert vectors.stamps_ns.tolist() == stamps
        streamed = [cdr_stamp(data) for topic, _type, data, _log in bag.messages() if topic == "/imu"]
        assert streamed == stamps
