"""Trajectory node: the paper's operating cycle for one case, as one JointTrajectory, ahead of time.

It publishes (once the domain guard has settled, :mod:`crane_twin.nodes.guard`) exactly the knots of
:func:`crane_twin.cycle.operating_cycle`
(positions, velocities and accelerations, ``time_from_start`` in exact
nanoseconds) once, on ``/crane/drive_setpoints`` with reliable,
transient-local QoS, so a simulator started before or after it receives the
whole cycle before integrating and never waits on it mid-run. A zero
``header.stamp`` (the default ``start_time_s: 0``) means "start on receipt",
which for a waiting simulator is t = 0, as in ``crane-twin simulate``.
"""
from __future__ import annotations

from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from crane_twin.cases import CASE_NAMES, DEFAULT_CASE, parse_case
from crane_twin.cycle import operating_cycle
from crane_twin.nodes.convert import NS, trajectory_msg
from crane_twin.nodes.guard import declare_guard
from crane_twin.nodes.params import ParameterSet, check_choice
from crane_twin.nodes.qos import SETPOINT_QOS, overridable
from crane_twin.nodes.runtime import reject_undeclared_parameters

__all__ = ["TrajectoryNode", "main"]


class TrajectoryNode(Node):
    """Publishes the operating cycle of ``case`` once, latched."""

    def __init__(self, **kwargs):
        super().__init__("trajectory", **kwargs)
        ps = ParameterSet(self)
        self.case = ps.declare("case", DEFAULT_CASE, "load case Dx-Fy-dz-L (see `crane-twin cases`)",
                               check=lambda n, v: check_choice(n, v, CASE_NAMES))
        self.crane_config = ps.declare("crane_config", "", "crane parameter file; empty: config/crane.yaml")
        self.start_time_s = ps.declare("start_time_s", 0.0, "header.stamp of the trajectory [s of "
                                       "simulation time]; 0: start on receipt", float_range=(0.0, 1e6))
        self.guard = declare_guard(self, ps, ["/crane/drive_setpoints"])
        reject_undeclared_parameters(self)
        from crane_twin.model.parameters import load_parameters
        cycle = operating_cycle(parse_case(self.case), load_parameters(self.crane_config or None))
        self.pub = self.create_publisher(JointTrajectory, "/crane/drive_setpoints", SETPOINT_QOS,
                                         qos_overriding_options=overridable())
        self.msg = trajectory_msg(cycle.joint_names, cycle.times_ns, cycle.positions, cycle.velocities,
                                  cycle.accelerations, stamp_ns=int(round(self.start_time_s * NS)))
        self._cycle_s = cycle.times_ns[-1] / NS
        # Latched, so a later publication loses nothing; held until the domain
        # guard has settled, so that a second run's simulator never takes it.
        self._publisher = self.create_timer(0.05, self._publish_once,
                                            clock=RosClock(clock_type=ClockType.STEADY_TIME))

    def _publish_once(self):
        if not self.guard.ready:
            return
        self._publisher.cancel()
        self.pub.publish(self.msg)
        self.get_logger().info(f"published the {self.case} cycle: {len(self.msg.points)} knots, "
                               f"{self._cycle_s:g} s, joints {[p for p in self.msg.joint_names]}")


def main(args=None):
    from crane_twin.nodes.runtime import run_node
    raise SystemExit(run_node(TrajectoryNode, "trajectory", args))


if __name__ == "__main__":
    main()
