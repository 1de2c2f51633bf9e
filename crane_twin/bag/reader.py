"""Read any rosbag2 MCAP bag: a bare ``.mcap`` file or a rosbag2 directory.

Works on bags from rosbag2, from the ``rosbags`` library, from Foxglove and
from :class:`crane_twin.bag.BagWriter`. A truncated or damaged file is read
as far as its records are whole; what was lost is said in
:attr:`BagReader.warnings`. A file that is not MCAP at all raises
:class:`crane_twin.errors.BagError` naming the file.
"""
from __future__ import annotations

import heapq
import os
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from crane_twin.errors import BagError
from crane_twin.safeyaml import load_yaml_file, load_yaml_text

from .mcapfile import LostSpan, McapFile, MessageIndexArrays, Unit, file_kind
from .writer import CRANE_TWIN_RECORD, ROSBAG2_RECORD, decode_crane_twin_metadata

#: Decompressed chunks kept in memory per reader [B]; chunks beyond are re-read.
CHUNK_CACHE_BYTES = 512 * 1024 * 1024


def _kind(path: Path) -> int | None:
    """``st_mode`` of ``path`` (following links), ``None`` if it does not exist."""
    try:
        return os.stat(path).st_mode
    except OSError:
        return None


def _regular_mcaps(paths: Iterable[Path], warnings: list[str]) -> list[Path]:
    """The regular files of ``paths``; a FIFO or device among them is skipped with a warning
    (opening one would block or never end)."""
    out = []
    for p in paths:
        mode = _kind(p)
        if mode is not None and not stat.S_ISREG(mode):
            warnings.append(f"{p} is {file_kind(mode)}, not a regular file; it was not read")
        else:
            out.append(p)
    return out


def _bag_files(path: Path, warnings: list[str]) -> tuple[list[Path], dict | None]:
    """The ``.mcap`` files of a bag and its ``metadata.yaml`` content (or None)."""
    mode = _kind(path)
    if mode is None:
        raise BagError(f"bag {str(path)!r} does not exist")
    if stat.S_ISREG(mode):
        return [path], None
    if not stat.S_ISDIR(mode):
        raise BagError(f"bag {str(path)!r} is {file_kind(mode)}, not a regular .mcap file or "
                       "a bag directory")
    info = None
    yaml_path = path / "metadata.yaml"
    yaml_mode = _kind(yaml_path)
    if yaml_mode is not None and not stat.S_ISREG(yaml_mode):
        warnings.append(f"{yaml_path} is {file_kind(yaml_mode)}, not a regular file; the "
                        ".mcap files of the directory are read instead")
    elif yaml_mode is not None:
        try:
            doc = load_yaml_file(yaml_path, error=BagError, what="bag metadata")
            info = doc["rosbag2_bagfile_information"]
            if not isinstance(info, dict):
                raise TypeError("rosbag2_bagfile_information is not a mapping")
        except (BagError, KeyError, TypeError) as err:
            warnings.append(f"{yaml_path} is unreadable ({err}); the .mcap files of the "
                            "directory are read instead")
            info = None
    if info is not None:
        storage = info.get("storage_identifier", "mcap")
        if storage != "mcap":
            raise BagError(f"bag {path} uses storage {storage!r}; only 'mcap' is supported "
                           "(convert it with `ros2 bag convert`)")
        if info.get("compression_mode"):
            raise BagError(f"bag {path} uses rosbag2 {info['compression_mode']!r} compression "
                           f"({info.get('compression_format')}); decompress it first with "
                           "`ros2 bag decompress`")
        files = []
        names = info.get("relative_file_paths") or []
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            warnings.append(f"{yaml_path}: relative_file_paths is not a list of file names; the "
                            ".mcap files of the directory are read instead")
            names = []
        for name in names:
            candidate = path / Path(name).name
            mode = _kind(candidate)
            if mode is not None and not stat.S_ISREG(mode):
                warnings.append(f"{path}: metadata.yaml lists {name}, which is "
                                f"{file_kind(mode)}, not a regular file; its messages are lost")
            elif mode is not None:
                files.append(candidate)
            else:
                warnings.append(f"{path}: metadata.yaml lists {name}, which is missing; its "
                                "messages are lost")
        if files:
            return files, info
    files = _regular_mcaps(sorted(path.glob("*.mcap")), warnings)
    if not files:
        raise BagError(f"bag directory {path} holds no .mcap file")
    return files, info


