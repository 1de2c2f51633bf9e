"""Damaged bags: truncated at any byte, killed writers, corrupt chunks, not MCAP at all."""
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from crane_twin.bag import BagWriter, open_bag, read_vectors, recover_bag
from crane_twin.errors import BagError

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
VEC = "geometry_msgs/msg/Vector3Stamped"


def vec_cdr(k):
    stamp = T["builtin_interfaces/msg/Time"](sec=k // 1000, nanosec=(k % 1000) * 10**6)
    msg = T[VEC](header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="f" * (k % 5)),
                 vector=T["geometry_msgs/msg/Vector3"](x=float(k), y=0.5 * k, z=-1.0))
    return bytes(TS.serialize_cdr(msg, VEC))


@pytest.fixture(scope="module")
def sound_bag(tmp_path_factory):
    """A bag of many small chunks, and per chunk (end byte, messages in it)."""
    path = tmp_path_factory.mktemp("sound") / "sound.mcap"
    with BagWriter(path, {"case": "D1-F2-d20-F"}, chunk_size=4096) as writer:
        writer.add_topic("/a", VEC)
        writer.add_topic("/b", VEC)
        for k in range(1500):
            writer.write("/a" if k % 3 else "/b", vec_cdr(k), k * 10**6)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    chunks = sorted((ci.chunk_start_offset + ci.chunk_length,
                     (ci.message_start_time, ci.message_end_time)) for ci in summary.chunk_indexes)
    return path, path.read_bytes(), chunks


def expected_after_cut(chunks, cut):
    """Log times [ns] of every message in a chunk that ends at or before the cut."""
    times = []
    for end, (first, last) in chunks:
        if end <= cut:
            times.extend(range(first, last + 1, 10**6))
    return times


def read_all(reader):
    """Every message and every vector topic, allowing only BagError."""
    got = [m[3] for m in reader.messages()]
    for topic in reader.topics():
        read_vectors(reader, topic)
    return got


def test_truncated_at_seeded_offsets_recovers_every_whole_chunk(sound_bag, tmp_path):
    path, data, chunks = sound_bag
    rng = np.random.default_rng(2024)
    cuts = sorted(set(rng.integers(0, len(data), 25).tolist()
                      + [0, 5, 8, 30, chunks[3][0], chunks[3][0] + 1, chunks[-1][0], len(data) - 1,
                         len(data) - 8]))
    for cut in cuts:
        cut_path = tmp_path / f"cut_{cut}.mcap"
        cut_path.write_bytes(data[:cut])
        if cut < 8:
            with pytest.raises(BagError, match=str(cut_path)):
                open_bag(cut_path)
            continue
        reader = open_bag(cut_path)
        got = read_all(reader)
        assert got == expected_after_cut(chunks, cut), cut
        assert reader.warnings and str(cut_path) in reader.warnings[0]
        assert "truncated at byte" in reader.warnings[0]
        if got:  # our record is written before the first chunk, so it survives
            assert reader.crane_twin["case"] == "D1-F2-d20-F"
        reader.close()


def test_sound_file_has_no_warning(sound_bag):
    path, _data, chunks = sound_bag
    reader = open_bag(path)
    assert read_all(reader) == [k * 10**6 for k in range(1500)]
    assert reader.warnings == [] and reader.complete


def test_corrupt_chunk_is_skipped_and_the_rest_read(sound_bag, tmp_path):
    path, data, chunks = sound_bag
    with open(path, "rb") as f:
        index = sorted(make_reader(f).get_summary().chunk_indexes,
                       key=lambda ci: ci.chunk_start_offset)
    victim = index[4]
    damaged = bytearray(data)
    middle = victim.chunk_start_offset + victim.chunk_length // 2
    damaged[middle:middle + 16] = bytes(16)  # zero 16 bytes inside the compressed data
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(damaged))
    reader = open_bag(bad)
    got = read_all(reader)
    lost = set(range(victim.message_start_time, victim.message_end_time + 1, 10**6))
    assert got == [k * 10**6 for k in range(1500) if k * 10**6 not in lost]
    assert any(f"chunk at byte {victim.chunk_start_offset}" in w for w in reader.warnings)


@pytest.mark.parametrize("content", [b"", b"not a bag\n" * 10, b"\x89MCAP", None])
def test_not_an_mcap_is_bag_error_naming_the_file(tmp_path, content):
    path = tmp_path / "junk.mcap"
    path.write_bytes(np.random.default_rng(5).bytes(4096) if content is None else content)
    with pytest.raises(BagError, match=str(path)):
        open_bag(path)


