"""What the simulator publishes for viewers: robot model, TF and markers.

- ``/robot_description`` (std_msgs/String, the URDF of the run's parameters
  and case), once, reliable and transient local with depth 1, as
  robot_state_publisher latches it;
- ``/tf`` (one TFMessage of the moving edges per joint-state sample) and
  ``/tf_static`` (once, latched), where ``tf2_msgs`` is importable (a full ROS
  install): serialized by :class:`crane_twin.view.tf.TfSource` and published
  raw. In a pip-only set-up nothing can publish them; the recorder then
  writes them into the bag from the joint states, and the viewer computes
  them for Foxglove the same way;
- ``/crane/markers`` (visualization_msgs/MarkerArray) at ``markers_rate_hz``
  of simulation time: per measurement point a sphere at the point and an
  arrow of its current acceleration (ISO axes = the point's frame axes,
  ``marker_scale`` metres per m/s²), all in the points' own frames
  ``crane/<location>``.

Cost on the simulator's stepping thread, measured on this 2-core machine
(CPU time of the calling thread, 2 s of blocks, load average ~12): markers
as pre-serialized bytes patched and published raw (:class:`MarkerTemplate`)
~0.7 ms of CPU per simulated second at 30 Hz (~25 µs each), 100 Hz TF serialized by TfSource and published raw ~20 ms per
simulated second where tf2_msgs exists.
"""
from __future__ import annotations

import struct

from geometry_msgs.msg import Point
from rclpy.serialization import serialize_message
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from crane_twin.nodes.convert import NS
from crane_twin.nodes.qos import LATCHED_QOS, STREAM_QOS, overridable
from crane_twin.robot.frames import POINT_FRAMES
from crane_twin.view.tf import TF_STATIC_TOPIC, TF_TOPIC, TfSource, tf2_msgs_available

__all__ = ["TwinVisuals", "MARKERS_TOPIC", "ROBOT_DESCRIPTION_TOPIC", "marker_array"]

MARKERS_TOPIC = "/crane/markers"
ROBOT_DESCRIPTION_TOPIC = "/robot_description"
#: Colour of each point's markers (r, g, b).
COLORS = {"seat_mount": (0.9, 0.5, 0.1), "seat": (0.1, 0.6, 0.9), "backrest": (0.2, 0.8, 0.3),
          "feet": (0.8, 0.2, 0.6)}


def marker_array(locations) -> MarkerArray:
    """The MarkerArray the simulator refills: per location a sphere (id 2k) and an arrow (id 2k + 1)."""
    markers = []
    for k, loc in enumerate(locations):
        color = ColorRGBA(r=COLORS.get(loc, (0.7, 0.7, 0.7))[0], g=COLORS.get(loc, (0.7, 0.7, 0.7))[1],
                          b=COLORS.get(loc, (0.7, 0.7, 0.7))[2], a=1.0)
        sphere = Marker(ns="crane/points", id=2 * k, type=Marker.SPHERE, action=Marker.ADD, color=color)
        sphere.header.frame_id = POINT_FRAMES[loc][0]
        sphere.pose.orientation.w = 1.0
        sphere.scale.x = sphere.scale.y = sphere.scale.z = 0.08
        arrow = Marker(ns="crane/acceleration", id=2 * k + 1, type=Marker.ARROW, action=Marker.ADD, color=color)
        arrow.header.frame_id = POINT_FRAMES[loc][0]
        arrow.pose.orientation.w = 1.0
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.02, 0.05, 0.06  # shaft, head diameter, head length [m]
        arrow.points = [Point(), Point()]
        markers += [sphere, arrow]
    return MarkerArray(markers=markers)


