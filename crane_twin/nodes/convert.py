"""Messages <-> arrays, at the nodes' edge.

Times inside the twin are int64 nanoseconds of simulation time; they map
exactly onto ``builtin_interfaces`` (sec, nanosec) pairs, and knot times
onto ``time_from_start`` durations, so a trajectory survives the round trip
through a JointTrajectory message bit for bit.
"""
from __future__ import annotations

import struct

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from crane_twin.bag.encode import MessageTemplate, stamped_float64_template

NS = 1_000_000_000

__all__ = [
    "NS", "time_msg", "time_ns", "duration_msg", "duration_ns", "trajectory_msg", "trajectory_knots",
    "imu_covariance", "imu_template", "wrench_template", "publish_encoded", "publish_serialized", "ImuFiller", "joint_state_msg",
    "comfort_level", "diagnostic_status",
    "VECTOR_OFFSET", "cdr_stamped_vector", "cdr_frame_id",
]


def time_msg(ns: int) -> Time:
    """``builtin_interfaces/Time`` of ``ns`` nanoseconds (>= 0)."""
    sec, nanosec = divmod(int(ns), NS)
    return Time(sec=sec, nanosec=nanosec)


def time_ns(stamp) -> int:
    """Nanoseconds of a ``builtin_interfaces/Time``."""
    return stamp.sec * NS + stamp.nanosec


def duration_msg(ns: int) -> Duration:
    """``builtin_interfaces/Duration`` of ``ns`` nanoseconds (>= 0)."""
    sec, nanosec = divmod(int(ns), NS)
    return Duration(sec=sec, nanosec=nanosec)


def duration_ns(d) -> int:
    """Nanoseconds of a ``builtin_interfaces/Duration``."""
    return d.sec * NS + d.nanosec


def trajectory_msg(joint_names, times_ns, positions, velocities, accelerations, stamp_ns=0,
                   frame_id="") -> JointTrajectory:
    """Knots as a ``trajectory_msgs/JointTrajectory``.

    Parameters
    ----------
    joint_names : sequence of str
    times_ns : int64 (K,)
        Knot times relative to ``stamp_ns`` [ns] (become ``time_from_start``).
    positions, velocities, accelerations : (K, n)
        [rad | m], [rad/s | m/s], [rad/s² | m/s²].
    stamp_ns : int
        ``header.stamp``: when the trajectory starts [ns of simulation time];
        0 means "on receipt" (ros2_control's convention).

    Notes
    -----
    ``effort`` is filled with zeros of the right length: an empty float64[]
    is padded by Fast CDR in a way the ``rosbags`` reader rejects (see
    docs/bag.md). The simulator ignores it.
    """
    msg = JointTrajectory()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = frame_id
    msg.joint_names = list(joint_names)
    n = len(msg.joint_names)
    zeros = [0.0] * n
    pos = np.asarray(positions, float).reshape(-1, n)
    vel = np.asarray(velocities, float).reshape(-1, n)
    acc = np.asarray(accelerations, float).reshape(-1, n)
    for t, p, v, a in zip(np.asarray(times_ns, np.int64), pos.tolist(), vel.tolist(), acc.tolist()):
        msg.points.append(JointTrajectoryPoint(positions=p, velocities=v, accelerations=a, effort=zeros,
                                               time_from_start=duration_msg(t)))
    return msg


def trajectory_knots(msg: JointTrajectory, joint_names, now_ns: int):
    """Knots of a JointTrajectory in the order ``joint_names``, with absolute times.

    Parameters
    ----------
    msg : JointTrajectory
    joint_names : sequence of str
        The receiver's joints; the message must name each exactly once (in any order).
    now_ns : int
        Current simulation time [ns], the start when ``header.stamp`` is zero.

    Returns
    -------
    start_ns, times_ns, positions, velocities, accelerations
        ``velocities`` / ``accelerations`` are None when the points leave them empty.

    Raises
    ------
    ValueError
        Naming the missing, unknown or repeated joints, or an inconsistent point.
    """
    names = list(msg.joint_names)
    want = list(joint_names)
    if sorted(names) != sorted(want):
        raise ValueError(f"trajectory joints {names} must be exactly the drives {want} (any order)")
    order = [names.index(j) for j in want]
    stamp = time_ns(msg.header.stamp)
    start = int(now_ns) if stamp == 0 else stamp
    n = len(names)
    k = len(msg.points)
    times = np.empty(k, dtype=np.int64)
    pos = np.empty((k, n))
    vel = np.zeros((k, n))
    acc = np.zeros((k, n))
    has_vel = has_acc = True
    for i, point in enumerate(msg.points):
        times[i] = start + duration_ns(point.time_from_start)
        if len(point.positions) != n:
            raise ValueError(f"point {i} has {len(point.positions)} positions for {n} joints")
        pos[i] = np.asarray(point.positions)
        for arr, field, flag in ((vel, "velocities", "v"), (acc, "accelerations", "a")):
            values = getattr(point, field)
            if len(values) == n:
                arr[i] = np.asarray(values)
            elif len(values) == 0:
                if flag == "v":
                    has_vel = False
                else:
                    has_acc = False
            else:
                raise ValueError(f"point {i} has {len(values)} {field} for {n} joints")
    cols = np.array(order)
    return (start, times, pos[:, cols], vel[:, cols] if has_vel else None,
            acc[:, cols] if has_acc else None)


