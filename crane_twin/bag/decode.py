"""Per-message CDR decoding of the variable-length types the twin reads without rclpy.

:mod:`crane_twin.bag.cdr` decodes the fixed-layout stamped vectors of a
whole topic at once; the messages here carry strings and sequences
(``tf2_msgs/msg/TFMessage``, ``sensor_msgs/msg/JointState``,
``std_msgs/msg/String``), so each is walked field by field. Both
endiannesses are accepted; alignment counts from byte 4, after the
encapsulation header (the layout :mod:`crane_twin.bag.encode` writes).
"""
from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

from crane_twin.constants import NS
from crane_twin.errors import BagError

__all__ = ["Transform", "decode_tf_message", "decode_joint_state", "decode_joint_state_arrays", "decode_string",
           "decode_scalar", "SCALAR_TYPES"]



class _Cursor:
    def __init__(self, data: bytes, what: str):
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise BagError(f"{what}: not CDR (encapsulation {bytes(data[:4]).hex() or 'missing'}; "
                           "expected 0001 little or 0000 big endian)")
        self.data = data
        self.end = "<" if data[1] == 1 else ">"
        self.pos = 4
        self.what = what

    def _take(self, fmt: str, size: int, align: int):
        self.pos += -(self.pos - 4) % align
        if self.pos + size > len(self.data):
            raise BagError(f"{self.what}: message ends at byte {len(self.data)}, a field needs byte "
                           f"{self.pos + size}")
        values = struct.unpack_from(self.end + fmt, self.data, self.pos)
        self.pos += size
        return values

    def u32(self) -> int:
        return self._take("I", 4, 4)[0]

    def i32(self) -> int:
        return self._take("i", 4, 4)[0]

    def f64s(self, n: int) -> tuple:
        return self._take(f"{n}d", 8 * n, 8) if n else ()

    def string(self) -> str:
        n = self.u32()
        if n == 0 or self.pos + n > len(self.data):
            raise BagError(f"{self.what}: string length {n} at byte {self.pos - 4} does not fit the message")
        text = bytes(self.data[self.pos:self.pos + n - 1]).decode("utf-8", errors="replace")
        self.pos += n
        return text

    def stamp_ns(self) -> int:
        sec = self.i32()
        return sec * NS + self.u32()


class Transform(NamedTuple):
    """One ``geometry_msgs/TransformStamped``: the child frame's pose in the parent's."""

    stamp_ns: int
    parent: str
    child: str
    translation: tuple  # x, y, z [m]
    rotation: tuple  # quaternion x, y, z, w


def decode_tf_message(data: bytes) -> list[Transform]:
    """The transforms of one serialized ``tf2_msgs/msg/TFMessage``.

    Raises
    ------
    BagError
        Not CDR, or shorter than its fields.
    """
    c = _Cursor(data, "tf2_msgs/msg/TFMessage")
    count = c.u32()
    if count > len(data) // 16:  # each transform takes far more than 16 B
        raise BagError(f"tf2_msgs/msg/TFMessage: {count} transforms cannot fit {len(data)} B")
    out = []
    for _ in range(count):
        stamp = c.stamp_ns()
        parent = c.string()
        child = c.string()
        values = c.f64s(7)
        out.append(Transform(stamp, parent, child, values[:3], values[3:]))
    return out


def decode_joint_state(data: bytes):
    """``(stamp_ns, names, position (n,))`` of a serialized ``sensor_msgs/msg/JointState``.

    Raises
    ------
    BagError
        Not CDR, shorter than its fields, or fewer positions than names.
    """
    stamp, names, position, _velocity, _effort = decode_joint_state_arrays(data, ("position",))
    return stamp, names, position


def decode_joint_state_arrays(data: bytes, required=("position",)):
    """``(stamp_ns, names, position, velocity, effort)`` of a serialized ``sensor_msgs/msg/JointState``.

    Parameters
    ----------
    required : tuple of str
        Arrays that must hold one value per name; the others may be empty
        (the message's own rule: an unused array is left empty).

    Raises
    ------
    BagError
        Not CDR, shorter than its fields, or a required array of another length than the names.
    """
    c = _Cursor(data, "sensor_msgs/msg/JointState")
    stamp = c.stamp_ns()
    c.string()  # frame_id
    n = c.u32()
    if n > len(data) // 5:
        raise BagError(f"sensor_msgs/msg/JointState: {n} names cannot fit {len(data)} B")
    names = [c.string() for _ in range(n)]
    arrays = {}
    for field in ("position", "velocity", "effort"):
        try:
            m = c.u32()
            if m > len(data) // 8:
                raise BagError(f"sensor_msgs/msg/JointState: {m} {field} values cannot fit {len(data)} B")
            if field in required and m != n:
                what = "positions" if field == "position" else f"{field} values"
                raise BagError(f"sensor_msgs/msg/JointState: {m} {what} for {n} names")
            arrays[field] = np.array(c.f64s(m))
        except BagError:
            if field in required:
                raise
            arrays[field] = np.zeros(0)  # an array nobody asked for may be damaged: the rest is not read
            c.pos = len(data)
    return stamp, names, arrays["position"], arrays["velocity"], arrays["effort"]


#: Scalar messages of one numeric ``data`` field (``std_msgs/msg/Float64`` and its kin): struct format.
SCALAR_TYPES = {"std_msgs/msg/Float64": "d", "std_msgs/msg/Float32": "f", "std_msgs/msg/Int64": "q",
                "std_msgs/msg/Int32": "i", "std_msgs/msg/Int16": "h", "std_msgs/msg/Int8": "b",
                "std_msgs/msg/UInt64": "Q", "std_msgs/msg/UInt32": "I", "std_msgs/msg/UInt16": "H",
                "std_msgs/msg/UInt8": "B"}


def decode_scalar(data: bytes, type_name: str) -> float:
    """``data`` of a serialized scalar message of :data:`SCALAR_TYPES`, as a float."""
    fmt = SCALAR_TYPES[type_name]
    size = struct.calcsize(fmt)
    return float(_Cursor(data, type_name)._take(fmt, size, size)[0])


def decode_string(data: bytes) -> str:
    """``data`` of a serialized ``std_msgs/msg/String``."""
    return _Cursor(data, "std_msgs/msg/String").string()