class BagReader:
    """An opened bag. Use :func:`open_bag` to make one.

    Attributes
    ----------
    path : Path
        What was opened.
    files : list of Path
        Its ``.mcap`` files, in order.
    warnings : list of str
        What was damaged or lost, one sentence each; empty for a sound bag.
    metadata : dict
        MCAP metadata records by name (``{"rosbag2": {...}, "crane_twin":
        {...}}``), each a ``{key: str}`` dict; the last record of a name wins.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.warnings: list[str] = []
        self.files, self._yaml_info = _bag_files(self.path, self.warnings)
        self._mcaps: list[McapFile] = []
        self._cache: dict[int, Any] = {}
        self._cache_bytes = 0
        self._crane_twin: dict[str, Any] | None = None
        try:
            for file in self.files:
                self._mcaps.append(McapFile(file, self.warnings))
        except BagError:
            self.close()
            raise
        self.metadata: dict[str, dict[str, str]] = {}
        for mf in self._mcaps:
            if mf.profile not in ("ros2", ""):
                self.warnings.append(f"{mf.path}: MCAP profile is {mf.profile!r}, not 'ros2'; "
                                     "topics are read as ROS 2 CDR anyway")
            for record in mf.metadata:
                self.metadata[record.name] = dict(record.metadata)
        # (file number, channel id) -> topic; topic -> type
        self._topic_of: dict[tuple[int, int], str] = {}
        self._types: dict[str, str] = {}
        self._channels: dict[str, list[tuple[int, Any]]] = {}
        for number, mf in enumerate(self._mcaps):
            for channel in mf.channels.values():
                schema = mf.schemas.get(channel.schema_id)
                type_name = schema.name if schema is not None else ""
                self._topic_of[(number, channel.id)] = channel.topic
                self._types.setdefault(channel.topic, type_name)
                self._channels.setdefault(channel.topic, []).append((number, channel))
        self._check_expected_counts()

    # -- what the bag holds ----------------------------------------------
    def topics(self) -> dict[str, str]:
        """``{topic: type name}`` of every channel, e.g. ``sensor_msgs/msg/Imu``."""
        return dict(self._types)

    def message_counts(self) -> dict[str, int]:
        """Messages readable per topic (damaged chunks excluded)."""
        counts = {topic: 0 for topic in self._types}
        for number, mf in enumerate(self._mcaps):
            for unit in mf.units:
                index = self._index(unit)
                if index is None:
                    continue
                ids, n = np.unique(index.channel, return_counts=True)
                for cid, count in zip(ids.tolist(), n.tolist()):
                    topic = self._topic_of.get((number, cid))
                    if topic is not None:
                        counts[topic] += count
        return counts

    def channel(self, topic: str):
        """The topic's MCAP channel record (of the first file that has it)."""
        self.require_topic(topic)
        return self._channels[topic][0][1]

    def schema(self, topic: str):
        """The MCAP schema record of the topic's type, or ``None`` if the file has none."""
        self.require_topic(topic)
        number, channel = self._channels[topic][0]
        return self._mcaps[number].schemas.get(channel.schema_id)

    def channel_metadata(self, topic: str) -> dict[str, str]:
        """The channel's metadata (``offered_qos_profiles``, ``topic_type_hash``, …)."""
        return dict(self.channel(topic).metadata)

    def schema_text(self, topic: str) -> str:
        """The message definition stored for a topic's type."""
        schema = self.schema(topic)
        return schema.data.decode("utf-8", errors="replace") if schema else ""

    @property
    def profile(self) -> str:
        """The first file's MCAP profile (``ros2`` for rosbag2 bags)."""
        return self._mcaps[0].profile if self._mcaps else ""

    @property
    def library(self) -> str:
        """The first file's writer library string."""
        return self._mcaps[0].library if self._mcaps else ""

    @property
    def lost_spans(self) -> list[LostSpan]:
        """What of the files could not be read: bytes and log times (grows as chunks are read)."""
        return [span for mf in self._mcaps for span in mf.lost]

    @property
    def complete(self) -> bool:
        """Whether every file ended with its footer (i.e. was closed by its writer)."""
        return all(mf.complete for mf in self._mcaps)

    @property
    def crane_twin(self) -> dict[str, Any] | None:
        """Our ``crane_twin`` record with JSON values decoded (``parameters`` → dict)."""
        record = self.metadata.get(CRANE_TWIN_RECORD)
        if record is None:
            return None
        if self._crane_twin is None:
            self._crane_twin = decode_crane_twin_metadata(record, self.warnings)
        return self._crane_twin

    @property
    def rosbag2_info(self) -> dict[str, Any] | None:
        """rosbag2's bag metadata: from ``metadata.yaml``, else the ``rosbag2`` record."""
        if self._yaml_info is not None:
            return self._yaml_info
        record = self.metadata.get(ROSBAG2_RECORD, {}).get("serialized_metadata")
        if not record:
            return None
        try:
            value = load_yaml_text(record, "the rosbag2 metadata record", error=BagError)
        except BagError:
            return None
        return value if isinstance(value, dict) else None

    # -- messages ----------------------------------------------------------
    def messages(self, topics: Iterable[str] | None = None
                 ) -> Iterator[tuple[str, str, bytes, int]]:
        """Messages in log-time order (file order among equal times).

        Parameters
        ----------
        topics : iterable of str, optional
            Only these topics (each must exist). Default: all.

        Yields
        ------
        (topic, type_name, data, log_time_ns)
            ``data`` is the CDR bytes with the encapsulation header.
        """
        for topic, type_name, data, log_ns, _pub, _seq in self.records(topics):
            yield topic, type_name, data, log_ns

    def records(self, topics: Iterable[str] | None = None
                ) -> Iterator[tuple[str, str, bytes, int, int, int]]:
        """Like :meth:`messages`, also yielding publish time [ns] and sequence."""
        wanted = None
        if topics is not None:
            wanted = set(topics)
            for topic in wanted:
                self.require_topic(topic)
        units = self._units(wanted)
        heap: list[tuple[int, int, int, int, Any]] = []
        next_unit = 0
        while next_unit < len(units) or heap:
            while next_unit < len(units) and (not heap or units[next_unit][0] <= heap[0][0]):
                order, (number, unit) = next_unit, units[next_unit][1]
                next_unit += 1
                index = self._index(unit)
                if index is None:
                    continue
                select = self._select(number, index, wanted)
                for k in np.flatnonzero(select).tolist():
                    # Ties in log time go by file order (file, offset, row), not by
                    # the units' start times: a later chunk may start earlier (a
                    # recorder that writes derived /tf with the joint states' times).
                    heapq.heappush(heap, (int(index.log_time[k]), number, unit.offset, k, order, unit))
            if not heap:
                break
            log_ns, number, _offset, k, _order, unit = heapq.heappop(heap)
            index = unit.index
            buffer = self._buffer(unit)
            start = int(index.data_offset[k])
            data = bytes(buffer[start:start + int(index.data_length[k])])
            topic = self._topic_of[(number, int(index.channel[k]))]
            yield (topic, self._types[topic], data, log_ns, int(index.publish_time[k]),
                   int(index.sequence[k]))

    def topic_arrays(self, topic: str
                     ) -> Iterator[tuple[np.ndarray, MessageIndexArrays, np.ndarray]]:
        """Per unit holding ``topic``, in file order: (buffer as uint8 array, index, selected rows).

        For vectorised decoding (:func:`crane_twin.bag.read_vectors`, which
        sorts by log time stably: file order among equal times, as
        :meth:`messages`; the units' start-time order would put a later chunk
        that starts earlier first).
        """
        self.require_topic(topic)
        units = sorted(self._units({topic}), key=lambda item: (item[1][0], item[1][1].offset))
        for _start, (number, unit) in units:
            index = self._index(unit)
            if index is None:
                continue
            rows = np.flatnonzero(self._select(number, index, {topic}))
            if rows.size:
                yield np.frombuffer(self._buffer(unit), dtype=np.uint8), index, rows

    def require_topic(self, topic: str) -> None:
        """Raise :class:`BagError` listing the bag's topics (with types) if ``topic`` is absent."""
        if topic not in self._types:
            listing = ", ".join(f"{t} ({ty})" for t, ty in sorted(self._types.items()))
            raise BagError(f"topic {topic!r} is not in bag {self.path}; it has: "
                           f"{listing or '(no topics)'}")

    # -- internals -------------------------------------------------------

    def _units(self, wanted: set[str] | None) -> list[tuple[int, tuple[int, Unit]]]:
        out = []
        for number, mf in enumerate(self._mcaps):
            ids = None
            if wanted is not None:
                ids = {cid for (n, cid), t in self._topic_of.items() if n == number and t in wanted}
            for unit in mf.units:
                if ids is not None and unit.message_indexes and unit.index is None \
                        and not ids & unit.message_indexes.keys():
                    continue  # the chunk's message indexes say it has none of these
                out.append((unit.start_time, (number, unit)))
        out.sort(key=lambda item: (item[0], item[1][0], item[1][1].offset))
        return out

    def _select(self, number: int, index: MessageIndexArrays, wanted: set[str] | None
                ) -> np.ndarray:
        ids = [cid for (n, cid), t in self._topic_of.items()
               if n == number and (wanted is None or t in wanted)]
        if len(ids) == 1:  # the common case (one topic), without isin's set-up cost
            return index.channel == ids[0]
        return np.isin(index.channel, np.array(ids, dtype=np.uint16))

    def _buffer(self, unit: Unit):
        if unit.top_level:
            return unit.file.unit_buffer(unit)
        key = id(unit)
        data = self._cache.get(key)
        if data is None:
            data = unit.file.unit_buffer(unit)
            if data is None:
                return None
            if self._cache_bytes + len(data) <= CHUNK_CACHE_BYTES:
                self._cache[key] = data
                self._cache_bytes += len(data)
        return data

    def _index(self, unit: Unit) -> MessageIndexArrays | None:
        if unit.index is None and not unit.bad:
            buffer = self._buffer(unit)
            if buffer is None:
                return None
            unit.file.unit_index(unit, buffer)
        return unit.index

    def _check_expected_counts(self) -> None:
        """Compare with the counts rosbag2 recorded, to say which messages are lost."""
        if self.complete and not self.warnings:
            return  # a sound bag: rosbag2's YAML (the bag's text) is not even parsed
        info = self.rosbag2_info
        if not info:
            return
        try:
            expected = {t["topic_metadata"]["name"]: int(t["message_count"])
                        for t in info.get("topics_with_message_count") or []}
        except (KeyError, TypeError, ValueError):
            return
        counts = self.message_counts()
        lost = {t: n - counts.get(t, 0) for t, n in expected.items() if n > counts.get(t, 0)}
        if lost:
            self.warnings.append(
                "messages lost against the bag's recorded counts: "
                + ", ".join(f"{t}: {n} of {expected[t]}" for t, n in sorted(lost.items()))
            )

    def close(self) -> None:
        """Release the files' memory maps."""
        self._cache.clear()
        for mf in self._mcaps:
            mf.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_bag(path: str | os.PathLike) -> BagReader:
    """Open a bare ``.mcap`` file or a rosbag2 bag directory for reading.

    Raises
    ------
    BagError
        If the path is missing, holds no MCAP file, or a file is not MCAP.
    """
    return BagReader(path)
