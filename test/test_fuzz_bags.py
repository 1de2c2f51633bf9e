"""Fuzzed bags: mutations of a real recording must end cleanly, bounded, and never silently.

From one bag of our four Imu topics (written by :class:`crane_twin.bag.BagWriter`,
zstd chunks with CRCs, our ``crane_twin`` record), seeded mutations:
truncation at random offsets, bit flips in chunk data, in record length
fields and in chunk headers, and crafted records (a chunk declaring 2^62
bytes, a zstd bomb, a record length of 2^62, a FIFO for a bag).

Reader level (in process, many cases): ``open_bag`` + iterate + decode
either raises :class:`BagError`, or reads; whatever it could not read is
said in ``warnings`` (a read without warnings returns every message,
byte-identical).

CLI level (``crane-twin analyze`` in a child process under
``RLIMIT_AS`` = 1 GiB, peak memory from ``wait4``'s ``ru_maxrss``): each case
ends in exit 0 with the original report, exit 1 with a report and a warning
naming the lost bytes, or exit 2 with one error line; never a traceback,
never past 30 s, never 1 GB.
"""
import functools
import json
import os
import resource
import struct
import subprocess
import sys
import textwrap
import time
import zlib

import numpy as np
import pytest
import zstandard
from mcap.reader import make_reader

from crane_twin.bag import BagWriter, open_bag, read_vectors
from crane_twin.errors import BagError

IMU = "sensor_msgs/msg/Imu"
LOCATIONS = ("seat_mount", "seat", "backrest", "feet")
MEMORY_LIMIT = 1 << 30  # RLIMIT_AS of the children [B]
CASE_TIMEOUT_S = 30
SEED = 20261217


def imu_cdr(t_ns, acc, frame=b"seat\x00"):
    """A little-endian CDR sensor_msgs/msg/Imu (orientation w = 1, covariances 0)."""
    sec, nsec = divmod(int(t_ns), 10**9)
    head = struct.pack("<4siiI", b"\x00\x01\x00\x00", sec, nsec, len(frame)) + frame
    body = np.zeros(37)
    body[3] = 1.0
    body[25:28] = acc
    return head + bytes((-(len(head) - 4)) % 8) + body.tobytes()


def make_recording(path, seconds=3.0, fs=1000.0, chunk_size=16 * 1024, seed=3):
    """Our four Imu topics, random vibration about gravity, as `crane-twin run` records them."""
    rng = np.random.default_rng(seed)
    n = int(seconds * fs)
    t = (1_000_000_000 + np.arange(n) * (1e9 / fs)).astype(np.int64)
    acc = {loc: rng.normal(0, 0.5, (n, 3)) + [0.0, 0.0, 9.81] for loc in LOCATIONS}
    with BagWriter(path, {"case": "D1-F2-d20-F"}, chunk_size=chunk_size) as writer:
        for loc in LOCATIONS:
            writer.add_topic(f"/crane/{loc}/imu", IMU)
        for k in range(n):
            for i, loc in enumerate(LOCATIONS):
                writer.write(f"/crane/{loc}/imu", imu_cdr(t[k], acc[loc][k]), int(t[k]) + 1000 * i)
    return path


