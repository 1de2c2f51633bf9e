"""Write one MCAP file laid out as rosbag2 (Jazzy, mcap storage plugin) writes it.

Profile ``ros2``; one ``ros2msg`` schema per type holding the full
definition with nested types; ``cdr`` channels with ``offered_qos_profiles``
and ``topic_type_hash`` metadata; zstd-compressed chunks with message
indexes; a summary with repeated schemas and channels, statistics, chunk and
metadata indexes; the ``rosbag2`` metadata record; and ``metadata.yaml``
beside the file so that the directory is a rosbag2 bag.

Crash safety: every finished chunk goes straight to the operating system
(no user-space buffer), and a chunk is finished when it reaches
``chunk_size`` bytes or when ``flush_interval_s`` of wall time has passed
since the last flush. If the process is killed, everything up to the last
finished chunk is on disk and :func:`crane_twin.bag.open_bag` /
:func:`crane_twin.bag.recover_bag` get it back. Our own metadata record
(``crane_twin``) is written first, so it survives a kill too.
"""
from __future__ import annotations

import json
import math
import os
import threading
import time
from collections.abc import Mapping
from numbers import Integral, Real
from pathlib import Path
from typing import Any

from crane_twin.errors import BagError

from .mcapwrite import BulkWriter
from .msgdefs import message_definition, normalize_type_name, type_hash
from .rosbag2_meta import (
    TopicSummary,
    bag_metadata,
    dump_metadata_yaml,
    dump_serialized_metadata,
    qos_profiles_yaml,
)

#: Name of our own metadata record.
CRANE_TWIN_RECORD = "crane_twin"
#: Name of rosbag2's metadata record.
ROSBAG2_RECORD = "rosbag2"

#: Chunk compression option -> the name a Chunk record stores.
_COMPRESSION = {"zstd": "zstd", "lz4": "lz4", "none": ""}


class _DirectFile:
    """A write-only file whose every ``write`` reaches the OS at once.

    The mcap writer buffers records itself and writes a whole chunk (plus its
    message indexes) per call, so skipping Python's buffer costs nothing and
    means a killed process leaves every finished chunk in the file.
    """

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
            self._pos += written
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing is buffered here; the OS has it (no fsync: a killed process
        loses nothing the kernel holds, only a power cut would)."""

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


#: Key of our record listing (comma-separated) the keys whose values are JSON.
JSON_KEYS = "json_keys"


def crane_twin_metadata(metadata: Mapping[str, Any] | None) -> dict[str, str]:
    """Our metadata record's key/values: strings kept, anything else as JSON.

    ``package_version`` defaults to the installed crane_twin version; the
    reserved key ``json_keys`` lists the keys stored as JSON, so that a
    reader never mistakes a string that looks like JSON for JSON.
    """
    from crane_twin import __version__

    out = {"package_version": __version__}
    as_json = []
    for key, value in (metadata or {}).items():
        key = str(key)
        if key == JSON_KEYS or "," in key:
            raise BagError(f"metadata key {key!r} is reserved or contains a comma")
        if isinstance(value, str):
            out[key] = value
        else:
            try:
                out[key] = json.dumps(value, sort_keys=True, allow_nan=False)
            except (TypeError, ValueError) as err:
                raise BagError(f"metadata value of {key!r} is not JSON-able: {err}") from None
            as_json.append(key)
    out[JSON_KEYS] = ",".join(as_json)
    return out


#: Longest JSON value of our record decoded [characters]; ours are a few kB
#: (the run's parameter files), so a longer one is not ours and is left out.
MAX_JSON_CHARS = 4 * 1024 * 1024


def decode_crane_twin_metadata(record: Mapping[str, str],
                               warnings: list[str] | None = None) -> dict[str, Any]:
    """Inverse of :func:`crane_twin_metadata` (without the ``json_keys`` key).

    A JSON value longer than :data:`MAX_JSON_CHARS` or nested too deeply
    for the parser (a hostile or damaged record) is left out, with a
    sentence in ``warnings``; text that is not JSON is kept as the string.
    """
    json_keys = set(filter(None, record.get(JSON_KEYS, "").split(",")))
    out: dict[str, Any] = {}
    for key, value in record.items():
        if key == JSON_KEYS:
            continue
        if key not in json_keys:
            out[key] = value
            continue
        problem = None
        if len(value) > MAX_JSON_CHARS:
            problem = f"is {len(value)} characters long (at most {MAX_JSON_CHARS} are read)"
        else:
            try:
                out[key] = json.loads(value)
            except RecursionError:
                problem = "is nested too deeply to parse"
            except ValueError:
                out[key] = value
        if problem and warnings is not None:
            warnings.append(f"the bag's crane_twin metadata value {key!r} {problem}; it was "
                            "ignored")
    return out


def rosbag2_custom_data(record: Mapping[str, str] | None) -> dict[str, str] | None:
    """What of our record goes into rosbag2's ``custom_data`` (shown by ``ros2 bag info``)."""
    if not record:
        return None
    return {f"crane_twin.{k}": v for k, v in record.items() if k in ("case", "package_version")}