def test_magic_then_garbage_reads_nothing_with_warning(tmp_path):
    path = tmp_path / "g.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + np.random.default_rng(9).bytes(5000))
    reader = open_bag(path)
    assert read_all(reader) == [] and reader.warnings


def test_bad_paths(tmp_path):
    with pytest.raises(BagError, match="does not exist"):
        open_bag(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="holds no .mcap file"):
        open_bag(tmp_path / "empty")
    sqlite = tmp_path / "sq"
    sqlite.mkdir()
    (sqlite / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n"
        "  relative_file_paths: [sq_0.db3]\n")
    with pytest.raises(BagError, match="only 'mcap' is supported"):
        open_bag(sqlite)


def test_recover_truncated_file_gives_valid_indexed_mcap(sound_bag, tmp_path):
    path, data, chunks = sound_bag
    cut = (chunks[5][0] + chunks[6][0]) // 2  # inside the 7th chunk
    src = tmp_path / "src" / "killed.mcap"
    src.parent.mkdir()
    src.write_bytes(data[:cut])
    dst = tmp_path / "fixed" / "fixed.mcap"
    warnings = recover_bag(src, dst)
    assert warnings and "truncated" in warnings[0]
    expected = expected_after_cut(chunks, cut)
    with open(dst, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()  # needs a complete summary and footer
        assert summary.statistics.message_count == len(expected)
        assert [m.log_time for _s, _c, m in reader.iter_messages(log_time_order=True)] == expected
    fixed = open_bag(dst)
    assert fixed.complete and fixed.warnings == []
    assert fixed.crane_twin["case"] == "D1-F2-d20-F"
    source = open_bag(src)
    assert list(fixed.records()) == list(source.records())
    assert fixed.channel_metadata("/a") == source.channel_metadata("/a")
    with AnyReader([dst.parent]) as anyreader:
        assert sum(1 for _ in anyreader.messages()) == len(expected)


CHILD = textwrap.dedent("""
    import struct, sys, time
    from crane_twin.bag import BagWriter
    writer = BagWriter(sys.argv[1], {"case": "D0-F1-d0-F"}, flush_interval_s=0.02)
    writer.add_topic("/v", "geometry_msgs/msg/Vector3Stamped")
    k = 0
    while True:
        # A valid Vector3Stamped: stamp k ms, empty frame_id, vector (k, 0, 0).
        body = struct.pack("<4sIII4xddd", b"\\x00\\x01\\x00\\x00", k // 1000,
                           (k % 1000) * 10**6, 1, float(k), 0.0, 0.0)
        writer.write("/v", body, k * 10**6)
        k += 1
        if k % 50 == 0:
            time.sleep(0.001)
""")


def test_killed_writer_leaves_a_recoverable_file(tmp_path):
    path = tmp_path / "live" / "live.mcap"
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)])
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (not path.exists() or path.stat().st_size < 40_000):
            time.sleep(0.02)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(10)
    assert child.returncode == -signal.SIGKILL
    assert not (path.parent / "metadata.yaml").exists()
    reader = open_bag(path.parent)
    assert reader.warnings and not reader.complete
    stamps, log, values = read_vectors(reader, "/v")
    n = len(log)
    assert n > 500  # 40 kB of chunks on disk
    np.testing.assert_array_equal(log, np.arange(n) * 10**6)  # a gap-free prefix
    np.testing.assert_array_equal(stamps, log)
    np.testing.assert_array_equal(values[:, 0], np.arange(n, dtype=float))
    assert reader.crane_twin["case"] == "D0-F1-d0-F"
    out = tmp_path / "fixed" / "fixed.mcap"
    recover_bag(path.parent, out)
    assert open_bag(out).message_counts() == {"/v": n}
    assert os.path.getsize(out) > 0


@pytest.fixture(scope="module")
def plain_bag(tmp_path_factory):
    """rosbag2's default preset: uncompressed chunks without CRC, so nothing flags a flipped byte."""
    from mcap.writer import CompressionType, Writer
    path = tmp_path_factory.mktemp("plain") / "plain.mcap"
    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=4096, compression=CompressionType.NONE, enable_crcs=False)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema(VEC, "ros2msg", b"")
        channel = writer.register_channel("/v", "cdr", schema, {"offered_qos_profiles": ""})
        for k in range(600):
            writer.add_message(channel, k * 10**6, vec_cdr(k), k * 10**6)
        writer.finish()
    return path.read_bytes()