def records(data):
    """(offset, opcode, length) of every top-level record of an MCAP file."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        opcode = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        out.append((pos, opcode, length))
        pos += 9 + length
    return out


def _recording(path, seconds, chunk_size):
    make_recording(path, seconds, chunk_size=chunk_size)
    data = path.read_bytes()
    with open(path, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    with open_bag(path) as reader:
        messages = list(reader.messages())
    assert len(chunks) > 20 and len(messages) == 4 * int(seconds * 1000)
    return data, chunks, messages


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """1 s, for the reader-level cases: (bytes, chunk indexes by offset, messages)."""
    return _recording(tmp_path_factory.mktemp("rec") / "rec.mcap", 1.0, 16 * 1024)


@pytest.fixture(scope="module")
def long_recording(tmp_path_factory):
    """3 s (two intact periods of > 1 s can remain), for the analyze cases."""
    return _recording(tmp_path_factory.mktemp("long") / "long.mcap", 3.0, 48 * 1024)


# ----------------------------------------------------------------- mutations
def truncate(data, chunks, rng):
    return data[:int(rng.integers(8, len(data)))], "truncated"


def flip_chunk_data(data, chunks, rng):
    out = bytearray(data)
    ci = chunks[int(rng.integers(len(chunks)))]
    start = ci.chunk_start_offset + ci.chunk_length - ci.compressed_size
    for _ in range(int(rng.integers(1, 4))):
        i = start + int(rng.integers(ci.compressed_size))
        out[i] ^= 1 << int(rng.integers(8))
    return bytes(out), "chunk data"


def flip_length(data, chunks, rng):
    out = bytearray(data)
    offset, _op, _len = records(data)[int(rng.integers(len(records(data))))]
    out[offset + 1 + int(rng.integers(8))] ^= 1 << int(rng.integers(8))
    return bytes(out), "record length"


def flip_chunk_header(data, chunks, rng):
    out = bytearray(data)
    ci = chunks[int(rng.integers(len(chunks)))]
    # start, end, uncompressed size, crc, compression name, compressed size
    i = ci.chunk_start_offset + 9 + int(rng.integers(8 + 8 + 8 + 4 + 4 + 4 + 8))
    out[i] ^= 1 << int(rng.integers(8))
    return bytes(out), "chunk header"


def huge_uncompressed_size(data, chunks, rng):
    out = bytearray(data)
    ci = chunks[int(rng.integers(len(chunks)))]
    out[ci.chunk_start_offset + 9 + 16:ci.chunk_start_offset + 9 + 24] = struct.pack("<Q", 2**62)
    return bytes(out), "uncompressed size 2^62"


def huge_record_length(data, chunks, rng):
    out = bytearray(data)
    offset, _op, _len = records(data)[int(rng.integers(len(records(data))))]
    out[offset + 1:offset + 9] = struct.pack("<Q", 2**62)
    return bytes(out), "record length 2^62"


# 64 MiB of zeros in a few kB: with the size in its header (patched to claim 4 GiB), and without.
_BOMB = zstandard.ZstdCompressor(level=1).compress(bytes(64 << 20))
_BOMB_UNDECLARED = zstandard.ZstdCompressor(level=1, write_content_size=False).compress(bytes(64 << 20))


def zstd_bomb(data, chunks, rng):
    """A chunk whose data are replaced by a small zstd frame that claims (and the chunk
    declares) 4 GiB, or that expands to 64 MiB without saying so."""
    ci = chunks[int(rng.integers(len(chunks)))]
    frame = bytearray(_BOMB)
    claim = bool(rng.integers(2))
    if claim:  # frame header: magic, descriptor (4-byte content size), window, size
        assert frame[4] >> 6 == 2
        frame[6:10] = struct.pack("<I", 0xFFFFFFFF)
        size = 0xFFFFFFFF
    else:
        frame = bytearray(_BOMB_UNDECLARED)
        size = ci.uncompressed_size
    body = bytearray(data[ci.chunk_start_offset + 9:ci.chunk_start_offset + ci.chunk_length])
    head_len = 8 + 8 + 8 + 4 + 4 + 4  # through the compression name "zstd"
    chunk = (body[:16] + struct.pack("<QI", size, 0) + body[28:head_len]
             + struct.pack("<Q", len(frame)) + frame)
    record = bytes([0x06]) + struct.pack("<Q", len(chunk)) + chunk
    # Spliced in: the offsets after it move, so the summary no longer matches (a damaged file).
    return data[:ci.chunk_start_offset] + record + data[ci.chunk_start_offset + ci.chunk_length:], \
        f"zstd bomb ({'declared 4 GiB' if claim else '64 MiB undeclared'})"


def flip_anywhere(data, chunks, rng):
    out = bytearray(data)
    for i in rng.integers(8, len(data), int(rng.integers(1, 9))):
        out[i] ^= 1 << int(rng.integers(8))
    return bytes(out), "bits anywhere"


def truncate_and_flip_length(data, chunks, rng):
    """No summary to resynchronise with: a damaged length costs the rest of the file."""
    cut, _ = truncate(data, chunks, rng)
    if len(records(cut)) < 2:
        return cut, "truncated, length flipped"
    return flip_length(cut, chunks, rng)[0], "truncated, length flipped"


@functools.cache
def _zeros_frame(megabytes):
    """A zstd frame of ``megabytes`` MiB of zeros (made in pieces) and its CRC."""
    compressor = zstandard.ZstdCompressor(level=1).compressobj()
    block, crc, parts = bytes(1 << 20), 0, []
    for _ in range(megabytes):
        parts.append(compressor.compress(block))
        crc = zlib.crc32(block, crc)
    parts.append(compressor.flush())
    return b"".join(parts), crc


ZEROS_MIB = 128


def valid_zeros_chunk(data, chunks, rng):
    """A well-formed chunk (true size 128 MiB, true CRC, under the cap) of zeros, in a file
    without summary: bounded memory, and no 9-bytes-at-a-time walk through it."""
    frame, crc = _zeros_frame(ZEROS_MIB)
    ci = chunks[int(rng.integers(len(chunks)))]
    body = (struct.pack("<QQQI", ci.message_start_time, ci.message_end_time, ZEROS_MIB << 20, crc)
            + struct.pack("<I", 4) + b"zstd" + struct.pack("<Q", len(frame)) + frame)
    record = bytes([0x06]) + struct.pack("<Q", len(body)) + body
    return data[:ci.chunk_start_offset] + record + data[ci.chunk_start_offset:chunks[-1].chunk_start_offset], \
        f"valid {ZEROS_MIB} MiB chunk of zeros"


MUTATORS = [truncate, flip_chunk_data, flip_length, flip_chunk_header, huge_uncompressed_size,
            huge_record_length, zstd_bomb, flip_anywhere, truncate_and_flip_length, valid_zeros_chunk]


# ------------------------------------------------------------ reader level
def read_everything(path):
    """(messages, warnings, lost spans) of a bag, or raise BagError."""
    with open_bag(path) as reader:
        got = list(reader.messages())
        for topic in reader.topics():
            read_vectors(reader, topic)
        reader.message_counts()
        _ = reader.crane_twin
        return got, list(reader.warnings), reader.lost_spans


def test_reader_on_mutated_recordings(recording, tmp_path):
    """Every mutation: BagError, or a read that says what it lost (a silent read is complete)."""
    data, chunks, messages = recording
    rng = np.random.default_rng(SEED)
    found = {}
    path = tmp_path / "m.mcap"
    for trial in range(90):
        mutate = MUTATORS[trial % len(MUTATORS)]
        damaged, what = mutate(data, chunks, rng)
        path.write_bytes(damaged)
        start = time.monotonic()
        try:
            got, warnings, lost = read_everything(path)
        except BagError as error:
            found.setdefault(f"{what}: BagError", 0)
            found[f"{what}: BagError"] += 1
            assert str(path) in str(error)
            continue
        assert time.monotonic() - start < 10, (what, trial)
        if not warnings:
            assert got == messages, (what, trial)
        else:
            key = f"{what}: {'lost' if len(got) < len(messages) else 'kept all'}"
            found[key] = found.get(key, 0) + 1
        if len(got) < len(messages):
            assert lost and warnings, (what, trial)
            assert any("byte" in w for w in warnings)
        # Nothing read that was not in the file (no garbage messages).
        assert {m[3] for m in got} <= {m[3] for m in messages}, (what, trial)
    print("reader fuzz outcomes:", json.dumps(found, sort_keys=True))


def test_one_damaged_length_loses_nothing_but_its_record(recording, tmp_path):
    """A flipped bit in a chunk's record length: the chunk index gives the length back."""
    data, chunks, messages = recording
    for bit in (3, 13, 40, 61):
        damaged = bytearray(data)
        offset = chunks[len(chunks) // 2].chunk_start_offset
        length = struct.unpack_from("<Q", damaged, offset + 1)[0] ^ (1 << bit)
        damaged[offset + 1:offset + 9] = struct.pack("<Q", length)
        path = tmp_path / f"len{bit}.mcap"
        path.write_bytes(bytes(damaged))
        got, warnings, lost = read_everything(path)
        assert got == messages and not lost
        assert len(warnings) == 1 and "damaged record length" in warnings[0]
        assert "no valid summary" not in warnings[0]


def test_damaged_message_index_resynchronises_at_the_next_chunk(recording, tmp_path):
    data, chunks, messages = recording
    ci = chunks[5]
    damaged = bytearray(data)
    offset = min(ci.message_index_offsets.values())
    damaged[offset + 1:offset + 9] = struct.pack("<Q", 2**62)
    path = tmp_path / "mi.mcap"
    path.write_bytes(bytes(damaged))
    got, warnings, lost = read_everything(path)
    assert got == messages  # the chunk itself is intact and walked
    (span,) = lost
    assert span.start_byte == offset and span.end_byte == chunks[6].chunk_start_offset
    assert "resumed at byte" in warnings[0] and "no valid summary" not in warnings[0]


def test_lost_chunk_is_named_by_bytes_and_log_time(recording, tmp_path):
    data, chunks, messages = recording
    ci = chunks[10]
    damaged = bytearray(data)
    middle = ci.chunk_start_offset + ci.chunk_length - ci.compressed_size // 2
    damaged[middle:middle + 8] = bytes(8)  # the chunk's CRC fails
    path = tmp_path / "chunk.mcap"
    path.write_bytes(bytes(damaged))
    got, warnings, lost = read_everything(path)
    lost_times = {m[3] for m in messages if ci.message_start_time <= m[3] <= ci.message_end_time}
    assert [m for m in messages if m[3] not in lost_times] == got
    (span,) = lost
    assert (span.start_ns, span.end_ns) == (ci.message_start_time, ci.message_end_time)
    assert (span.start_byte, span.end_byte) == (ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length)
    assert f"log time {ci.message_start_time}..{ci.message_end_time} ns" in warnings[0]


def test_fifo_is_refused_at_once(recording, tmp_path):
    data, _chunks, _messages = recording
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    start = time.monotonic()
    with pytest.raises(BagError, match="FIFO"):
        open_bag(fifo)
    folder = tmp_path / "bag"
    folder.mkdir()
    os.mkfifo(folder / "a.mcap")
    os.mkfifo(folder / "metadata.yaml")
    (folder / "b.mcap").write_bytes(data)
    with open_bag(folder) as reader:
        assert len(list(reader.messages())) == len(_messages)
        assert any("a.mcap is a FIFO" in w for w in reader.warnings)
        assert any("metadata.yaml is a FIFO" in w for w in reader.warnings)
    assert time.monotonic() - start < 5


def test_deep_or_huge_json_in_our_record_is_ignored_with_a_warning(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "deep.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="test")
        writer.add_metadata("crane_twin", {"parameters": "[" * 200_000 + "]" * 200_000,
                                           "big": "1" * (5 << 20), "case": "D1-F1-d0-F",
                                           "json_keys": "parameters,big"})
        writer.finish()
    with open_bag(path) as reader:
        record = reader.crane_twin
        assert record == {"case": "D1-F1-d0-F"}
        assert any("'parameters' is nested too deeply" in w for w in reader.warnings)
        assert any("'big' is 5242880 characters long" in w for w in reader.warnings)


# --------------------------------------------------------------- CLI level
CHILD = textwrap.dedent("""
    import contextlib, io, json, os, resource, signal, sys, time, traceback
    os.environ.setdefault("MPLBACKEND", "Agg")
    from crane_twin.cli import main

    class Hang(BaseException):
        pass

    def alarm(*_):
        raise Hang()

    signal.signal(signal.SIGALRM, alarm)
    results = []
    for argv in json.loads(sys.argv[1]):
        err = io.StringIO()
        start = time.monotonic()
        signal.alarm(%d)
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                code = main(argv)
        except Hang:
            code = "hang"
        except BaseException:
            code = "traceback"
            err.write(traceback.format_exc())
        finally:
            signal.alarm(0)
        results.append({"code": code, "stderr": err.getvalue(), "seconds": time.monotonic() - start,
                        "maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss})
    print(json.dumps(results))
""" % CASE_TIMEOUT_S)  # noqa: UP031  (a child script: %d keeps its braces literal)


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def run_child(argv_list, timeout_s):
    """Run the CLI cases in one child under RLIMIT_AS; (results, child's peak RSS [B])."""
    proc = subprocess.Popen([sys.executable, "-c", CHILD, json.dumps(argv_list)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, preexec_fn=_limit_memory, text=True)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise AssertionError(f"the fuzz child hung past {timeout_s} s") from None
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert proc.returncode == 0, err[-3000:]
    return json.loads(out), usage.ru_maxrss * 1024


def check_outcome(result, original, out_dir, what):
    """exit 0 with the original report, 1 with a report naming the lost bytes, 2 with one line."""
    code, stderr = result["code"], result["stderr"]
    assert code in (0, 1, 2), (what, code, stderr[-2000:])
    assert "Traceback" not in stderr, (what, stderr[-2000:])
    assert result["seconds"] < CASE_TIMEOUT_S
    if code == 2:
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("crane-twin analyze: error: "), (what, stderr)
        return "exit 2"
    report = json.loads((out_dir / "report.json").read_text())
    if code == 0:
        assert not stderr.strip(), (what, stderr)
        assert report["sv_rms"] == original["sv_rms"] and report["n_samples"] == original["n_samples"], what
        return "exit 0"
    warnings = [line for line in stderr.splitlines() if ": warning: " in line]
    assert warnings and report["source"]["warnings"], (what, stderr)
    if report["n_samples"] != original["n_samples"]:
        assert report["source"]["lost"] and any("byte" in w for w in warnings), (what, stderr)
    return "exit 1"


def test_analyze_on_mutated_recordings_is_bounded_and_clean(long_recording, tmp_path):
    data, chunks, _messages = long_recording
    rng = np.random.default_rng(SEED + 1)
    cases, argv_list = [], []
    good = tmp_path / "good.mcap"
    good.write_bytes(data)
    argv_list.append(["analyze", str(good), "--out", str(tmp_path / "r_good"), "--no-plots"])
    cases.append(("original", tmp_path / "r_good"))
    for trial in range(20):
        mutate = MUTATORS[trial % len(MUTATORS)]
        damaged, what = mutate(data, chunks, rng)
        path = tmp_path / f"case{trial}.mcap"
        path.write_bytes(damaged)
        out = tmp_path / f"r{trial}"
        argv_list.append(["analyze", str(path), "--out", str(out), "--no-plots"])
        cases.append((what, out))
    fifo = tmp_path / "fifo.mcap"
    os.mkfifo(fifo)
    argv_list.append(["analyze", str(fifo), "--out", str(tmp_path / "r_fifo"), "--no-plots"])
    cases.append(("FIFO", tmp_path / "r_fifo"))
    results, peak = run_child(argv_list, timeout_s=CASE_TIMEOUT_S * 4)
    assert peak < MEMORY_LIMIT
    assert results[0]["code"] == 0, results[0]["stderr"]
    original = json.loads((tmp_path / "r_good" / "report.json").read_text())
    outcomes = {}
    for (what, out), result in zip(cases[1:], results[1:]):
        key = f"{what}: {check_outcome(result, original, out, what)}"
        outcomes[key] = outcomes.get(key, 0) + 1
    assert results[-1]["code"] == 2 and "FIFO" in results[-1]["stderr"]
    print(f"analyze fuzz outcomes (peak RSS {peak / 2**20:.0f} MiB):", json.dumps(outcomes, sort_keys=True))


@pytest.mark.parametrize("mutate", [huge_uncompressed_size, zstd_bomb, huge_record_length, valid_zeros_chunk],
                         ids=lambda m: m.__name__)
def test_crane_twin_analyze_process_stays_under_1_gb(long_recording, tmp_path, mutate):
    """The worst inputs through the real `crane-twin analyze` process, memory read by wait4."""
    data, chunks, _messages = long_recording
    damaged, what = mutate(data, chunks, np.random.default_rng(SEED + 2))
    path = tmp_path / "worst.mcap"
    path.write_bytes(damaged)
    cli = [sys.executable, "-m", "crane_twin.cli", "analyze", str(path), "--out", str(tmp_path / "r"),
           "--no-plots"]
    proc = subprocess.Popen(cli, stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=_limit_memory)
    deadline = time.monotonic() + CASE_TIMEOUT_S
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"{what}: crane-twin analyze still running after {CASE_TIMEOUT_S} s")
        time.sleep(0.05)
    proc.returncode = os.waitstatus_to_exitcode(status)
    stderr = proc.stderr.read().decode()
    assert usage.ru_maxrss * 1024 < MEMORY_LIMIT
    assert proc.returncode in (1, 2) and "Traceback" not in stderr, stderr
    if proc.returncode == 1:
        assert "byte" in stderr and (tmp_path / "r" / "report.json").exists()


def test_without_summary_a_damaged_length_resumes_at_the_next_chunk(recording, tmp_path):
    """A killed recorder's file (no summary) with one chunk's length damaged: the chunks after
    it are found by their signature and read; only the damaged one is lost."""
    data, chunks, messages = recording
    cut = chunks[-3].chunk_start_offset  # the last chunks and the summary are gone
    damaged = bytearray(data[:cut])
    ci = chunks[8]
    damaged[ci.chunk_start_offset + 1:ci.chunk_start_offset + 9] = struct.pack("<Q", 2**62)
    path = tmp_path / "killed.mcap"
    path.write_bytes(bytes(damaged))
    got, warnings, lost = read_everything(path)
    kept = [ci_ for k, ci_ in enumerate(chunks[:-3]) if k != 8]
    expected = [m for m in messages if any(c.message_start_time <= m[3] <= c.message_end_time for c in kept)]
    assert got == expected
    assert "no valid summary, so reading resumed at byte " + str(chunks[9].chunk_start_offset) in warnings[0]
    assert (lost[0].start_byte, lost[0].end_byte) == (ci.chunk_start_offset, chunks[9].chunk_start_offset)
    assert "truncated at byte" in warnings[-1]


def test_damage_in_the_summary_section_loses_no_message(recording, tmp_path):
    """A flipped byte in the summary: its CRC fails, the data are read by scanning, and the
    warning says that only the summary was damaged."""
    data, chunks, messages = recording
    path = tmp_path / "summary.mcap"
    damaged = bytearray(data)
    (summary_start,) = struct.unpack_from("<Q", data, len(data) - 8 - 20)
    statistics = next(pos for pos, op, _n in records(data) if pos >= summary_start and op == 0x0B)
    damaged[statistics + 1:statistics + 9] = struct.pack("<Q", 2**62)
    path.write_bytes(bytes(damaged))
    got, warnings, lost = read_everything(path)
    assert got == messages and not lost
    assert warnings == [f"{path}: damaged or truncated at byte {statistics} of {len(data)}, in the summary "
                        f"section (an incomplete statistics record of {2**62} bytes); every chunk before it "
                        "was read, no message is lost"]


@pytest.mark.parametrize("record", [
    {"parameters": '{"nodes": {"a.yaml": {"comfort": {"ros__parameters": {"report_at_s": Infinity}}}}}',
     "recorder": '{"parameter_files": [["a.yaml"]], "end_time_s": 1e400}'},
    {"parameters": '{"nodes": [1, 2]}', "recorder": '{"parameter_files": {"x": 1}, "end_time_s": "nan"}'},
    {"parameters": '{"nodes": {"a.yaml": {"/**": {"ros__parameters": {"report_at_s": true}}}}}',
     "recorder": '[1]'},
    {"parameters": '{"nodes": {"a.yaml": {"comfort": {"ros__parameters": {"report_at_s": 2.5}}}}}',
     "recorder": '{"parameter_files": [{"a": 1}, "a.yaml"], "end_time_s": -3}'},
], ids=["inf and unhashable", "lists and nan", "bool", "dict in order"])
def test_hostile_values_in_our_record_never_raise(long_recording, tmp_path, record):
    """Values of our crane_twin record read by analyze (report instant) are the bag's text."""
    from mcap.writer import Writer

    from crane_twin.report.analysis import analyze_bag

    data, _chunks, messages = long_recording
    path = tmp_path / "hostile.mcap"
    source = tmp_path / "src.mcap"
    source.write_bytes(data)
    with open(path, "wb") as f, open_bag(source) as src:
        writer = Writer(f)
        writer.start(profile="ros2", library="test")
        writer.add_metadata("crane_twin", {**record, "json_keys": "parameters,recorder"})
        schema = writer.register_schema(IMU, "ros2msg", b"")
        channels = {topic: writer.register_channel(topic, "cdr", schema, {}) for topic in src.topics()}
        for topic, _type, payload, log_ns in src.messages():
            writer.add_message(channels[topic], log_ns, payload, log_ns)
        writer.finish()
    analysis = analyze_bag(path, keep_weighted=False)
    instant = analysis.report["source"]["report_instant_s"]
    assert instant is None or instant == 2.5
