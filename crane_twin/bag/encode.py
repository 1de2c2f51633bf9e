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

The same holds for every stamped message of fixed size the simulator and
the comfort node publish at 1 kHz (``sensor_msgs/Imu``,
``geometry_msgs/Vector3Stamped``, ``sensor_msgs/JointState`` of fixed
joints, ``rosgraph_msgs/Clock``, and ``geometry_msgs/WrenchStamped`` for
joint loads): :class:`MessageTemplate` is the general form (stamp slots and
float64 runs in a template built once with :class:`TemplateBuilder`), and
:func:`stamped_float64_template` / :func:`joint_state_template` /
:func:`clock_template` build the twin's. Publishing these bytes instead of
message objects spares rclpy's field-by-field conversion: measured on this
2-core machine, 21 against 55 µs of CPU per Imu message across processes
(publisher, all threads).
"""
from __future__ import annotations

import struct

import numpy as np

from crane_twin.kernels import fill_messages

__all__ = ["CdrBuilder", "TemplateBuilder", "MessageTemplate", "TFEncoder", "string_cdr",
           "stamped_float64_template", "joint_state_template", "clock_template", "TF_MESSAGE", "STRING"]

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


class TemplateBuilder(CdrBuilder):
    """A :class:`CdrBuilder` that also notes where the varying fields are.

    :meth:`stamp` writes a ``builtin_interfaces/Time`` placeholder and notes
    its offset; :meth:`values` writes ``count`` float64 placeholders (or
    fixed values) and, for placeholders, notes the run. :meth:`template`
    then gives the :class:`MessageTemplate`.
    """

    def __init__(self):
        super().__init__()
        self.stamp_at: list[int] = []
        self.runs: list[tuple[int, int]] = []
        #: (start, end) of every alignment gap [B]: zeros here, whatever
        #: Fast CDR's buffer held in rmw's own serialization.
        self.padding: list[tuple[int, int]] = []

    def _align(self, size: int) -> int:
        start = len(self.buf)
        at = super()._align(size)
        if at > start:
            self.padding.append((start, at))
        return at

    def stamp(self) -> int:
        at = self.i32(0)
        self.u32(0)  # nanosec, right after sec
        self.stamp_at.append(at)
        return at

    def header(self, frame_id: str) -> int:
        """``std_msgs/Header``: the stamp placeholder and the fixed ``frame_id``."""
        at = self.stamp()
        self.string(frame_id)
        return at

    def values(self, count_or_fixed) -> int:
        """float64 fields: an int is a run of that many placeholders, a sequence is written as given."""
        if isinstance(count_or_fixed, int):
            at = self._align(8)
            self.buf += bytes(8 * count_or_fixed)
            self.runs.append((at, count_or_fixed))
            return at
        at = self._align(8)
        self.buf += np.asarray(count_or_fixed, dtype="<f8").tobytes()
        return at

    def sequence(self, count_or_fixed) -> int:
        """A ``float64[]``: its uint32 length, then :meth:`values`."""
        n = count_or_fixed if isinstance(count_or_fixed, int) else len(count_or_fixed)
        at = self.u32(n)
        if n:
            self.values(count_or_fixed)
        return at

    def template(self) -> MessageTemplate:
        return MessageTemplate(self.bytes(), self.stamp_at, self.runs, self.padding)


class MessageTemplate:
    """Serialized messages of one fixed layout, N at a time.

    Every message is a copy of ``template`` with one stamp written at each
    offset of ``stamp_at`` and the float64 values written run after run.

    Parameters
    ----------
    template : bytes
        A serialized message (little-endian CDR, encapsulation included).
    stamp_at : sequence of int
        Byte offsets of the ``builtin_interfaces/Time`` fields that take the stamp.
    runs : sequence of (int, int)
        (byte offset, number of float64) of each run of varying values, in
        the column order of :meth:`encode`'s ``values``.
    padding : sequence of (int, int), optional
        (start, end) of the alignment gaps [B] (:attr:`TemplateBuilder.padding`).
    """

    def __init__(self, template: bytes, stamp_at, runs, padding=()):
        self.template = bytes(template)
        self.size = len(self.template)
        self._stamp_at = tuple(int(a) for a in stamp_at)
        self._runs = tuple((int(a), int(c)) for a, c in runs)
        self.padding = tuple(padding)
        #: Number of float64 columns :meth:`encode` takes.
        self.width = sum(c for _, c in self._runs)
        # The kernel's arguments, laid out once.
        self._stamp_array = np.asarray(self._stamp_at, dtype=np.int64)
        self._run_array = np.asarray(self._runs, dtype=np.int64).reshape(-1, 2)

    def encode(self, stamps_ns, values=None) -> list[bytes]:
        """N serialized messages.

        Parameters
        ----------
        stamps_ns : int (N,)
            The stamp of message i [ns], >= 0.
        values : float (N, width) or sequence of float (N, k), optional
            The varying float64 of message i, run after run (none: a
            template without runs). A sequence is read as its arrays'
            columns side by side (views of any strides, no copy), so
            ``[orientation, angular_velocity, acceleration]`` needs no
            ``np.hstack``.
        """
        # One compiled call (kernels.fill_messages, ~1 µs + 0.1 µs a
        # message): a block's streams are 1-20 messages each, and numpy's
        # fixed cost per call (a dozen calls, ~23 µs a stream in real time)
        # was a fifth of the simulator's block.
        stamps = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        n = stamps.size
        if n == 0:
            return []
        if values is None:
            columns = ()  # a template with runs then refuses: 0 columns
        elif isinstance(values, np.ndarray):
            columns = (_float64_2d(values, n, self.width),)
        else:
            columns = [_float64_2d(v, n, None) for v in values]
        try:
            return fill_messages(self.template, self._stamp_array, self._run_array, stamps, columns)
        except ValueError as error:
            raise ValueError(f"cannot encode {n} messages of this template: {error}") from None


def _float64_2d(values, n: int, width: int | None) -> np.ndarray:
    """``values`` as a float64 array of n rows (a copy only if it is not one already)."""
    v = np.asarray(values, dtype=np.float64)
    if width is not None or v.ndim != 2:
        v = v.reshape(n, -1 if width is None else width)
    return v


def stamped_float64_template(frame_id: str, fields) -> MessageTemplate:
    """A Header-first message whose body is float64 only (Imu, Vector3Stamped, WrenchStamped, AccelStamped).

    Parameters
    ----------
    frame_id : str
        ``header.frame_id``.
    fields : sequence of int | sequence of float
        The body in order: an int is that many varying float64 (a column
        run of :meth:`MessageTemplate.encode`), a sequence fixed values
        (e.g. an Imu covariance). ``sensor_msgs/Imu``: ``[4, cov, 3, cov, 3,
        cov]``; ``geometry_msgs/Vector3Stamped``: ``[3]``;
        ``geometry_msgs/WrenchStamped``: ``[6]`` (force, torque).
    """
    b = TemplateBuilder()
    b.header(frame_id)
    for f in fields:
        b.values(f)
    return b.template()


def joint_state_template(frame_id: str, names) -> MessageTemplate:
    """``sensor_msgs/JointState`` of fixed ``names``; columns: position, velocity, effort (n each)."""
    b = TemplateBuilder()
    b.header(frame_id)
    b.u32(len(names))
    for name in names:
        b.string(name)
    for _ in range(3):
        b.sequence(len(names))
    return b.template()


def clock_template() -> MessageTemplate:
    """``rosgraph_msgs/Clock`` (the stamp only)."""
    b = TemplateBuilder()
    b.stamp()
    return b.template()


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
        b = TemplateBuilder()
        b.u32(len(self.children))
        for parent, child in zip(self.parents, self.children):
            b.header(parent)
            b.string(child)
            b.values(7)  # translation x y z, rotation x y z w: contiguous, all 8-aligned
        self._template = b.template()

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
        return self._template.encode(stamps, np.concatenate([t, r], axis=2).reshape(n, 7 * k))