def _time_ns(value: Any, what: str, topic: str) -> int:
    """An MCAP time stamp: a non-negative integer number of nanoseconds."""
    if type(value) is int and 0 <= value < 2**64:
        return value  # the common case, without the cost of the Integral ABC check
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise BagError(f"{what} on {topic!r} must be an integer number of ns, got {value!r}")
    if value < 0 or value >= 2**64:
        raise BagError(f"{what} {value} ns on {topic!r} is {'negative' if value < 0 else 'too large'}; "
                       "MCAP times are unsigned 64-bit nanoseconds (0 .. 2^64 - 1)")
    return int(value)


class McapSink:
    """The rosbag2-shaped MCAP writer underneath :class:`BagWriter` and recovery.

    Takes schema text as given, so recovery can copy a foreign file's
    schemas and channel metadata unchanged.
    """

    def __init__(self, path: str | os.PathLike, *, compression: str = "zstd",
                 chunk_size: int = 768 * 1024, write_metadata_yaml: bool = True):
        if compression not in _COMPRESSION:
            raise BagError(
                f"unknown chunk compression {compression!r}; allowed: {', '.join(_COMPRESSION)}"
            )
        self.path = Path(path)
        if self.path.suffix != ".mcap":
            raise BagError(f"bag file name {str(self.path)!r} must end in .mcap")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = _DirectFile(self.path)
        except OSError as err:
            raise BagError(f"cannot create bag file {self.path}: {err.strerror or err}") from None
        # The file mcap's Writer writes with every index, repeated schemas and channels,
        # statistics and summary offsets, a batch of messages per call (crane_twin.bag.mcapwrite).
        self._writer = BulkWriter(self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        from crane_twin import __version__

        # rosbag2 writes library "libmcap <version>"; ours says who wrote it.
        self._writer.start(profile="ros2", library=f"crane_twin {__version__} (mcap-python)")
        self._write_yaml = write_metadata_yaml
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[str, TopicSummary] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.closed = False

    def add_schema(self, type_name: str, encoding: str, data: bytes) -> int:
        """Register the schema of ``type_name`` once; returns its id (the same for a repeat)."""
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(type_name, encoding, data)
        return self._schemas[type_name]

    def add_channel(self, topic: str, type_name: str, schema_id: int,
                    metadata: Mapping[str, str], encoding: str = "cdr") -> None:
        """Register a channel; ``metadata`` is stored as given (QoS YAML, type hash)."""
        if topic in self._channels:
            raise BagError(f"topic {topic!r} was already added to {self.path}")
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding=encoding, schema_id=schema_id, metadata=dict(metadata)
        )
        self._topics[topic] = TopicSummary(
            name=topic, type=type_name, qos_yaml=metadata.get("offered_qos_profiles", ""),
            type_hash=metadata.get("topic_type_hash", ""), message_count=0,
        )

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int,
              sequence: int = 0) -> None:
        """Append one message; times [ns] as for :meth:`BagWriter.write`."""
        channel = self._channels.get(topic)
        if channel is None:
            raise BagError(
                f"topic {topic!r} was not added to {self.path}; added topics: "
                f"{', '.join(sorted(self._channels)) or '(none)'}"
            )
        log_time_ns = _time_ns(log_time_ns, "log time", topic)
        publish_time_ns = _time_ns(publish_time_ns, "publish time", topic)
        try:
            # bytes(5) would be five zero bytes: only a buffer is a message.
            payload = data if type(data) is bytes else bytes(memoryview(data))
        except TypeError:
            raise BagError(f"message data on {topic!r} must be bytes (the serialized CDR "
                           f"message), got {type(data).__name__}") from None
        self._writer.add_message(channel, log_time_ns, payload, publish_time_ns, sequence)
        self._topics[topic].message_count += 1
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)

    def write_many(self, topic: str, messages, log_time_ns: int, publish_times_ns) -> None:
        """Append messages of one topic that share a log time [ns]; as :meth:`write` each, checked once."""
        channel = self._channels.get(topic)
        if channel is None:
            self.write(topic, b"", 0, 0)  # the error naming the added topics
        log_time_ns = _time_ns(log_time_ns, "log time", topic)
        messages, publish_times_ns = list(messages), list(publish_times_ns)
        if len(messages) == len(publish_times_ns) and all(type(d) is bytes for d in messages) and all(
                type(t) is int and 0 <= t < 2**64 for t in publish_times_ns):
            self._writer.add_messages(channel, log_time_ns, messages, publish_times_ns)
            self._topics[topic].message_count += len(messages)
        else:  # the uncommon case: converted or refused one by one, as write does
            for data, publish_time_ns in zip(messages, publish_times_ns):
                self.write(topic, data, log_time_ns, publish_time_ns)
        if messages:
            self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
            self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write an MCAP metadata record now (outside any chunk, so a kill keeps it)."""
        self._writer.add_metadata(name, dict(data))

    def flush(self) -> None:
        """Finish the chunk in progress and hand it to the OS."""
        self._writer.flush()

    def close(self, custom_data: Mapping[str, str] | None = None) -> None:
        """Write the ``rosbag2`` record, the summary and ``metadata.yaml``; idempotent."""
        if self.closed:
            return
        info = bag_metadata(
            self.path.name, self._topics.values(), self.start_ns or 0, self.end_ns or 0,
            custom_data=custom_data,
        )
        self._writer.add_metadata(ROSBAG2_RECORD,
                                  {"serialized_metadata": dump_serialized_metadata(info)})
        self._writer.finish()
        self._file.close()
        self.closed = True
        if self._write_yaml:
            (self.path.parent / "metadata.yaml").write_text(dump_metadata_yaml(info),
                                                            encoding="utf-8")


class BagWriter:
    """Record serialized ROS 2 messages into one MCAP file, the way rosbag2 does.

    Parameters
    ----------
    path : path-like
        The ``.mcap`` file to write (its directory is created). With
        ``write_metadata_yaml`` the directory also gets rosbag2's
        ``metadata.yaml`` on :meth:`close`, which makes it a rosbag2 bag
        directory that ``ros2 bag`` and the ``rosbags`` library open.
    metadata : mapping, optional
        Our run's metadata: e.g. ``case`` (str), ``parameters`` (the full
        parameter set, JSON-able), anything else JSON-able. Written at once
        as the MCAP metadata record ``crane_twin`` (non-string values as
        JSON) with ``package_version`` added.
    compression : {"zstd", "lz4", "none"}
        Chunk compression (rosbag2's ``zstd_fast`` preset uses zstd too).
    chunk_size : int
        Uncompressed bytes after which a chunk is finished [B].
    flush_interval_s : float
        Wall time after which a chunk in progress is finished on the next
        :meth:`write` [s]; bounds what a kill can lose.
    write_metadata_yaml : bool
        Write ``metadata.yaml`` beside the file on :meth:`close`.

    Notes
    -----
    Thread-safe: ``write`` may be called from several executor threads.
    Do not call :meth:`close` from inside a signal handler; set a flag there
    and close from the main loop (the handler could interrupt a write).
    """

    def __init__(self, path: str | os.PathLike, metadata: Mapping[str, Any] | None = None, *,
                 compression: str = "zstd", chunk_size: int = 768 * 1024,
                 flush_interval_s: float = 1.0, write_metadata_yaml: bool = True):
        if not (isinstance(flush_interval_s, Real) and math.isfinite(flush_interval_s)
                and flush_interval_s > 0):
            # NaN would compare False with every interval: chunks never flushed early.
            raise BagError(f"flush_interval_s = {flush_interval_s!r} must be a finite number > 0 s")
        if not isinstance(chunk_size, Integral) or chunk_size < 1024:
            raise BagError(f"chunk_size = {chunk_size!r} must be an integer of at least 1024 B")
        self._lock = threading.Lock()
        self._sink = McapSink(path, compression=compression, chunk_size=chunk_size,
                              write_metadata_yaml=write_metadata_yaml)
        self.path = self._sink.path
        self._record = crane_twin_metadata(metadata)
        self._sink.add_metadata(CRANE_TWIN_RECORD, self._record)
        self._flush_interval = float(flush_interval_s)
        self._last_flush = time.monotonic()

    def add_topic(self, topic: str, type_name: str, qos_yaml: str | None = None) -> None:
        """Declare a topic before writing to it.

        Parameters
        ----------
        topic : str
            Topic name, e.g. ``/crane/seat/imu``.
        type_name : str
            ``pkg/msg/Type``; its definition is read from the installed
            ``.msg`` files (:func:`crane_twin.bag.msgdefs.message_definition`).
        qos_yaml : str, optional
            ``offered_qos_profiles`` of the publishers
            (:func:`crane_twin.bag.qos_profiles_yaml`); default: one default
            reliable profile.

        Raises
        ------
        BagError
            If the type's definition cannot be found, or the topic exists.
        """
        full = normalize_type_name(type_name)
        definition = message_definition(full).encode("utf-8")
        with self._lock:
            self._check_open()
            schema_id = self._sink.add_schema(full, "ros2msg", definition)
            self._sink.add_channel(topic, full, schema_id, {
                "offered_qos_profiles": qos_yaml if qos_yaml is not None else qos_profiles_yaml(),
                "topic_type_hash": type_hash(full),
            })

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message.

        Parameters
        ----------
        topic : str
            A topic given to :meth:`add_topic`.
        data : bytes
            The CDR bytes, encapsulation header included, as rclpy's raw
            subscription delivers them.
        log_time_ns : int
            Receive time [ns] (rosbag2's ``recv_timestamp``).
        publish_time_ns : int, optional
            Send time [ns]; defaults to ``log_time_ns``.
        """
        with self._lock:
            self._check_open()
            self._sink.write(topic, data, log_time_ns,
                             log_time_ns if publish_time_ns is None else publish_time_ns)
            now = time.monotonic()
            if now - self._last_flush >= self._flush_interval:
                self._sink.flush()
                self._last_flush = now

    def write_many(self, topic: str, messages, log_time_ns: int, publish_times_ns) -> None:
        """Append several serialized messages of ``topic`` with one log time [ns] (one lock, one check).

        ``publish_times_ns``: one send time [ns] per message. What a
        recorder took from one subscription in one pass.
        """
        with self._lock:
            self._check_open()
            self._sink.write_many(topic, messages, log_time_ns, publish_times_ns)
            now = time.monotonic()
            if now - self._last_flush >= self._flush_interval:
                self._sink.flush()
                self._last_flush = now

    def flush(self) -> None:
        """Finish the chunk in progress now (e.g. from a timer)."""
        with self._lock:
            if not self._sink.closed:
                self._sink.flush()
                self._last_flush = time.monotonic()

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far per topic."""
        with self._lock:
            return {t: s.message_count for t, s in self._sink._topics.items()}

    def close(self) -> None:
        """Write the summary, the rosbag2 record and ``metadata.yaml``; idempotent."""
        with self._lock:
            if self._sink.closed:
                return
            self._sink.close(custom_data=rosbag2_custom_data(self._record))

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._sink.closed

    def _check_open(self) -> None:
        if self._sink.closed:
            raise BagError(f"bag {self.path} is closed")

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