def imu_covariance(variance: float) -> list:
    """A 3x3 row-major covariance per REP 145 / sensor_msgs/Imu.

    ``variance >= 0``: known, that variance on the diagonal (the simulator's
    outputs are exact, so the default is 0). ``variance < 0``: the quantity
    is not provided, element 0 = -1.
    """
    if variance < 0:
        return [-1.0] + [0.0] * 8
    v = float(variance)
    return [v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v]


def imu_template(frame_id: str, orientation_var: float, angular_velocity_var: float,
                 linear_acceleration_var: float) -> MessageTemplate:
    """Serialized ``sensor_msgs/Imu`` of one sensor frame, N at a time.

    Columns of :meth:`MessageTemplate.encode`: orientation (x, y, z, w),
    angular velocity [rad/s], linear acceleration [m/s²]; the covariances
    are fixed (:func:`imu_covariance` of each variance).
    """
    return stamped_float64_template(frame_id, [4, imu_covariance(orientation_var), 3,
                                               imu_covariance(angular_velocity_var), 3,
                                               imu_covariance(linear_acceleration_var)])


def wrench_template(frame_id: str) -> MessageTemplate:
    """Serialized ``geometry_msgs/WrenchStamped``; columns force (x, y, z) [N], torque (x, y, z) [N·m]."""
    return stamped_float64_template(frame_id, [6])


def publish_encoded(publisher, template: MessageTemplate, stamps_ns, values=None) -> int:
    """Serialize N messages with ``template`` and publish them in order (rclpy's raw publish); N.

    The one call a new fixed-layout stream needs, e.g. a joint's loads:
    ``publish_encoded(pub, wrench_template(frame), block.loads_time_ns, wrench)``
    with ``wrench`` of shape (k, 6).
    """
    if len(stamps_ns) == 0:
        return 0
    return publish_serialized([publisher], [template.encode(stamps_ns, values)])


def publish_serialized(publishers, streams) -> int:
    """Publish serialized messages, sample by sample across the streams (message i of every
    stream, then i + 1); the number of samples.

    What ``Publisher.publish(bytes)`` does per message (enter the handle,
    ``publish_raw``), with each handle entered once per call: 1.6 against 3.2
    µs of CPU per message here. The handles are entered and left by hand, not
    through a ``contextlib.ExitStack``, whose set-up cost a block's streams of
    one or two messages more than their publishing.

    Parameters
    ----------
    publishers : sequence of rclpy.publisher.Publisher
    streams : sequence of list of bytes
        Per publisher its messages (CDR), all of one length.
    """
    entered = []
    try:
        for p in publishers:
            handle = p.handle
            handle.__enter__()
            entered.append(handle)
        publish = [h.publish_raw for h in entered]
        for sample in zip(*streams):
            for send, message in zip(publish, sample):
                send(message)
    finally:
        for handle in reversed(entered):
            handle.__exit__(None, None, None)
    return len(streams[0]) if streams else 0


