"""QoS profiles of the twin's streams, chosen per stream.

- Recorded streams (``/clock``, joint states, Imu, weighted accelerations,
  comfort diagnostics): reliable, keep-all, volatile. Nothing is dropped by
  the middleware; the simulator's flow control (:mod:`crane_twin.nodes.flow`)
  bounds how far it may run ahead of its slowest consumer, so the keep-all
  histories stay short.
- Latched messages (the drive trajectory, the final comfort report, progress
  acknowledgements): reliable, transient-local, keep-last 1, so a node that
  starts later still receives the last one.

Every publisher is created with ``QoSOverridingOptions.with_default_policies()``,
so each policy can be overridden per topic from a parameter file, e.g.
``qos_overrides./crane/seat/imu.publisher.depth: 100`` (rclpy's standard
mechanism). Best-effort overrides defeat the no-loss guarantee.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions

__all__ = ["STREAM_QOS", "LATCHED_QOS", "PROGRESS_QOS", "SETPOINT_QOS", "overridable"]

#: Recorded streams: reliable, keep-all (depth is ignored for keep-all).
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: Latched single messages (final report).
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Progress acknowledgements of consumers (latched: the simulator may start later).
PROGRESS_QOS = LATCHED_QOS
#: Drive setpoints: reliable, transient-local, the last 10 trajectories kept
#: so that a simulator started late still receives the whole cycle.
SETPOINT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)


def overridable():
    """QoS overriding options letting a parameter file change any policy of a publisher."""
    return QoSOverridingOptions.with_default_policies()
