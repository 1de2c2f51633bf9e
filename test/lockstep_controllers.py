"""Controllers for test/test_lockstep.py: the shipped example, and variants that keep or break lock-step.

    python test/lockstep_controllers.py MODE [--ros-args ...]

MODE is one of :data:`MODES`: ``example`` (crane_twin.examples.controller as
shipped), ``clock`` (the same answers stamped with ``get_clock().now()``
under ``use_sim_time``), and the faults ``silent`` (subscribes, never
answers), ``past`` (stamps 1 ms before the tick), ``nan`` (a NaN position
from t = 0.5 s on), ``unknown`` (a joint name that is no drive) and ``two``
(two answering nodes in one process).
"""
import math
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter

from crane_twin.examples.controller import ExampleController


class ClockStamped(ExampleController):
    def __init__(self):
        super().__init__(parameter_overrides=[Parameter("use_sim_time", value=True)])

    def answer(self, msg):
        out = super().answer(msg)
        out.header.stamp = self.get_clock().now().to_msg()
        return out


class Silent(ExampleController):
    def on_joint_states(self, msg):
        pass


class Past(ExampleController):
    def answer(self, msg):
        out = super().answer(msg)
        ns = out.header.stamp.sec * 1_000_000_000 + out.header.stamp.nanosec - 1_000_000
        out.header.stamp.sec, out.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        return out


class Nan(ExampleController):
    def answer(self, msg):
        out = super().answer(msg)
        if msg.header.stamp.nanosec >= 500_000_000:
            out.points[0].positions[1] = math.nan
        return out


class Unknown(ExampleController):
    def answer(self, msg):
        out = super().answer(msg)
        out.joint_names[4] = "psi_c9"
        return out


MODES = {"example": lambda: [ExampleController()], "clock": lambda: [ClockStamped()], "silent": lambda: [Silent()],
         "past": lambda: [Past()], "nan": lambda: [Nan()], "unknown": lambda: [Unknown()],
         "two": lambda: [ExampleController("controller_a"), ExampleController("controller_b")]}


def main():
    mode = sys.argv[1]
    rclpy.init(args=sys.argv[1:])
    nodes = MODES[mode]()
    executor = SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    print(f"controller {mode}: ready", flush=True)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