class ImuFiller:
    """Reusable ``sensor_msgs/Imu`` of one location, refilled per sample.

    Building a message object per sample costs ~9 µs, refilling ~1 µs; the
    publisher serialises the message before ``publish`` returns, so reuse is safe.
    """

    def __init__(self, frame_id: str, orientation_var: float, angular_velocity_var: float,
                 linear_acceleration_var: float):
        self.msg = Imu()
        self.msg.header.frame_id = frame_id
        self.set_covariances(orientation_var, angular_velocity_var, linear_acceleration_var)

    def set_covariances(self, orientation_var, angular_velocity_var, linear_acceleration_var):
        m = self.msg
        m.orientation_covariance = imu_covariance(orientation_var)
        m.angular_velocity_covariance = imu_covariance(angular_velocity_var)
        m.linear_acceleration_covariance = imu_covariance(linear_acceleration_var)

    def fill(self, stamp_ns: int, acc, angvel, quat) -> Imu:
        """Set stamp [ns], linear acceleration [m/s²], angular velocity [rad/s], quaternion (x, y, z, w)."""
        m = self.msg
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, NS)
        la, av, o = m.linear_acceleration, m.angular_velocity, m.orientation
        la.x, la.y, la.z = acc
        av.x, av.y, av.z = angvel
        o.x, o.y, o.z, o.w = quat
        return m


def joint_state_msg(names, stamp_ns: int, position, velocity, effort) -> JointState:
    """``sensor_msgs/JointState`` of all coordinates (lists of Python floats)."""
    msg = JointState(name=list(names), position=position, velocity=velocity, effort=effort)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NS)
    return msg


# Comfort scale class -> diagnostic level. ISO 2631-1 Annex C classes overlap;
# the worst class a value falls in decides.
_LEVELS = {
    "not uncomfortable": DiagnosticStatus.OK,
    "a little uncomfortable": DiagnosticStatus.OK,
    "fairly uncomfortable": DiagnosticStatus.WARN,
    "uncomfortable": DiagnosticStatus.WARN,
    "very uncomfortable": DiagnosticStatus.ERROR,
    "extremely uncomfortable": DiagnosticStatus.ERROR,
}


def comfort_level(classes) -> bytes:
    """Diagnostic level of comfort-scale classes: OK up to "a little
    uncomfortable", WARN for "fairly uncomfortable" / "uncomfortable", ERROR
    for "very" and "extremely uncomfortable"."""
    level = DiagnosticStatus.OK
    for c in classes:
        level = max(level, _LEVELS.get(c, DiagnosticStatus.STALE), key=lambda b: b[0])
    return level


def diagnostic_status(name: str, hardware_id: str, level: bytes, message: str, values: dict) -> DiagnosticStatus:
    """A DiagnosticStatus with ``values`` as KeyValue pairs (floats with 9 significant digits)."""
    kv = []
    for key, value in values.items():
        if isinstance(value, float):
            text = f"{value:.9g}"
        else:
            text = "" if value is None else str(value)
        kv.append(KeyValue(key=key, value=text))
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id, values=kv)



# Offset [B] of the acceleration 3-vector in the body of each accepted type
# (after the Header, which CDR aligns to 8 B counted from byte 4); the layout
# is the one crane_twin.bag.cdr documents, checked against rclpy's own
# deserialisation in test/test_nodes.py.
VECTOR_OFFSET = {
    "sensor_msgs/msg/Imu": 200,               # linear_acceleration
    "geometry_msgs/msg/AccelStamped": 0,      # accel.linear
    "geometry_msgs/msg/Vector3Stamped": 0,    # vector
}
_LE_TIME, _BE_TIME = struct.Struct("<iI"), struct.Struct(">iI")
_LE_U32, _BE_U32 = struct.Struct("<I"), struct.Struct(">I")
_LE_VEC, _BE_VEC = struct.Struct("<3d"), struct.Struct(">3d")


def cdr_stamped_vector(data: bytes, offset: int):
    """``(header.stamp [ns], (x, y, z))`` of a serialized Header-first message.

    A few struct reads instead of building the message object (whose three
    covariance arrays alone cost more than the whole decode).
    """
    le = data[1] == 1
    sec, nanosec = (_LE_TIME if le else _BE_TIME).unpack_from(data, 4)
    (length,) = (_LE_U32 if le else _BE_U32).unpack_from(data, 12)  # frame_id, NUL included
    body = 4 + ((12 + length + 7) & ~7)
    return sec * NS + nanosec, (_LE_VEC if le else _BE_VEC).unpack_from(data, body + offset)


def cdr_frame_id(data: bytes) -> str:
    """``header.frame_id`` of a serialized Header-first message (a uint32 length with the NUL at byte 12)."""
    (length,) = (_LE_U32 if data[1] == 1 else _BE_U32).unpack_from(data, 12)
    return bytes(data[16:16 + max(0, length - 1)]).decode("utf-8", errors="replace")
