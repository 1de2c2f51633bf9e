"""Example controller for the twin: it moves one drive and answers every joint state.

Copy this file to start a controller of your own; it needs rclpy and the
standard messages only. It works with the twin both ways:

- lock-step, reproducible: ``crane-twin run --without trajectory --lockstep``
  waits for the answer to each ``/crane/joint_states`` message before it
  integrates on, so the bag is the same on every run;
- real time: ``crane-twin run --without trajectory --real-time`` goes on
  at the wall clock's pace, and each answer replaces the drives' trajectory
  from its stamp on (ros2_control's joint trajectory controller semantics).

Run it with ``crane-twin-example-controller`` (or ``python -m
crane_twin.examples.controller``) on the twin's ROS domain, e.g.
``--ros-args -p joint:=psi_c2 -p distance:=0.1``. See docs/ros.md, "Lock-step".
"""
import math
import sys

import rclpy
from builtin_interfaces.msg import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

#: The twin's five drives; every answer names all of them.
DRIVES = ("psi_c1", "psi_c2", "psi_c3", "z_c4", "psi_c7")
#: Where the twin starts holding its drives in the F cases [rad | m] (the
#: cycle's first knot); the E cases start at [pi, 25 deg, 60 deg, 2.43 m, 0].
F_CASE_START = [0.0, math.radians(25.0), math.radians(60.0), 4.03, 0.0]
NS = 1_000_000_000
#: The longest the executor waits [s of wall time] before it looks whether a stop signal came.
STOP_CHECK_S = 0.2

# What the twin's drive_setpoints subscription and its recorder take:
# reliable, and transient-local so that the recorder keeps the answers too.
ANSWER_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def minimum_jerk(s):
    """Position, velocity and acceleration of a rest-to-rest move at phase s (0..1), per unit distance and time."""
    s = min(max(s, 0.0), 1.0)
    return (10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4, 60 * s - 180 * s**2 + 120 * s**3)


class ExampleController(Node):
    """Holds four drives and moves ``joint`` by ``distance`` from ``start_s`` on, in ``move_s``."""

    def __init__(self, name="example_controller", **kwargs):
        super().__init__(name, **kwargs)
        self.joint = self.declare_parameter("joint", "psi_c1").value             # the drive that moves
        self.distance = self.declare_parameter("distance", 0.3).value            # [rad | m]
        self.start_s = self.declare_parameter("start_s", 0.2).value              # [s of simulation time]
        self.move_s = self.declare_parameter("move_s", 1.0).value                # [s]
        self.horizon_s = self.declare_parameter("horizon_s", 0.05).value         # answer's point ahead [s]
        self.hold = list(self.declare_parameter("start_positions", F_CASE_START).value)  # [rad | m]
        if self.joint not in DRIVES or self.move_s <= 0 or self.horizon_s <= 0:
            raise ValueError(f"joint must be one of {DRIVES}, move_s and horizon_s > 0")
        self.pub = self.create_publisher(JointTrajectory, "/crane/drive_setpoints", ANSWER_QOS)
        self.create_subscription(JointState, "/crane/joint_states", self.on_joint_states, 10)
        self.checked = False

    def on_joint_states(self, msg):
        """Every joint state is a tick: answer it at once, with one trajectory."""
        if not self.checked:  # before commanding anything: is the twin where we think it is?
            self.check_start(msg)
        self.pub.publish(self.answer(msg))

    def check_start(self, msg):
        measured = dict(zip(msg.name, msg.position))
        for name, hold in zip(DRIVES, self.hold):
            # 0.05: the drives' static deflection under the crane's weight is ~0.01 rad.
            if abs(measured[name] - hold) > 0.05:
                raise ValueError(f"drive {name} is at {measured[name]:.3f}, not near {hold:.3f}: "
                                 "set start_positions to the twin's start (see F_CASE_START)")
        self.checked = True
        self.get_logger().info(f"twin found at its start; moving {self.joint} by {self.distance} "
                               f"from t = {self.start_s} s in {self.move_s} s")

    def answer(self, msg):
        """The trajectory answering the joint state ``msg``: one point ``horizon_s`` ahead on the move."""
        t = msg.header.stamp.sec + msg.header.stamp.nanosec / NS   # the tick [s of simulation time]
        p, v, a = minimum_jerk((t + self.horizon_s - self.start_s) / self.move_s)
        sec, nanosec = divmod(round(self.horizon_s * NS), NS)
        # effort: zeros, not empty (an empty float64[] is unreadable by the rosbags reader).
        point = JointTrajectoryPoint(positions=list(self.hold), velocities=[0.0] * 5, accelerations=[0.0] * 5,
                                     effort=[0.0] * 5, time_from_start=Duration(sec=sec, nanosec=nanosec))
        i = DRIVES.index(self.joint)
        point.positions[i] += self.distance * p
        point.velocities[i] = self.distance * v / self.move_s
        point.accelerations[i] = self.distance * a / self.move_s**2
        out = JointTrajectory(joint_names=list(DRIVES), points=[point])
        # Stamped with the tick: in lock-step that answers it (>= its stamp); in real
        # time the trajectory replaces the old one from the tick on. A controller with
        # use_sim_time may stamp self.get_clock().now().to_msg() instead: the twin
        # publishes /clock up to the tick before the joint state.
        out.header.stamp = msg.header.stamp
        return out


def main(args=None):
    rclpy.init(args=args)
    node, code = None, 0
    try:
        node = ExampleController()
        # rclpy.spin waits without a timeout, and a SIGINT or SIGTERM whose shutdown of the
        # context lands just after the executor looked at it would leave that wait unwoken:
        # a timer ends every wait within 0.2 s, so the shutdown is seen (a spin_once loop
        # with a timeout would too, but it builds an rcl timer for every wait).
        node.create_timer(STOP_CHECK_S, lambda: None)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as error:  # a bad parameter, or the twin is not where this controller starts
        print(f"example_controller: error: {error}", file=sys.stderr)
        code = 2
    except Exception:
        if rclpy.ok():
            raise  # a bug: keep its traceback
        # The signal shut the context down between two calls into rcl, which then refuse
        # with RCLError ("context is not valid"): a stop like the others, not a fault.
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
