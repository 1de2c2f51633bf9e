"""One MCAP file, scanned record by record so that a damaged file still reads.

The mcap library's readers either need the summary (seeking reader) or
stop with an exception at the first truncated record (stream reader), and
both build one Python object per message. For recovery and for vectorised
decoding this module walks the record framing itself (opcode, length) over
a memory map, parses the records with the mcap library's record classes
where a Python object is wanted (schemas, channels, metadata, statistics),
and keeps messages as index arrays (log time, offset, length) into the
decompressed chunk.
"""
from __future__ import annotations

import bisect
import mmap
import os
import stat
import struct
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, Metadata, Schema, Statistics

from crane_twin.errors import BagError

MAGIC = b"\x89MCAP0\r\n"
_U64 = struct.Struct("<Q")
_MSG_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc
_FOOTER = struct.Struct("<QQI")  # summary start, summary offset start, summary crc
_OPCODE_NAMES = {int(op): op.name.lower() for op in Opcode}
#: Opcodes of the MCAP spec (0x01..0x10) and the private range (0x80..0xff);
#: 0x00 and 0x11..0x7f are reserved and never written, so a record with one
#: is garbage read through a damaged length.
_KNOWN_OPCODES = set(_OPCODE_NAMES) | set(range(0x80, 0x100))
_CHUNK_OPCODES = frozenset((Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE))
#: Largest decompressed chunk accepted [B]. rosbag2 and the mcap writers make
#: chunks of about 1 MiB; a chunk declaring more is refused as damaged, so a
#: corrupt size or a compression bomb cannot exhaust memory.
MAX_CHUNK_BYTES = 256 * 1024 * 1024


def _read(record_type, body) -> object:
    return record_type.read(ReadDataStream(BytesIO(bytes(body))))


@dataclass(frozen=True)
class LostSpan:
    """Bytes of a file that could not be read, and the log times they held.

    ``start_ns`` / ``end_ns`` are the log times [ns] of the messages lost
    (from the chunk index, or the damaged chunk's own header); ``None`` where
    the file does not say (a truncated file without summary: ``end_ns`` is
    then unknown, ``start_ns`` the last time read).
    """

    file: Path
    start_byte: int
    end_byte: int
    start_ns: int | None
    end_ns: int | None
    what: str

    def describe(self) -> str:
        """``bytes A..B (N bytes), log time S..E ns`` for a warning."""
        if self.start_ns is None and self.end_ns is None:
            times = "no indexed messages"
        elif self.end_ns is None:
            times = f"log times after {self.start_ns} ns (the file does not say how far)"
        else:
            times = f"log time {self.start_ns}..{self.end_ns} ns"
        return (f"bytes {self.start_byte}..{self.end_byte} "
                f"({self.end_byte - self.start_byte} bytes), {times}")


class _Damaged(ValueError):
    """A chunk that cannot be used; the message says why."""


@dataclass
class MessageIndexArrays:
    """Messages of one unit (chunk, or run of top-level messages)."""

    channel: np.ndarray  # (n,) uint16
    log_time: np.ndarray  # (n,) uint64
    publish_time: np.ndarray  # (n,) uint64
    sequence: np.ndarray  # (n,) uint32
    data_offset: np.ndarray  # (n,) int64, into the unit's buffer
    data_length: np.ndarray  # (n,) int64


@dataclass
class Unit:
    """A chunk record (or top-level messages) of a file, not yet decompressed."""

    file: McapFile
    offset: int  # of the record's opcode byte in the file
    start_time: int
    end_time: int
    compression: str = ""
    data_start: int = 0
    data_length: int = 0
    uncompressed_size: int = 0
    crc: int = 0
    top_level: bool = False
    # channel id -> (offset, count) of its MessageIndex entries in the file
    message_indexes: dict[int, tuple[int, int]] = field(default_factory=dict)
    index: MessageIndexArrays | None = None
    bad: bool = False
    # channel ids the summary's chunk index lists for this chunk (None: no summary)
    indexed_channels: frozenset | None = None


