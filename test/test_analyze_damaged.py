"""``crane-twin analyze`` on damaged bags: a lost span is a warning and exit 1, never the end.

The report is made from the intact periods, joined as ISO 2631-1 combines
an exposure of several periods (sums of squares and of fourth powers add),
without interpolating across the lost span; stamps that repeat and messages
that do not decode get a clear handling.
"""
import json
import struct

import numpy as np
import pytest
from mcap.reader import make_reader
from test_fuzz_bags import IMU, LOCATIONS, imu_cdr, make_recording

from crane_twin.bag import BagWriter
from crane_twin.cli import main as cli_main
from crane_twin.comfort.evaluator import evaluate
from crane_twin.report.analysis import analyze_bag

FS = 1000.0


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """3 s of our four Imu topics, 48 KiB chunks; (path, bytes, chunk indexes by offset)."""
    path = make_recording(tmp_path_factory.mktemp("rec") / "rec.mcap", 3.0, chunk_size=48 * 1024)
    with open(path, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    return path, path.read_bytes(), chunks


def _spoil(data, chunks, numbers):
    """The file with the compressed data of the chunks ``numbers`` zeroed in their middle."""
    out = bytearray(data)
    for k in numbers:
        ci = chunks[k]
        middle = ci.chunk_start_offset + ci.chunk_length - ci.compressed_size // 2
        out[middle:middle + 8] = bytes(8)
    return bytes(out)


def _signals(seed=3, n=3000):
    """The recording's samples (make_recording draws them so)."""
    rng = np.random.default_rng(seed)
    return {loc: rng.normal(0, 0.5, (n, 3)) + [0.0, 0.0, 9.81] for loc in LOCATIONS}


@pytest.mark.parametrize("lost", [(16,), (15, 16, 17)], ids=["one chunk (35 ms)", "three chunks (> max gap)"])
def test_lost_chunks_give_exit_1_and_a_report_of_the_intact_periods(bag, tmp_path, capsys, lost):
    path, data, chunks = bag
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(_spoil(data, chunks, lost))
    code = cli_main(["analyze", str(damaged), "--out", str(tmp_path / "r"), "--no-plots"])
    err = capsys.readouterr().err
    assert code == 1, err
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    first, last = chunks[lost[0]], chunks[lost[-1]]
    # Every lost chunk named by its bytes and log times, in the warnings and the report's source.
    for k in lost:
        ci = chunks[k]
        assert f"chunk at byte {ci.chunk_start_offset} (log time {ci.message_start_time}..{ci.message_end_time} ns)" in err
    assert [span["log_time_ns"] for span in report["source"]["lost"]] == [
        [chunks[k].message_start_time, chunks[k].message_end_time] for k in lost]
    assert len(report["source"]["periods"]) == 2 and "2 intact period(s)" in err
    # The samples that remain, and nothing invented: log times k ms + 1 s (+ i us per topic).
    t_first = (first.message_start_time - 1_000_000_000) // 1_000_000
    t_last = (last.message_end_time - 1_000_000_000) // 1_000_000
    keep = np.r_[0:t_first, t_last + 1:3000]
    assert report["n_samples"] == {loc: keep.size for loc in LOCATIONS}
    assert report["duration_s"] == pytest.approx(keep.size / FS)
    # = one exposure of the two periods: the evaluation of their samples joined
    # (sums of squares and fourth powers add; the filters run on across the gap).
    signals = _signals()
    expected = evaluate({loc: v[keep] for loc, v in signals.items()}, FS)
    for loc in LOCATIONS:
        for axis in "xyz":
            for index in ("rms", "vdv", "mtvv", "crest_factor"):
                assert report["locations"][loc][axis][index] == pytest.approx(
                    expected["locations"][loc][axis][index], rel=1e-9), (loc, axis, index)
    assert report["sv_rms"] == pytest.approx(expected["sv_rms"], rel=1e-9)


def test_a_gap_that_is_not_a_lost_span_still_stops(tmp_path, capsys):
    """A record with a real 0.2 s hole (nothing damaged): the old one-line refusal stays."""
    path = tmp_path / "holed.mcap"
    with BagWriter(path, {"case": "D1-F2-d20-F"}) as writer:
        for loc in LOCATIONS:
            writer.add_topic(f"/crane/{loc}/imu", IMU)
        for k in [*range(1000), *range(1200, 2500)]:
            t = 1_000_000_000 + k * 1_000_000
            for loc in LOCATIONS:
                writer.write(f"/crane/{loc}/imu", imu_cdr(t, (0.1, 0.2, 9.81)), t)
    assert cli_main(["analyze", str(path), "--out", str(tmp_path / "r"), "--no-plots"]) == 2
    assert "exceeds max_gap_s" in capsys.readouterr().err


def _bag_of(path, messages):
    """One seat Imu topic, ``messages`` = [(log time ns, CDR bytes)]."""
    with BagWriter(path, {"case": "D1-F2-d20-F"}) as writer:
        writer.add_topic("/crane/seat/imu", IMU)
        for log_ns, data in messages:
            writer.write("/crane/seat/imu", data, log_ns)
    return path


def test_repeated_stamps_are_dropped_with_a_note(tmp_path):
    """Every message recorded twice (same stamp, same log time): no ZeroDivisionError."""
    times = 1_000_000_000 + np.arange(2000) * 1_000_000
    acc = np.random.default_rng(1).normal(0, 0.3, (2000, 3))
    messages = [(int(t), imu_cdr(t, a)) for t, a in zip(times, acc) for _twice in range(2)]
    path = _bag_of(tmp_path / "twice.mcap", messages)
    analysis = analyze_bag(path, keep_weighted=False)
    assert analysis.report["n_samples"] == {"seat": 2000}
    (note,) = [w for w in analysis.warnings if "repeat the time" in w]
    assert note.startswith("/crane/seat/imu: 2000 message(s) repeat the time (log time (header stamps not increasing))")
    assert "the first at 1000000000 ns (message 1)" in note


def test_one_repeated_time_for_all_is_one_error_line(tmp_path, capsys):
    messages = [(1_000_000_000, imu_cdr(1_000_000_000, (0.0, 0.0, 9.81)))] * 50
    path = _bag_of(tmp_path / "same.mcap", messages)
    assert cli_main(["analyze", str(path), "--out", str(tmp_path / "r"), "--no-plots"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "record too short" in lines[0], lines


def test_a_bag_where_nothing_decodes_says_so(tmp_path, capsys):
    messages = [(1_000_000_000 + k * 1_000_000, struct.pack("<4sI", b"\x00\x01\x00\x00", k)) for k in range(100)]
    path = _bag_of(tmp_path / "garbage.mcap", messages)
    assert cli_main(["analyze", str(path), "--out", str(tmp_path / "r"), "--no-plots"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert "the messages of /crane/seat/imu (sensor_msgs/msg/Imu, 100 messages)" in lines[0]
    assert "could not be decoded" in lines[0] and "is not in" not in lines[0]


def _lagging_recording(path, seconds=3.0, batch_ms=10):
    """Our four Imu topics logged as crane-twin run's recorder logs them: in batches, every message of
    a batch at the batch's log time, after its stamp. A chunk boundary then falls inside a batch,
    and two chunks share its log time."""
    n = int(seconds * FS)
    t = (1_000_000_000 + np.arange(n) * 1_000_000).astype(np.int64)
    signals = _signals(n=n)
    batch = batch_ms * 1_000_000
    messages = sorted(((int(t[k]) // batch + 1) * batch, k, i) for i in range(len(LOCATIONS)) for k in range(n))
    with BagWriter(path, {"case": "D1-F2-d20-F"}, chunk_size=48 * 1024) as writer:
        for loc in LOCATIONS:
            writer.add_topic(f"/crane/{loc}/imu", IMU)
        for log, k, i in messages:
            writer.write(f"/crane/{LOCATIONS[i]}/imu", imu_cdr(t[k], signals[LOCATIONS[i]][k]), log)
    with open(path, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    return path.read_bytes(), chunks


def test_a_lost_chunk_whose_log_times_are_not_the_stamps_gives_the_intact_periods(tmp_path, capsys):
    """Issue 18: a crane-twin bag (log times after the stamps) with one chunk failing its CRC stopped
    with 'gap of 0.37 s ... exceeds max_gap_s': the periods were cut in log time, not in the stamps."""
    data, chunks = _lagging_recording(tmp_path / "rec.mcap")
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(_spoil(data, chunks, [len(chunks) // 2]))
    code = cli_main(["analyze", str(damaged), "--out", str(tmp_path / "r"), "--no-plots"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "fails its CRC check" in err and "2 intact period(s)" in err
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    counts = set(report["n_samples"].values())
    assert len(counts) == 1 and 2000 < counts.pop() < 3000  # one common cut for every location
    assert len(report["source"]["periods"]) == 2 and len(report["source"]["lost"]) == 1


def test_a_foreign_record_with_a_real_gap_is_evaluated_around_it_and_the_gap_named(tmp_path, capsys):
    path = tmp_path / "foreign.mcap"
    with BagWriter(path, {}) as writer:  # no crane_twin metadata naming a case: a foreign record
        writer.add_topic("/imu/data", IMU)
        signals = _signals()["seat"]
        for k in [*range(1200), *range(1400, 3000)]:
            t = 1_000_000_000 + k * 1_000_000
            writer.write("/imu/data", imu_cdr(t, signals[k]), t)
    code = cli_main(["analyze", str(path), "--topic", "seat=/imu/data", "--out", str(tmp_path / "r"), "--no-plots"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "gap of 0.2010 s in the data, from t = 1.199 to 1.400 s" in err and "max_gap_s = 0.05 s" in err
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert report["n_samples"] == {"seat": 2800} and len(report["source"]["periods"]) == 2
