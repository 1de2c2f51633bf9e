"""Vectorised CDR decoding of stamped 3-vectors (IMU, accelerations, wrenches).

All messages of a topic are decoded together with numpy gathers instead of
one Python object per message. The layout of the supported types in ROS 2
CDR (XCDR1, as rmw_fastrtps and rosbags write it):

====  =====================================================================
0     encapsulation header: ``00 01`` little endian, ``00 00`` big endian,
      then 2 option bytes; alignment below is relative to byte 4
4     ``header.stamp.sec`` int32, ``header.stamp.nanosec`` uint32
12    ``header.frame_id``: uint32 length L (with the NUL), then L bytes
16+L  padding to the next multiple of 8 (counted from byte 4), then the
      float64 body of the message
====  =====================================================================

Body offsets [B]: ``sensor_msgs/msg/Imu`` orientation 0 (x, y, z, w),
orientation_covariance 32, angular_velocity 104, angular_velocity_covariance
128, linear_acceleration 200, linear_acceleration_covariance 224 (296 in all);
``geometry_msgs/msg/AccelStamped`` accel.linear 0, accel.angular 24;
``geometry_msgs/msg/Vector3Stamped`` vector 0; ``geometry_msgs/msg/WrenchStamped``
wrench.force 0, wrench.torque 24.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from crane_twin.constants import NS
from crane_twin.errors import BagError

from .msgdefs import normalize_type_name

__all__ = ["FIELDS", "SUPPORTED_TYPES", "Vectors", "read_vectors", "choose_time_base"]

# type -> (body size [B], {field: (offset [B], count)}, default field)
FIELDS: dict[str, tuple[int, dict[str, tuple[int, int]], str]] = {
    "sensor_msgs/msg/Imu": (296, {
        "linear_acceleration": (200, 3),
        "angular_velocity": (104, 3),
        "orientation": (0, 4),
    }, "linear_acceleration"),
    "geometry_msgs/msg/AccelStamped": (48, {
        "accel.linear": (0, 3),
        "accel.angular": (24, 3),
    }, "accel.linear"),
    "geometry_msgs/msg/Vector3Stamped": (24, {"vector": (0, 3)}, "vector"),
    "geometry_msgs/msg/WrenchStamped": (48, {
        "wrench.force": (0, 3),
        "wrench.torque": (24, 3),
    }, "wrench.force"),
}
#: The acceleration types (what ``crane-twin analyze`` reads as a location's signal).
SUPPORTED_TYPES = tuple(t for t in FIELDS if t != "geometry_msgs/msg/WrenchStamped")


class Vectors(NamedTuple):
    """Decoded samples of one topic, in log-time order."""

    stamps_ns: np.ndarray  # (N,) int64 header stamps [ns]
    log_ns: np.ndarray  # (N,) int64 log (receive) times [ns]
    values: np.ndarray  # (N, 3) float64, or (N, 4) for an orientation


def _gather(buf: np.ndarray, start: np.ndarray, nbytes: int) -> np.ndarray:
    """(N, nbytes) uint8: bytes ``start[i] .. start[i] + nbytes`` of ``buf``."""
    return buf[start[:, None] + np.arange(nbytes)]


def _scalar(buf: np.ndarray, start: np.ndarray, big: np.ndarray, dtype: str) -> np.ndarray:
    """One 4-byte integer per message, per message endianness."""
    raw = _gather(buf, start, 4)
    little = raw.view("<" + dtype).ravel()
    if big.any():
        little = little.copy()
        little[big] = raw[big].view(">" + dtype).ravel()
    return little


def _decode_unit(buf, data_offset, data_length, body_size, field_offset, count):
    """Decode one chunk's messages; returns (stamps, values, ok mask)."""
    n = data_offset.size
    ok = data_length >= 16
    off = np.where(ok, data_offset, 0)
    kind = buf[off + 1]
    ok &= (buf[off] == 0) & (kind <= 1)
    big = kind == 0
    sec = _scalar(buf, off + 4, big, "i4").astype(np.int64)
    nsec = _scalar(buf, off + 8, big, "u4").astype(np.int64)
    strlen = _scalar(buf, off + 12, big, "u4").astype(np.int64)
    ok &= strlen <= data_length - 16
    body = 4 + ((16 + strlen - 4 + 7) // 8) * 8  # aligned from the encapsulation header
    ok &= body + body_size <= data_length
    start = np.where(ok, off + body + field_offset, 0)
    raw = _gather(buf, start, 8 * count)
    values = raw.view("<f8").reshape(n, count)
    if big.any():
        values = values.copy()
        values[big] = raw[big].view(">f8").reshape(-1, count)
    return sec * NS + nsec, values, ok


def read_vectors(reader, topic: str, field: str | None = None) -> Vectors:
    """Header stamps, log times and 3-vectors of an acceleration/IMU topic.

    Parameters
    ----------
    reader : BagReader
        From :func:`crane_twin.bag.open_bag`.
    topic : str
        A topic of type ``sensor_msgs/msg/Imu``, ``geometry_msgs/msg/AccelStamped``
        or ``geometry_msgs/msg/Vector3Stamped``.
    field : str, optional
        Which vector: Imu ``linear_acceleration`` (default) [m/s²],
        ``angular_velocity`` [rad/s] or ``orientation`` (x, y, z, w; shape
        (N, 4)); AccelStamped ``accel.linear`` (default) [m/s²] or
        ``accel.angular`` [rad/s²]; Vector3Stamped ``vector``; WrenchStamped
        ``wrench.force`` (default) [N] or ``wrench.torque`` [N·m].

    Returns
    -------
    Vectors
        ``(stamps_ns, log_ns, values)``, sorted by log time (stable).
        Messages too short for their type, or with an unknown CDR
        encapsulation, are dropped with a warning in ``reader.warnings``.

    Raises
    ------
    BagError
        Missing topic (the message lists the bag's topics), unsupported
        type (it lists the supported ones) or unknown field.
    """
    topics = reader.topics()
    if topic not in topics:
        reader.require_topic(topic)
    raw_type = topics[topic]
    try:
        type_name = normalize_type_name(raw_type)
    except BagError:
        type_name = raw_type
    if type_name not in FIELDS:
        raise BagError(f"topic {topic!r} has type {raw_type!r}, which cannot be read as "
                       f"vectors; supported types: {', '.join(SUPPORTED_TYPES)}")
    body_size, fields, default = FIELDS[type_name]
    field = field or default
    if field not in fields:
        raise BagError(f"{type_name} has no vector field {field!r}; allowed: "
                       f"{', '.join(fields)}")
    field_offset, count = fields[field]
    stamps, logs, values = [], [], []
    dropped = 0
    for buf, index, rows in reader.topic_arrays(topic):
        s, v, ok = _decode_unit(buf, index.data_offset[rows], index.data_length[rows],
                                body_size, field_offset, count)
        dropped += int((~ok).sum())
        stamps.append(s[ok])
        logs.append(index.log_time[rows][ok].astype(np.int64))
        values.append(v[ok])
    if dropped:
        reader.warnings.append(f"{topic}: {dropped} messages are not valid CDR {type_name} "
                               "(too short or unknown encapsulation) and were dropped")
    if not stamps:
        return Vectors(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, count)))
    stamps_ns = np.concatenate(stamps)
    log_ns = np.concatenate(logs)
    vals = np.concatenate(values)
    order = np.argsort(log_ns, kind="stable")
    if np.any(order != np.arange(order.size)):
        stamps_ns, log_ns, vals = stamps_ns[order], log_ns[order], vals[order]
    return Vectors(stamps_ns, log_ns, np.ascontiguousarray(vals))


def choose_time_base(stamps_ns, log_ns):
    """Header stamps if usable (all non-zero and strictly increasing), else log time.

    Returns
    -------
    times_ns : ndarray (N,) int64
    base : str
        ``"header stamps"`` or ``"log time (...)"`` saying why.
    """
    if stamps_ns.size == 0:
        return log_ns, "log time"
    if np.any(stamps_ns <= 0):
        return log_ns, "log time (header stamps are zero)"
    if stamps_ns.size > 1 and np.any(np.diff(stamps_ns) <= 0):
        return log_ns, "log time (header stamps not increasing)"
    return stamps_ns, "header stamps"