def test_flipped_bytes_never_raise_anything_but_bag_error(plain_bag, tmp_path):
    """Seeded byte flips anywhere (message-index offsets, record lengths, chunk headers):
    every read and a recovery either work, with warnings, or raise BagError."""
    rng = np.random.default_rng(77)
    n_read = 0
    for trial in range(120):
        damaged = bytearray(plain_bag)
        for i in rng.integers(8, len(damaged), rng.integers(1, 12)):
            damaged[i] = rng.integers(0, 256)
        path = tmp_path / f"flip{trial % 3}.mcap"
        path.write_bytes(bytes(damaged))
        try:
            with open_bag(path) as reader:
                read_all(reader)
                reader.message_counts()
            recover_bag(path, tmp_path / "out" / f"r{trial % 3}.mcap")
            n_read += 1
        except BagError:
            pass
    assert n_read > 60  # most flips hit message bytes, which are read back as they are


def test_corrupt_message_index_offset_falls_back_to_walking_the_chunk(sound_bag, tmp_path):
    """A message-index entry pointing far outside its chunk (u64, negative as int64)."""
    path, data, _chunks = sound_bag
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    ci = min(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    channel_id, index_offset = next(iter(ci.message_index_offsets.items()))
    damaged = bytearray(data)
    # MessageIndex record: opcode, u64 length, u16 channel, u32 entries length, (u64 time, u64 offset)...
    first_offset = index_offset + 1 + 8 + 2 + 4 + 8
    damaged[first_offset:first_offset + 8] = (2**63 + 12345).to_bytes(8, "little")
    bad = tmp_path / "bad_index.mcap"
    bad.write_bytes(bytes(damaged))
    reader = open_bag(bad)
    assert read_all(reader) == [k * 10**6 for k in range(1500)]


@pytest.mark.parametrize("text", [
    "rosbag2_bagfile_information: [1, 2]\n", "- 1\n",
    "rosbag2_bagfile_information:\n  relative_file_paths: [5, null]\n",
    "rosbag2_bagfile_information:\n  relative_file_paths: [sound.mcap]\n"
    "  topics_with_message_count: [{topic_metadata: 3}]\n",
])
def test_garbage_metadata_yaml_is_a_warning_not_a_crash(sound_bag, tmp_path, text):
    path, data, _chunks = sound_bag
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "sound.mcap").write_bytes(data)
    (bag / "metadata.yaml").write_text(text)
    reader = open_bag(bag)
    assert len(read_all(reader)) == 1500


def test_recovery_leaves_the_source_bag_untouched(sound_bag, tmp_path):
    path, data, _chunks = sound_bag
    bag = tmp_path / "run"
    with BagWriter(bag / "run.mcap", {"case": "D1-F2-d20-F"}) as writer:
        writer.add_topic("/a", VEC)
        for k in range(50):
            writer.write("/a", vec_cdr(k), k * 10**6)
    yaml_before = (bag / "metadata.yaml").read_bytes()
    with pytest.raises(BagError, match="metadata.yaml it would overwrite"):
        recover_bag(bag, bag / "fixed.mcap")
    assert recover_bag(bag) == []
    out = tmp_path / "run.recovered" / "run.recovered.mcap"
    assert open_bag(out.parent).message_counts() == {"/a": 50}
    assert (bag / "metadata.yaml").read_bytes() == yaml_before
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run.mcap"]
    assert open_bag(bag).message_counts() == {"/a": 50}      # no doubled messages
    # a bare file: its own directory beside it
    assert recover_bag(bag / "run.mcap", write_metadata_yaml=False) == []
    assert (bag / "run.recovered" / "run.recovered.mcap").is_file()


def test_recovery_writes_humble_qos_in_the_version_9_form(tmp_path):
    """Integer QoS enums (metadata <= v8) become v9 strings, as the rebuilt rosbag2 record says."""
    import yaml
    from mcap.writer import Writer

    humble = ("- history: 1\n  depth: 7\n  reliability: 2\n  durability: 1\n"
              "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
              "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n"
              "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
              "  avoid_ros_namespace_conventions: false")
    src = tmp_path / "humble.mcap"
    with open(src, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="libmcap 0.8.0")
        schema = writer.register_schema(VEC, "ros2msg", b"")
        channel = writer.register_channel("/v", "cdr", schema, {"offered_qos_profiles": humble})
        writer.add_message(channel, 5, vec_cdr(1), 5)
        writer.finish()
    out = tmp_path / "out" / "fixed.mcap"
    assert recover_bag(src, out) == []
    (qos,) = yaml.safe_load(open_bag(out).channel_metadata("/v")["offered_qos_profiles"])
    assert qos["history"] == "keep_last" and qos["depth"] == 7
    assert qos["reliability"] == "best_effort" and qos["durability"] == "transient_local"
    assert qos["liveliness"] == "automatic"
    assert qos["deadline"] == {"sec": 2147483647, "nsec": 4294967295}
