"""The simulator node's numerics, block by block: setpoints -> RK4 -> decimated streams.

numpy only (no rclpy), so that it can be tested against
:func:`crane_twin.model.simulator.simulate` without a ROS graph. It uses the
very pieces ``simulate`` uses, in the same arrangement (the same
interpolator, :meth:`Simulator.advance`'s integration, the same anti-alias
filter over the 24 acceleration-rate channels and over the joint channels,
orientation sampled at the decimated instants); the decimators' output does
not depend on the block sizes, which is why the ROS run equals the
in-process run. The loads stream (``/crane/loads/<joint>``: each crane
link's wrench at its joint, in its own frame) has a decimator of its own at
:data:`crane_twin.model.loads.LOADS_DECIMATION`, as ``simulate``'s.

The integration and the three decimators run in one call of the compiled
core per block (``crane_twin/model/core/stream.hpp``): in real time the
node's 2 ms blocks made the numpy glue around the kernel (concatenations,
three decimator calls, views) cost about a fifth of the pacing thread's
CPU, measured in the node (docs/ros.md, "Acknowledged every 3 s"). Its filter is
:class:`crane_twin.model.decimation.Decimator`'s, bit for bit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crane_twin import kernels
from crane_twin.cycle import DRIVE_JOINT_INDEX, DRIVE_NAMES
from crane_twin.model.decimation import antialias_design
from crane_twin.model.loads import LOADS_DECIMATION
from crane_twin.model.simulator import COORDINATE_NAMES, DT_NS, LOCATIONS, Simulator
from crane_twin.runtime.rates import STEP_RATE_HZ, allowed_rates
from crane_twin.setpoints import SetpointInterpolator

__all__ = ["STEP_RATE_HZ", "StreamBlock", "TwinStream", "allowed_rates", "effort_columns"]

#: Column of each drive among the 19 coordinates (the 6 base coordinates come first); the
#: compiled core's ``6 + DRIVEN[i]`` (model.hpp), which the tests hold to this.
effort_columns = tuple(6 + j for j in DRIVE_JOINT_INDEX)


@dataclass
class StreamBlock:
    """Decimated outputs of one block of steps.

    Attributes
    ----------
    end_ns : int
        Simulation time at the end of the block [ns].
    accel_time_ns : int64 (m,)
        Times of the acceleration-rate samples [ns].
    acceleration, angular_velocity : {location: (m, 3)}
        ISO 2631-1-axis acceleration [m/s²] and carrying-body angular
        velocity [rad/s], anti-aliased.
    orientation : {location: (m, 4)}
        Carrying-body quaternion (x, y, z, w), sampled.
    joint_time_ns : int64 (k,)
        Times of the joint-rate samples [ns].
    q, qd : (k, 19)
        Generalised coordinates [m | rad] and rates, anti-aliased.
    effort : (k, 19)
        Drive effort [N·m | N] on the driven coordinates, 0 on the others.
    loads_time_ns : int64 (l,)
        Times of the loads-rate samples [ns].
    force, moment : (l, 7, 3)
        Force [N] and moment [N·m] each crane link receives at its joint, in
        the link's frame (joints ``psi_c1`` .. ``psi_c7``, frames
        :data:`crane_twin.robot.frames.JOINT_LINK_FRAMES`), anti-aliased.
    """

    end_ns: int
    accel_time_ns: np.ndarray
    acceleration: dict
    angular_velocity: dict
    orientation: dict
    joint_time_ns: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    effort: np.ndarray
    loads_time_ns: np.ndarray
    force: np.ndarray
    moment: np.ndarray


class TwinStream:
    """The crane of one case, advanced block by block, with decimated outputs.

    Parameters
    ----------
    params : CraneParameters
    case : str or LoadCase
    accel_decimation, joint_decimation, loads_decimation : int
        Divisors of the 10 kHz step rate for the Imu, joint-state and loads streams.
    """

    def __init__(self, params, case, accel_decimation=10, joint_decimation=100, loads_decimation=LOADS_DECIMATION):
        self.sim = Simulator(params, case)
        self.accel_decimation = int(accel_decimation)
        self.joint_decimation = int(joint_decimation)
        self.loads_decimation = int(loads_decimation)
        # Holds the cycle's first knot until a trajectory arrives, like simulate's.
        self.interpolator = SetpointInterpolator(DRIVE_NAMES, self.sim.hold_positions())
        # One decimator over the 24 acceleration-rate channels, one over q, qd and the drive efforts
        # (the same filter per channel as simulate's joint decimator: channels are filtered
        # independently), one over the loads (force then moment, joint by joint, x y z); in the
        # compiled core with the integration, a call per block (crane_twin/model/core/stream.hpp).
        self._streams = kernels.StreamBlocks(*antialias_design(self.accel_decimation), self.accel_decimation,
                                             *antialias_design(self.joint_decimation), self.joint_decimation,
                                             *antialias_design(self.loads_decimation), self.loads_decimation)

    @property
    def time_ns(self) -> int:
        """Simulation time [ns] (end of the last completed step)."""
        return self.sim.time_ns

    @property
    def steps(self) -> int:
        """RK4 steps integrated so far."""
        return self.sim.time_ns // DT_NS

    coordinate_names = COORDINATE_NAMES
    drive_names = DRIVE_NAMES
    locations = LOCATIONS

    def replace(self, start_ns, times_ns, positions, velocities=None, accelerations=None):
        """New drive knots from ``start_ns`` on (ros2_control semantics), see
        :meth:`crane_twin.setpoints.SetpointInterpolator.replace`."""
        self.interpolator.replace(start_ns, times_ns, positions, velocities, accelerations)

    def advance(self, n: int) -> StreamBlock:
        """Integrate ``n`` steps of 0.1 ms and return the decimated outputs.

        Raises
        ------
        SimulationDiverged
            On a non-finite or runaway state.
        """
        n = int(n)
        sim = self.sim
        done = self.steps
        t = sim.time_ns + (DT_NS // 2) * np.arange(2 * n + 1, dtype=np.int64)
        pos, vel = self.interpolator.sample(t)
        acc, quat, joint, effort, loads = sim._advance_streams(pos, vel, self._streams)
        return StreamBlock(
            end_ns=sim.time_ns, accel_time_ns=_sample_times(done, len(acc), self.accel_decimation),
            acceleration={loc: acc[:, 3 * i:3 * i + 3] for i, loc in enumerate(LOCATIONS)},
            angular_velocity={loc: acc[:, 12 + 3 * i:15 + 3 * i] for i, loc in enumerate(LOCATIONS)},
            orientation={loc: quat[:, i] for i, loc in enumerate(LOCATIONS)},
            joint_time_ns=_sample_times(done, len(joint), self.joint_decimation), q=joint[:, :19], qd=joint[:, 19:],
            effort=effort, loads_time_ns=_sample_times(done, len(loads), self.loads_decimation),
            force=loads[:, :21].reshape(-1, 7, 3), moment=loads[:, 21:].reshape(-1, 7, 3),
        )


def _sample_times(done_steps: int, count: int, decimation: int) -> np.ndarray:
    """Times [ns] of the ``count`` decimated samples that follow ``done_steps`` steps.

    Sample k (from 1) of a stream decimated by ``decimation`` is the step
    k * decimation, so ``done_steps // decimation`` of them came before.
    """
    first = done_steps // decimation + 1
    return DT_NS * decimation * np.arange(first, first + count, dtype=np.int64)