class McapFile:
    """Scan one MCAP file: schemas, channels, metadata, chunks, damage.

    Parameters
    ----------
    path : Path
        The file.
    warnings : list of str
        Warnings about damage are appended here.

    Raises
    ------
    BagError
        The file cannot be opened, is not a regular file (a FIFO, device or
        socket would block or never end), is empty, or does not start with
        the MCAP magic.
    """

    def __init__(self, path: Path, warnings: list[str]):
        self.path = Path(path)
        self.warnings = warnings
        self.lost: list[LostSpan] = []
        self._mm = None
        try:
            # O_NONBLOCK: opening a FIFO for reading blocks until a writer comes;
            # fstat then refuses anything that is not a regular file.
            fd = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
        except OSError as err:
            raise BagError(f"cannot open bag file {self.path}: {err.strerror or err}") from None
        try:
            info = os.fstat(fd)
            if not stat.S_ISREG(info.st_mode):
                raise BagError(f"{self.path} is {file_kind(info.st_mode)}, not a regular file; "
                               "a bag file must be a regular .mcap file")
            size = info.st_size
            if size == 0:
                raise BagError(f"{self.path} is empty, not an MCAP file")
            self._mm = mmap.mmap(fd, 0, access=mmap.ACCESS_READ)
        except OSError as err:
            raise BagError(f"cannot open bag file {self.path}: {err.strerror or err}") from None
        finally:
            os.close(fd)
        self.size = size
        if self._mm[:8] != MAGIC:
            self.close()
            raise BagError(f"{self.path} is not an MCAP file (it does not start with the MCAP "
                           "magic bytes)")
        self.profile = ""
        self.library = ""
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.metadata: list[Metadata] = []
        self.statistics: Statistics | None = None
        self.units: list[Unit] = []
        self.complete = False  # footer and closing magic present
        self.truncated_at: int | None = None
        self.summary_start: int | None = None
        self._data_end: int | None = None  # offset of the DataEnd record, once read
        self._ci_at: dict[int, ChunkIndex] = {}
        self._summary_damage: str | None = None
        self._chunk_index = self._read_summary()
        self._chunk_offsets = [ci.chunk_start_offset for ci in self._chunk_index or ()]
        self._ci_at = {ci.chunk_start_offset: ci for ci in self._chunk_index or ()}
        before = len(self.warnings)  # the list may hold other files' warnings
        self._scan()
        if self._summary_damage and len(self.warnings) == before:
            self.warnings.append(self._summary_damage)
        for unit in self.units:
            # Channels may be defined only inside chunks (a damaged file has no
            # summary, and a sound one need not repeat them), and message
            # indexes may be missing or damaged: then walk the chunk's records now.
            if unit.top_level or unit.index is not None:
                continue
            if not self.complete or not unit.message_indexes \
                    or not unit.message_indexes.keys() <= self.channels.keys() \
                    or unit.indexed_channels is not None \
                    and unit.message_indexes.keys() != unit.indexed_channels:
                buffer = self.unit_buffer(unit)
                if buffer is not None:
                    unit.index = self._walk(unit, buffer)
                    if unit.index.log_time.size:
                        # A damaged header's start time would put the chunk's
                        # messages out of order in the merge: take the true one.
                        unit.start_time = min(unit.start_time, int(unit.index.log_time.min()))

    # -- scanning --------------------------------------------------------
    def _records(self, pos: int, stop: int):
        """(pos, opcode, body, end) of each record from ``pos``; stops before ``stop``.

        Raises ``_Damaged`` (with the position in ``.pos``) for a record whose
        length runs past ``stop`` or whose opcode is reserved.
        """
        mm = self._mm
        while pos + 9 <= stop:
            opcode = mm[pos]
            (length,) = _U64.unpack_from(mm, pos + 1)
            ci = self._ci_at.get(pos) if opcode == Opcode.CHUNK else None
            if ci is not None and ci.chunk_length - 9 != length:
                # One damaged length must not cost the rest of the file: the
                # chunk index (checked against the file) knows the real one.
                self.warnings.append(
                    f"{self.path}: the chunk at byte {pos} has a damaged record length "
                    f"({length} bytes; its chunk index says {ci.chunk_length - 9}); it was read "
                    "with the index's length")
                length = ci.chunk_length - 9
            end = pos + 9 + length
            if opcode not in _KNOWN_OPCODES:
                err = _Damaged(f"a record with the reserved opcode 0x{opcode:02x}")
            elif end > stop:
                err = _Damaged(f"an incomplete {_OPCODE_NAMES.get(opcode, 'unknown')} record "
                               f"of {length} bytes")
            else:
                yield pos, opcode, pos + 9, end
                pos = end
                continue
            err.pos = pos
            raise err

    def _read_summary(self) -> list[ChunkIndex] | None:
        """The chunk indexes of an intact summary (sorted by offset), else ``None``.

        Each is checked against the file: it must point at a chunk record
        inside the data section.
        """
        mm, size = self._mm, self.size
        foot = size - 8 - 9 - _FOOTER.size
        if foot < 8 or mm[size - 8:size] != MAGIC or mm[foot] != Opcode.FOOTER \
                or _U64.unpack_from(mm, foot + 1)[0] != _FOOTER.size:
            return None
        summary_start, _offsets, crc = _FOOTER.unpack_from(mm, foot + 9)
        if summary_start == 0:
            return None  # a file without a summary: the footer says so

        def damaged(why):
            # Other readers (the mcap library's, rosbag2's) seek to the summary and fail:
            # the file is not finished, whatever reading it through finds. Said after the
            # scan unless the scan's own warning names the damage already.
            self._summary_damage = (f"{self.path}: the footer's summary (at byte {summary_start}) {why}; "
                                    "the messages were found by reading the file through")

        if not 8 <= summary_start <= foot:
            return damaged(f"lies outside the file's {size} bytes")
        if crc and zlib.crc32(memoryview(mm)[summary_start:foot + 9 + 16]) != crc:
            return damaged("does not match its CRC")
        indexes = []
        try:
            for _pos, opcode, body, end in self._records(summary_start, foot):
                if opcode == Opcode.CHUNK_INDEX:
                    indexes.append(_read(ChunkIndex, memoryview(mm)[body:end]))
        except (_Damaged, struct.error, UnicodeDecodeError, ValueError, McapError) as err:
            return damaged(f"cannot be read ({err})")
        good = []
        for ci in indexes:
            off, length = ci.chunk_start_offset, ci.chunk_length
            if 8 <= off and length >= 9 + _CHUNK_HEAD.size and off + length <= summary_start \
                    and mm[off] == Opcode.CHUNK:
                good.append(ci)
        self.summary_start = summary_start
        return sorted(good, key=lambda ci: ci.chunk_start_offset)

    def _scan(self) -> None:
        mm, size = self._mm, self.size
        pos = 8
        top: list[tuple[int, int, int, int, int, int]] = []
        last_chunk: Unit | None = None
        offsets = self._chunk_offsets
        by_offset = self._ci_at
        while True:
            after = pos  # where the next record starts
            try:
                for pos, opcode, body, end in self._records(pos, size):  # noqa: B020  (pos: the record read last)
                    k = bisect.bisect_right(offsets, pos)
                    if k < len(offsets) and offsets[k] < end:
                        # With an intact summary no record spans a chunk's
                        # start: this record's length is damaged.
                        err = _Damaged(f"a {_OPCODE_NAMES.get(opcode, 'unknown')} record whose "
                                       f"length ({end - body} bytes) runs over the chunk at "
                                       f"byte {offsets[k]}")
                        err.pos = pos
                        raise err
                    if opcode == Opcode.FOOTER:
                        if mm[end:end + 8] == MAGIC:
                            self.complete = True
                        else:
                            self._truncated(end, "no closing magic after the footer")
                        return self._top_level(top)
                    last_chunk = self._record(pos, opcode, body, end, top, last_chunk, by_offset)
                    after = end
                # Fewer than 9 bytes left: no room for a footer.
                self._truncated(after, "no footer")
                break
            except (_Damaged, struct.error, UnicodeDecodeError, ValueError, McapError) as err:
                where = getattr(err, "pos", pos)
                what = (str(err) if isinstance(err, _Damaged) else
                        f"a corrupt {_OPCODE_NAMES.get(mm[where], 'unknown')} record "
                        f"({type(err).__name__}: {err})")
                resume = self._resync(where, what)
                if resume is None:
                    break
                pos, last_chunk = resume, None
        self._top_level(top)

    def _top_level(self, top: list) -> None:
        """The messages outside chunks, as one unit."""
        if top:
            arr = np.array(top, dtype=np.int64).reshape(-1, 6)
            unit = Unit(self, offset=int(arr[0, 4]), start_time=int(arr[:, 2].min()),
                        end_time=int(arr[:, 2].max()), top_level=True)
            unit.index = MessageIndexArrays(
                channel=arr[:, 0].astype(np.uint16), sequence=arr[:, 1].astype(np.uint32),
                log_time=arr[:, 2].astype(np.uint64), publish_time=arr[:, 3].astype(np.uint64),
                data_offset=arr[:, 4], data_length=arr[:, 5],
            )
            self.units.append(unit)

    def _record(self, pos, opcode, body, end, top, last_chunk, by_offset):
        """Take one whole record; returns the chunk its message indexes belong to."""
        mm = self._mm
        length = end - body
        view = memoryview(mm)[body:end]
        if opcode == Opcode.HEADER:
            stream = ReadDataStream(BytesIO(bytes(view)))
            self.profile = stream.read_prefixed_string()
            self.library = stream.read_prefixed_string()
        elif opcode == Opcode.SCHEMA:
            schema = _read(Schema, view)
            self.schemas[schema.id] = schema
        elif opcode == Opcode.CHANNEL:
            channel = _read(Channel, view)
            self.channels[channel.id] = channel
        elif opcode == Opcode.MESSAGE:
            if length < _MSG_HEAD.size:
                raise ValueError(f"message record of {length} bytes is shorter than "
                                 f"its {_MSG_HEAD.size}-byte header")
            channel, seq, log, pub = _MSG_HEAD.unpack_from(mm, body)
            top.append((channel, seq, log, pub, body + 22, length - 22))
        elif opcode == Opcode.CHUNK:
            unit = self._chunk(pos, body, end)
            ci = by_offset.get(pos)
            if ci is not None:
                unit.indexed_channels = frozenset(ci.message_index_offsets)
                # The CRC covers the chunk's data, not its header: the reader's
                # merge in log-time order needs true start times, and the
                # summary's agree with the chunk index it was checked with.
                unit.start_time, unit.end_time = ci.message_start_time, ci.message_end_time
            self.units.append(unit)
            return unit
        elif opcode == Opcode.MESSAGE_INDEX:
            if length < 6:
                raise ValueError(f"message index record of {length} bytes is shorter than "
                                 "its 6-byte header")
            channel_id = struct.unpack_from("<H", mm, body)[0]
            (nbytes,) = struct.unpack_from("<I", mm, body + 2)
            if last_chunk is not None and 6 + nbytes <= length:
                last_chunk.message_indexes[channel_id] = (body + 6, nbytes // 16)
            return last_chunk
        elif opcode == Opcode.METADATA:
            self.metadata.append(_read(Metadata, view))
        elif opcode == Opcode.STATISTICS:
            self.statistics = _read(Statistics, view)
        elif opcode == Opcode.DATA_END:
            self._data_end = pos
            return None
        return last_chunk

    def _resync(self, pos: int, what: str) -> int | None:
        """After damage at ``pos``: where to go on reading, with a warning naming the loss.

        With an intact summary, reading resumes at the next indexed chunk
        (or the summary) and only the records between are lost; without
        one, at the next record with a chunk's signature, else the rest of
        the file is lost.  Damage past the data section loses no message.
        """
        if self._data_end is not None and pos > self._data_end \
                or self._chunk_index is not None and pos >= self.summary_start:
            # Past the data section: only the summary (an index of what was read) is lost.
            self.warnings.append(f"{self.path}: damaged or truncated at byte {pos} of {self.size}, in "
                                 f"the summary section ({what}); every chunk before it was read, "
                                 "no message is lost")
            return None
        if self._chunk_index is None:
            resume = self._find_chunk(pos + 1)
            if resume is None:
                self._truncated(pos, what)
                return None
            last = max((u.end_time for u in self.units if not u.top_level), default=None)
            next_start = _CHUNK_HEAD.unpack_from(self._mm, resume + 9)[0]
            span = LostSpan(self.path, pos, resume, last, next_start, what)
            self.lost.append(span)
            self.warnings.append(
                f"{self.path}: damaged record at byte {pos} of {self.size} ({what}); the file has no "
                f"valid summary, so reading resumed at byte {resume}, the next record with a chunk's "
                f"signature: lost {span.describe()}")
            return resume
        k = bisect.bisect_right(self._chunk_offsets, pos)
        resume = self._chunk_offsets[k] if k < len(self._chunk_offsets) else self.summary_start
        lost = [ci for ci in self._chunk_index if pos <= ci.chunk_start_offset < resume]
        span = LostSpan(self.path, pos, resume,
                        min((ci.message_start_time for ci in lost), default=None),
                        max((ci.message_end_time for ci in lost), default=None), what)
        self.lost.append(span)
        held = (f"{len(lost)} chunk(s) of messages are lost" if lost else
                "no indexed chunk was in them")
        self.warnings.append(
            f"{self.path}: damaged record at byte {pos} of {self.size} ({what}); reading "
            f"resumed at byte {resume} with the summary's chunk index: lost {span.describe()}; "
            f"{held}, every other chunk was read")
        return resume

    def _find_chunk(self, pos: int) -> int | None:
        """Offset of the first record from ``pos`` that has every mark of a chunk, else ``None``.

        Without a summary this is the only way past a damaged record: the
        chunk opcode, a length inside the file, start <= end, a size we
        accept, a known compression name and a data length that ends the
        record exactly (a chance match in other bytes is below 2^-40; the
        chunk's CRC then checks its content).
        """
        mm, size = self._mm, self.size
        names = {0: b"", 3: b"lz4", 4: b"zstd"}
        while True:
            pos = mm.find(b"\x06", pos, size - 64)  # room for the fields read below
            if pos < 0:
                return None
            (length,) = _U64.unpack_from(mm, pos + 1)
            start, stop, usize, _crc = _CHUNK_HEAD.unpack_from(mm, pos + 9)
            p = pos + 9 + _CHUNK_HEAD.size
            (clen,) = struct.unpack_from("<I", mm, p)
            if pos + 9 + length <= size and start <= stop and usize <= MAX_CHUNK_BYTES \
                    and clen in names and mm[p + 4:p + 4 + clen] == names[clen] \
                    and _U64.unpack_from(mm, p + 4 + clen)[0] == length - _CHUNK_HEAD.size - 12 - clen:
                return pos
            pos += 1

    def _chunk(self, pos: int, body: int, end: int) -> Unit:
        mm = self._mm
        start, stop, usize, crc = _CHUNK_HEAD.unpack_from(mm, body)
        p = body + _CHUNK_HEAD.size
        (clen,) = struct.unpack_from("<I", mm, p)
        if p + 4 + clen + 8 > end:
            raise ValueError(f"chunk compression name of {clen} bytes runs past its record")
        compression = bytes(mm[p + 4:p + 4 + clen]).decode("utf-8")
        p += 4 + clen
        (dlen,) = _U64.unpack_from(mm, p)
        p += 8
        if p + dlen > end:
            raise ValueError("chunk data longer than its record")
        return Unit(self, offset=pos, start_time=start, end_time=stop, compression=compression,
                    data_start=p, data_length=dlen, uncompressed_size=usize, crc=crc)

    def _truncated(self, pos: int, what: str) -> None:
        self.truncated_at = pos
        lost = self.size - pos
        last = max((u.end_time for u in self.units if not u.top_level), default=None)
        if lost:
            self.lost.append(LostSpan(self.path, pos, self.size, last, None, what))
        self.warnings.append(
            f"{self.path}: damaged or truncated at byte {pos} of {self.size} ({what}); "
            f"the last {lost} bytes could not be read"
            + (", messages in them are lost" if lost else "")
            + ("" if last is None or not lost else f" (log times after {last} ns)")
            + "; the rest was recovered by scanning (the file has no valid summary)"
        )

    # -- chunk contents --------------------------------------------------
    def unit_buffer(self, unit: Unit) -> memoryview | bytes | None:
        """Decompressed bytes of a unit (the memory map for top-level messages)."""
        if unit.top_level:
            return memoryview(self._mm)
        if unit.bad:
            return None
        raw = memoryview(self._mm)[unit.data_start:unit.data_start + unit.data_length]
        where = (f"{self.path}: chunk at byte {unit.offset} (log time {unit.start_time}.."
                 f"{unit.end_time} ns)")
        try:
            if unit.compression not in ("zstd", "lz4", ""):
                self.warnings.append(f"{where} uses unsupported compression "
                                     f"{unit.compression!r} (supported: zstd, lz4, none); "
                                     "its messages were skipped")
                self._lose(unit, "unsupported compression")
                return None
            data = _decompress(unit.compression, raw, unit.uncompressed_size)
            if unit.crc and zlib.crc32(data) != unit.crc:
                raise _Damaged("fails its CRC check")
        except (_Damaged, zstandard.ZstdError, RuntimeError, ValueError, MemoryError) as err:
            # Corrupt compressed data, a size that disagrees, or more than we accept.
            reason = str(err) if isinstance(err, _Damaged) else f"does not decompress ({err})"
            self.warnings.append(f"{where} {reason}; its messages were skipped "
                                 f"(lost bytes {unit.offset}..{unit.data_start + unit.data_length})")
            self._lose(unit, reason)
            return None
        return data

    def _lose(self, unit: Unit, what: str) -> None:
        unit.bad = True
        self.lost.append(LostSpan(self.path, unit.offset, unit.data_start + unit.data_length,
                                  unit.start_time, unit.end_time, what))

    def unit_index(self, unit: Unit, buffer=None) -> MessageIndexArrays | None:
        """Index arrays of a unit's messages (cached); ``None`` for a bad chunk."""
        if unit.index is not None or unit.bad:
            return unit.index
        if buffer is None:
            buffer = self.unit_buffer(unit)
            if buffer is None:
                return None
        index = self._index_from_message_indexes(unit, buffer) if self.complete else None
        unit.index = index if index is not None else self._walk(unit, buffer)
        return unit.index

    def _index_from_message_indexes(self, unit: Unit, buffer) -> MessageIndexArrays | None:
        if not unit.message_indexes:
            return None
        parts = []
        for channel_id, (offset, count) in unit.message_indexes.items():
            entries = np.frombuffer(self._mm, dtype="<u8", count=2 * count, offset=offset)
            entries = entries.reshape(count, 2)
            parts.append((np.full(count, channel_id, np.uint16), entries[:, 0], entries[:, 1]))
        channel = np.concatenate([p[0] for p in parts])
        record = np.concatenate([p[2] for p in parts]).astype(np.int64)
        buf = np.frombuffer(buffer, dtype=np.uint8)
        # Offsets are u64 on disk: a corrupt one turns negative as int64.
        if record.size and (record.min() < 0 or record.max() + 31 > buf.size
                            or np.any(buf[record] != Opcode.MESSAGE)):
            return None  # index does not match the chunk: fall back to walking it
        head = buf[record[:, None] + np.arange(1, 31)]  # length..publish time
        length = np.ascontiguousarray(head[:, 0:8]).view("<u8").ravel().astype(np.int64)
        chan = np.ascontiguousarray(head[:, 8:10]).view("<u2").ravel()
        if np.any(chan != channel) or np.any(length < 22) or np.any(record + 9 + length > buf.size):
            return None
        order = np.argsort(record, kind="stable")  # file order within the chunk
        return MessageIndexArrays(
            channel=chan[order],
            sequence=np.ascontiguousarray(head[:, 10:14]).view("<u4").ravel()[order],
            log_time=np.ascontiguousarray(head[:, 14:22]).view("<u8").ravel()[order],
            publish_time=np.ascontiguousarray(head[:, 22:30]).view("<u8").ravel()[order],
            data_offset=(record + 31)[order], data_length=(length - 22)[order],
        )

    def _walk(self, unit: Unit, buffer) -> MessageIndexArrays:
        rows = []
        n = len(buffer)
        pos = 0
        unpack_u64 = _U64.unpack_from
        unpack_msg = _MSG_HEAD.unpack_from
        while pos + 9 <= n:
            opcode = buffer[pos]
            (length,) = unpack_u64(buffer, pos + 1)
            end = pos + 9 + length
            if end > n:
                self._lose_rest(unit, rows, "holds a record that runs past its end")
                break
            if opcode not in _CHUNK_OPCODES:
                # Only schemas, channels and messages belong in a chunk: anything
                # else is damage (and zeros or padding would be walked 9 bytes
                # at a time through a whole decompressed chunk).
                self._lose_rest(unit, rows, f"holds a record with opcode 0x{opcode:02x}, which no "
                                            "chunk holds")
                break
            try:
                if opcode == Opcode.MESSAGE:
                    if length < _MSG_HEAD.size:
                        raise ValueError("message record shorter than its header")
                    channel, seq, log, pub = unpack_msg(buffer, pos + 9)
                    rows.append((channel, seq, log, pub, pos + 31, length - 22))
                elif opcode == Opcode.SCHEMA:
                    schema = _read(Schema, memoryview(buffer)[pos + 9:end])
                    self.schemas.setdefault(schema.id, schema)
                elif opcode == Opcode.CHANNEL:
                    channel_rec = _read(Channel, memoryview(buffer)[pos + 9:end])
                    self.channels.setdefault(channel_rec.id, channel_rec)
            except (struct.error, UnicodeDecodeError, ValueError, McapError) as err:
                # Without a chunk CRC (rosbag2's default) nothing else catches this.
                self._lose_rest(unit, rows, f"holds a corrupt {_OPCODE_NAMES.get(opcode, 'unknown')} "
                                            f"record ({type(err).__name__})")
                break
            pos = end
        arr = np.array(rows, dtype=np.int64).reshape(-1, 6)
        return MessageIndexArrays(
            channel=arr[:, 0].astype(np.uint16), sequence=arr[:, 1].astype(np.uint32),
            log_time=arr[:, 2].astype(np.uint64), publish_time=arr[:, 3].astype(np.uint64),
            data_offset=arr[:, 4], data_length=arr[:, 5],
        )

    def _lose_rest(self, unit: Unit, rows: list, what: str) -> None:
        """The rest of a chunk after a damaged record inside it is lost."""
        after = rows[-1][2] if rows else unit.start_time
        span = LostSpan(self.path, unit.offset, unit.data_start + unit.data_length,
                        after, unit.end_time, what)
        self.lost.append(span)
        self.warnings.append(f"{self.path}: chunk at byte {unit.offset} {what}; the rest of the "
                             f"chunk was skipped (lost log time {after}..{unit.end_time} ns)")

    def close(self) -> None:
        mm = getattr(self, "_mm", None)
        if mm is not None:
            try:
                mm.close()
            except BufferError:
                pass  # a caller still holds a view of the map; it closes with the last view
            self._mm = None


def _decompress(compression: str, raw, size: int):
    """The ``size`` bytes a chunk's data decompress to, never more than we accept.

    Raises
    ------
    _Damaged
        ``size`` exceeds :data:`MAX_CHUNK_BYTES`, the frame declares another
        size, or the data decompress to another length.
    """
    if size > MAX_CHUNK_BYTES:
        raise _Damaged(f"declares {size} bytes uncompressed, more than the "
                       f"{MAX_CHUNK_BYTES} accepted per chunk")
    if compression == "zstd":
        # With a content size in the frame, zstandard allocates that much
        # whatever max_output_size says: check it first.
        declared = zstandard.frame_content_size(raw)
        if declared not in (-1, size):
            raise _Damaged(f"holds a zstd frame of {declared} bytes, not the {size} it declares")
        data = zstandard.ZstdDecompressor().decompress(raw, max_output_size=max(size, 1))
    elif compression == "lz4":
        declared = lz4.frame.get_frame_info(raw).get("content_size") or 0
        if declared not in (0, size):
            raise _Damaged(f"holds an lz4 frame of {declared} bytes, not the {size} it declares")
        decompressor = lz4.frame.LZ4FrameDecompressor()
        data = decompressor.decompress(raw, max_length=size + 1)
    else:
        data = raw
    if len(data) != size:
        raise _Damaged(f"decompresses to {len(data)} bytes, not the {size} it declares")
    return data


_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"),
          (stat.S_ISDIR, "a directory"))


def file_kind(mode: int) -> str:
    """``"a FIFO (named pipe)"`` etc. for a ``st_mode`` (for messages)."""
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")
