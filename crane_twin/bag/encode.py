"""CDR encoding of the messages the twin writes without their Python interfaces.

A pip-only set-up has no ``tf2_msgs`` (no wheel on PyPI), yet every bag of
``crane-twin run`` must hold ``/tf`` and ``/tf_static``
(``tf2_msgs/msg/TFMessage``) so that Foxglove's 3D panel replays the crane
from the bag alone; ``/robot_description`` (``std_msgs/msg/String``) is
encoded here too, for the same reason. The bytes are ROS 2's CDR (XCDR1,
little endian, encapsulation ``00 01 00 00``): primitives aligned to their
size counted from byte 4, strings as a uint32 length that includes the NUL,
sequences as a uint32 count. ``rosbags`` and ``mcap_ros2`` read them back
(test/test_bag_tf.py).

A TFMessage of a fixed tree has one layout whatever the poses: only the
stamps and the seven float64 of each transform change. :class:`TFEncoder`
lays the message out once and writes the numbers of N messages into N
copies of that template with numpy (~2 µs a message of 25 transforms,
where building each with struct calls took ~60 µs).
"""
from __future__ import annotations

import struct

import numpy as np

__all__ = ["CdrBuilder", "TFEncoder", "string_cdr", "TF_MESSAGE", "STRING"]

TF_MESSAGE = "tf2_msgs/msg/TFMessage"
STRING = "std_msgs/msg/String"
_HEADER = b"\x00\x01\x00\x00"  # CDR little endian, no options
NS = 1_000_000_000


class CdrBuilder:
    """Little-endian ROS 2 CDR, field by field; each call returns the field's byte offset."""

    def __init__(self):
        self.buf = bytearray(_HEADER)

    def _align(self, size: int) -> int:
        # Alignment counts from the end of the 4-byte encapsulation header.
        self.buf += bytes(-(len(self.buf) - 4) % size)
        return len(self.buf)

    def u32(self, value: int) -> int:
        at = self._align(4)
        self.buf += struct.pack("<I", value)
        return at

    def i32(self, value: int) -> int:
        at = self._align(4)
        self.buf += struct.pack("<i", value)
        return at

    def f64(self, value: float) -> int:
        at = self._align(8)
        self.buf += struct.pack("<d", value)
        return at

    def string(self, text: str) -> int:
        data = text.encode("utf-8")
        at = self.u32(len(data) + 1)
        self.buf += data + b"\x00"
        return at

    def bytes(self) -> bytes:
        return bytes(self.buf)


def string_cdr(text: str) -> bytes:
    """``std_msgs/msg/String`` with ``data = text``, serialized."""
    builder = CdrBuilder()
    builder.string(text)
    return builder.bytes()


class TFEncoder:
    """Serialize ``tf2_msgs/msg/TFMessage`` messages of one fixed list of edges.

    Parameters
    ----------
    parents, children : sequence of str
        ``header.frame_id`` and ``child_frame_id`` of each transform, in order.
    """

    def __init__(self, parents, children):
        self.parents = tuple(parents)
        self.children = tuple(children)
        if len(self.parents) != len(self.children):
            raise ValueError(f"{len(self.parents)} parent frames for {len(self.children)} child frames")
        b = CdrBuilder()
        b.u32(len(self.children))
        stamps, values = [], []
        for parent, child in zip(self.parents, self.children):
            stamps.append(b.i32(0))
            b.u32(0)  # nanosec, right after sec
            b.string(parent)
            b.string(child)
            values.append(b.f64(0.0))
            for _ in range(6):  # translation y z, rotation x y z w: contiguous, all 8-aligned
                b.f64(0.0)
        self.template = np.frombuffer(b.bytes(), dtype=np.uint8)
        self._stamp_at = np.array(stamps)
        self._value_at = np.array(values)

    def encode(self, stamps_ns, translations, rotations) -> list[bytes]:
        """N serialized messages.

        Parameters
        ----------
        stamps_ns : int (N,)
            ``header.stamp`` of every transform of message i [ns], >= 0.
        translations : (N, K, 3)
            [m], K = number of edges.
        rotations : (N, K, 4)
            Unit quaternions x, y, z, w.
        """
        stamps = np.atleast_1d(np.asarray(stamps_ns, dtype=np.int64))
        n, k = stamps.size, len(self.children)
        t = np.asarray(translations, dtype=float).reshape(n, k, 3)
        r = np.asarray(rotations, dtype=float).reshape(n, k, 4)
        if np.any(stamps < 0):
            raise ValueError("TF stamps must be >= 0 ns")
        out = np.tile(self.template, (n, 1))
        sec, nsec = np.divmod(stamps, NS)
        stamp_bytes = np.stack([sec.astype("<i4"), nsec.astype("<u4").view("<i4")], axis=1).view(np.uint8)
        value_bytes = np.ascontiguousarray(np.concatenate([t, r], axis=2), dtype="<f8").view(np.uint8)
        value_bytes = value_bytes.reshape(n, k, 56)
        for j in range(k):
            out[:, self._stamp_at[j]:self._stamp_at[j] + 8] = stamp_bytes
            out[:, self._value_at[j]:self._value_at[j] + 56] = value_bytes[:, j]
        return [row.tobytes() for row in out]
