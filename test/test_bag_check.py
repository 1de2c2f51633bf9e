"""crane_twin.bag.check: a bag's state as it is on disk, and an unfinished bag made finished."""
import struct

from crane_twin.bag import BagWriter, open_bag
from crane_twin.bag.check import MCAP_MAGIC, finish_bag, inspect_bag


def _imu_cdr(k):
    # Header-first CDR: encapsulation, stamp sec/nanosec, empty frame id; enough for the writer.
    return b"\x00\x01\x00\x00" + struct.pack("<iI", 0, k * 1_000_000) + struct.pack("<I", 1) + b"\x00" * 4


def _write(path, n, close=True):
    writer = BagWriter(path, {"case": "check"})
    writer.add_topic("/crane/seat/imu", "sensor_msgs/msg/Imu")
    for k in range(n):
        writer.write("/crane/seat/imu", _imu_cdr(k), k * 1_000_000)
        if k == n // 2:
            writer.flush()  # one finished chunk a kill would leave
    if close:
        writer.close()
    return writer


def test_a_closed_bag_is_finished(tmp_path):
    _write(tmp_path / "run.mcap", 100)
    state = inspect_bag(tmp_path / "run.mcap")
    assert state.exists and state.finished and state.messages == 100 and not state.recovered
    assert state.describe() == "finished MCAP, 100 messages (checked: footer, summary, every chunk)"
    assert finish_bag(tmp_path / "run.mcap") == state  # left alone


def test_no_file_is_no_bag(tmp_path):
    state = finish_bag(tmp_path / "run.mcap")
    assert not state.exists and state.describe() == "no bag was written"


def test_an_unfinished_bag_is_said_so_and_rewritten_finished(tmp_path):
    path = tmp_path / "run.mcap"
    writer = _write(path, 100, close=False)  # a recorder that never closed: no summary, no footer
    data = path.read_bytes()
    assert data.startswith(MCAP_MAGIC) and not data.endswith(MCAP_MAGIC)
    state = inspect_bag(path)
    assert state.exists and not state.finished and state.describe().startswith("UNFINISHED MCAP, 51 messages")
    after = finish_bag(path)
    assert after.finished and after.recovered and after.messages == 51  # the finished chunk
    assert after.describe().startswith("finished MCAP, rewritten from the recorder's unfinished file, 51 messages")
    with open_bag(tmp_path) as reader:  # a rosbag2 directory again: metadata.yaml rewritten to match
        assert reader.complete and not reader.warnings and reader.message_counts() == {"/crane/seat/imu": 51}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metadata.yaml", "run.mcap"]
    writer._sink._file.close()


def test_a_file_with_nothing_readable_is_removed(tmp_path):
    path = tmp_path / "run.mcap"
    path.write_bytes(MCAP_MAGIC[:5])  # killed right after creating the file
    assert not inspect_bag(path).finished
    assert not finish_bag(path).exists and not path.exists()


def test_a_footer_pointing_at_the_wrong_summary_is_not_finished_and_is_rewritten(tmp_path):
    """The footer of a recorder interrupted between writing a chunk and counting its bytes points
    into that chunk: the mcap library's reader fails there, so the file is not finished, although
    reading it through finds every message (CI, 20 Dec 2026)."""
    from mcap.reader import make_reader
    path = tmp_path / "run.mcap"
    _write(path, 100)
    data = bytearray(path.read_bytes())
    footer = len(data) - 8 - 29  # opcode, length, summary start, summary offset start, CRC
    (start,) = struct.unpack_from("<Q", data, footer + 9)
    struct.pack_into("<Q", data, footer + 9, start - 100)  # into the last chunk
    path.write_bytes(bytes(data))
    with open_bag(path) as reader:
        assert reader.complete and reader.message_counts() == {"/crane/seat/imu": 100}
        assert len(reader.warnings) == 1
        assert f"the footer's summary (at byte {start - 100}) does not match its CRC" in reader.warnings[0]
    state = inspect_bag(path)
    assert not state.finished and state.messages == 100
    after = finish_bag(path)
    assert after.finished and after.recovered and after.messages == 100
    with open(path, "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == 100
