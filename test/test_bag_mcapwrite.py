"""crane_twin.bag.mcapwrite.BulkWriter writes what mcap's own Writer writes, byte for byte."""
import io

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from crane_twin.bag.mcapwrite import BulkWriter

_LIBRARY_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}


def _script(seed):
    """A seeded sequence of writer calls: schemas, channels, batches (some empty), metadata, flushes."""
    rng = np.random.default_rng(seed)
    calls = [("schema", "pkg/msg/A", "ros2msg", b"float64 x"), ("schema", "pkg/msg/B", "ros2msg", b"")]
    for c in range(4):
        calls.append(("channel", f"/t{c}", "cdr", 1 + c % 2, {"offered_qos_profiles": f"q{c}"}))
    calls.append(("metadata", "crane_twin", {"case": "D1-F2-d20-F"}))
    log = 0
    for _ in range(400):
        kind = rng.random()
        if kind < 0.02:
            calls.append(("flush",))
        elif kind < 0.03:
            calls.append(("metadata", f"m{rng.integers(99)}", {"k": "v" * int(rng.integers(0, 40))}))
        else:
            log += int(rng.integers(0, 3_000_000))
            n = int(rng.integers(0, 30))
            datas = [rng.bytes(int(rng.integers(0, 400))) for _ in range(n)]
            pubs = [log + int(rng.integers(0, 10**6)) for _ in range(n)]
            calls.append(("messages", int(rng.integers(1, 5)), max(0, log - int(rng.integers(0, 5_000_000))), datas, pubs))
    return calls


def _write_with_library(calls, compression, chunk_size):
    out = io.BytesIO()
    w = Writer(out, chunk_size=chunk_size, compression=_LIBRARY_COMPRESSION[compression], index_types=IndexType.ALL,
               repeat_channels=True, repeat_schemas=True, use_chunking=True, use_statistics=True,
               use_summary_offsets=True)
    _play(w, calls, batch=False)
    return out.getvalue()


def _write_in_bulk(calls, compression, chunk_size):
    out = io.BytesIO()
    _play(BulkWriter(out, chunk_size=chunk_size, compression=compression), calls, batch=True)
    return out.getvalue()


def _play(w, calls, batch):
    w.start("ros2", "crane_twin test")
    for call in calls:
        if call[0] == "schema":
            w.register_schema(*call[1:])
        elif call[0] == "channel":
            _, topic, encoding, schema, metadata = call
            w.register_channel(topic=topic, message_encoding=encoding, schema_id=schema, metadata=metadata)
        elif call[0] == "metadata":
            w.add_metadata(call[1], call[2])
        elif call[0] == "flush":
            w.flush()
        else:
            _, channel, log, datas, pubs = call
            if batch:
                w.add_messages(channel, log, datas, pubs)
            else:
                for data, pub in zip(datas, pubs):
                    w.add_message(channel, log, data, pub, 0)
    w.finish()


@pytest.mark.parametrize("compression", ["zstd", "lz4", ""])
@pytest.mark.parametrize("chunk_size", [1024, 64 * 1024])
def test_bulk_writer_writes_the_librarys_bytes(compression, chunk_size):
    calls = _script(seed=7)
    expected = _write_with_library(calls, compression, chunk_size)
    got = _write_in_bulk(calls, compression, chunk_size)
    assert got == expected
    # and an independent reader reads every message back, in order
    reader = make_reader(io.BytesIO(got))
    messages = [(c.topic, m.log_time, m.publish_time, m.data) for _s, c, m in reader.iter_messages(log_time_order=False)]
    written = [(f"/t{call[1] - 1}", call[2], pub, data) for call in calls if call[0] == "messages"
               for data, pub in zip(call[3], call[4])]
    assert messages == written


def test_an_empty_file_and_an_unknown_channel():
    out = io.BytesIO()
    w = BulkWriter(out)
    w.start("ros2", "x")
    with pytest.raises(ValueError, match="unknown channel"):
        w.add_messages(1, 0, [b"a"], [0])
    w.finish()
    library = io.BytesIO()
    lw = Writer(library)
    lw.start("ros2", "x")
    lw.finish()
    assert out.getvalue() == library.getvalue()