class MarkerTemplate:
    """A MarkerArray serialized once, whose stamps and arrow tips are then patched in the bytes.

    Publishing the message object made rclpy convert eight markers field by
    field every time (~0.4 ms of CPU, 12 ms per simulated second at 30 Hz);
    patching 8 stamps and 4 tips into a copy of the bytes and publishing them
    raw costs ~0.05 ms. The offsets are found by serializing once with
    sentinel values (distinct stamps and tips) and locating each in the bytes,
    so they are rmw's own layout, not ours.
    """

    def __init__(self, locations):
        array = marker_array(locations)
        stamps = []
        for i, m in enumerate(array.markers):
            m.header.stamp.sec, m.header.stamp.nanosec = 1_900_000_000 + i, 999_000_000 + i
            stamps.append(struct.pack("<iI", m.header.stamp.sec, m.header.stamp.nanosec))
        tips = []
        for k in range(len(locations)):
            tip = array.markers[2 * k + 1].points[1]
            tip.x, tip.y, tip.z = 1e300 + k * 1e285, -1e300 - k * 1e285, 3e299 + k * 1e285
            tips.append(struct.pack("<3d", tip.x, tip.y, tip.z))
        data = serialize_message(array)
        if data[1] != 1:  # pragma: no cover - rmw_fastrtps serializes little endian on every platform we target
            raise RuntimeError("MarkerArray template: expected little-endian CDR")
        self.template = bytearray(data)
        self._stamp_at = [self._find(data, b) for b in stamps]
        self._tip_at = [self._find(data, b) for b in tips]

    @staticmethod
    def _find(data, pattern):
        at = data.find(pattern)
        if at < 0 or data.find(pattern, at + 1) >= 0:  # pragma: no cover - sentinels are unique by construction
            raise RuntimeError("MarkerArray template: a sentinel value is missing or repeated")
        return at

    def fill(self, stamp_ns, tips) -> bytes:
        """The serialized array at ``stamp_ns`` [ns] with arrow tips ``tips`` [(x, y, z)] [m], one per location."""
        buf = self.template
        stamp = struct.pack("<iI", *divmod(int(stamp_ns), NS))
        for at in self._stamp_at:
            buf[at:at + 8] = stamp
        for at, tip in zip(self._tip_at, tips):
            struct.pack_into("<3d", buf, at, *tip)
        return bytes(buf)


class TwinVisuals:
    """The simulator's viewer topics (see the module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
        The simulator.
    params : CraneParameters
    case : str
    locations : sequence of str
        The measurement points, in the order of the stream's accelerations.
    markers_rate_hz : float
        Marker rate [Hz of simulation time]; 0: no markers.
    marker_scale : float
        Arrow length per acceleration [m per m/s²].
    """

    def __init__(self, node, params, case, locations, markers_rate_hz=30.0, marker_scale=0.2):
        self.node = node
        self.locations = tuple(locations)
        self.scale = float(marker_scale)
        self.published = {"markers": 0, "tf": 0}
        self._description = node.create_publisher(String, ROBOT_DESCRIPTION_TOPIC, LATCHED_QOS)
        self._description.publish(String(data=self._urdf(params, case)))
        self._tf = self._tf_static = None
        self.source = None
        if tf2_msgs_available():
            from rclpy.qos import QoSProfile
            from tf2_msgs.msg import TFMessage

            from crane_twin.nodes.tfrecord import TF_QOS_DICT
            self.source = TfSource(params, case)
            self._tf_static = node.create_publisher(TFMessage, TF_STATIC_TOPIC, LATCHED_QOS)
            self._tf = node.create_publisher(TFMessage, TF_TOPIC, QoSProfile(depth=TF_QOS_DICT["depth"]),
                                             qos_overriding_options=overridable())
            self._tf_static.publish(self.source.static_message(0))
        self._markers = None
        if markers_rate_hz > 0:
            # Recorded like the other streams: reliable keep-all, throttled by the flow control.
            self._markers = node.create_publisher(MarkerArray, MARKERS_TOPIC, STREAM_QOS,
                                                  qos_overriding_options=overridable())
            self._array = MarkerTemplate(self.locations)
            self._period_ns = int(round(NS / markers_rate_hz))
            self._next_ns = 0

    @property
    def streams(self) -> list:
        """The stream publishers whose matching the simulator awaits before its first block."""
        return [p for p in (self._markers, self._tf) if p is not None]

    @staticmethod
    def _urdf(params, case) -> str:
        from crane_twin.robot.urdf import urdf_xml
        return urdf_xml(params, case)

    def publish(self, block) -> None:
        """Markers and TF of one :class:`crane_twin.runtime.pipeline.StreamBlock`."""
        if self._tf is not None and len(block.joint_time_ns):
            for data in self.source.moving_messages(block.joint_time_ns, block.q):
                self._tf.publish(data)
            self.published["tf"] += len(block.joint_time_ns)
        if self._markers is None or not len(block.accel_time_ns) or block.accel_time_ns[-1] < self._next_ns:
            return
        times = block.accel_time_ns.tolist()
        for i, t in enumerate(times):
            if t >= self._next_ns:
                self._publish_markers(t, {loc: block.acceleration[loc][i] for loc in self.locations})
                self._next_ns = (t // self._period_ns + 1) * self._period_ns

    def _publish_markers(self, stamp_ns, acceleration) -> None:
        scale = self.scale
        tips = [(float(a[0]) * scale, float(a[1]) * scale, float(a[2]) * scale)
                for a in (acceleration[loc] for loc in self.locations)]
        self._markers.publish(self._array.fill(stamp_ns, tips))
        self.published["markers"] += 1
