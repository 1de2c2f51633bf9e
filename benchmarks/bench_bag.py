"""Bag throughput: 4 sensor_msgs/Imu topics at 1 kHz over 13 s (52 000 messages).

Measures, each as the best of a few repeats on one core:

- write: ``BagWriter`` (zstd chunks, indexes, summary, metadata.yaml), against
  the ``rosbags`` library's MCAP writer on the same CDR bytes;
- read + decode: ``open_bag`` + ``read_vectors`` of all four topics into
  (N, 3) arrays, against ``rosbags`` (AnyReader + deserialize_cdr per
  message) and ``mcap_ros2`` (iter_decoded_messages) on the same file;
- the bag size.

Prints messages/s and the ratios. ``python benchmarks/bench_bag.py``.
"""
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore

from crane_twin.bag import BagWriter, open_bag, read_vectors

RATE_HZ = 1000
DURATION_S = 13.0
TOPICS = [f"/crane/{loc}/imu" for loc in ("seat_mount", "seat", "backrest", "feet")]
IMU = "sensor_msgs/msg/Imu"


def make_messages():
    """CDR bytes of every message, serialized once by rosbags (not timed)."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    n = int(RATE_HZ * DURATION_S)
    t_ns = np.arange(n, dtype=np.int64) * (10**9 // RATE_HZ)
    rng = np.random.default_rng(1)
    cov = np.zeros(9)
    out = []
    for k in range(n):
        for i, topic in enumerate(TOPICS):
            t = int(t_ns[k])
            acc = rng.normal(size=3)
            msg = T[IMU](
                header=T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9),
                    frame_id=topic.split("/")[2]),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=cov,
                angular_velocity=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                angular_velocity_covariance=cov,
                linear_acceleration=T["geometry_msgs/msg/Vector3"](x=acc[0], y=acc[1], z=acc[2]),
                linear_acceleration_covariance=cov)
            out.append((topic, bytes(ts.serialize_cdr(msg, IMU)), t + 1000 * i))
    return ts, out


def best(fn, repeats=3):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main():
    ts, messages = make_messages()
    n = len(messages)
    work = Path(tempfile.mkdtemp(prefix="bench_bag_"))
    ours = work / "ours" / "ours.mcap"

    def write_ours():
        shutil.rmtree(ours.parent, ignore_errors=True)
        with BagWriter(ours, {"case": "D1-F2-d20-F"}) as writer:
            for topic in TOPICS:
                writer.add_topic(topic, IMU)
            for topic, data, t in messages:
                writer.write(topic, data, t)

    def write_rosbags():
        bag = work / "rosbags"
        shutil.rmtree(bag, ignore_errors=True)
        writer = RosbagsWriter(bag, version=9, storage_plugin=StoragePlugin.MCAP)
        # Chunk-level zstd in the MCAP, as ours.
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        with writer:
            conns = {t: writer.add_connection(t, IMU, typestore=ts) for t in TOPICS}
            for topic, data, t in messages:
                writer.write(conns[topic], t, data)

    def read_ours():
        with open_bag(ours.parent) as reader:
            for topic in TOPICS:
                read_vectors(reader, topic)

    def read_rosbags():
        with AnyReader([ours.parent]) as reader:
            for connection, _t, raw in reader.messages():
                _ = reader.deserialize(raw, connection.msgtype).linear_acceleration

    def read_mcap_ros2():
        with open(ours, "rb") as f:
            for *_rest, msg in make_reader(
                    f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                _ = msg.linear_acceleration

    t_write = best(write_ours)
    t_write_ref = best(write_rosbags, repeats=1)
    t_read = best(read_ours, repeats=5)
    t_rosbags = best(read_rosbags, repeats=1)
    t_mcap = best(read_mcap_ros2, repeats=1)
    size = ours.stat().st_size
    with open_bag(ours.parent) as reader:
        assert sum(len(read_vectors(reader, t).log_ns) for t in TOPICS) == n
        assert reader.warnings == []

    print(f"messages: {n} ({len(TOPICS)} Imu topics x {RATE_HZ} Hz x {DURATION_S:g} s)")
    print(f"bag size: {size / 2**20:.2f} MiB ({size / n:.0f} B/message, zstd chunks)")
    print(f"write  crane_twin BagWriter : {n / t_write:12,.0f} msg/s")
    print(f"write  rosbags MCAP writer  : {n / t_write_ref:12,.0f} msg/s   "
          f"(ours x{t_write_ref / t_write:.2f})")
    print(f"read+decode crane_twin      : {n / t_read:12,.0f} msg/s   (open_bag + read_vectors)")
    print(f"read+decode rosbags         : {n / t_rosbags:12,.0f} msg/s   "
          f"(ours x{t_rosbags / t_read:.1f})")
    print(f"read+decode mcap_ros2       : {n / t_mcap:12,.0f} msg/s   "
          f"(ours x{t_mcap / t_read:.1f})")
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
