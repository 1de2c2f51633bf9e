"""The paper's operating cycle (sec. 3.1, Fig. 3) as drive setpoint knots.

t = 0 load resting (hanging in equilibrium); from 2 s the jib lifts it; the
column slews, reaching 90° at 5 s and 180° at 9 s; the telescope retracts
from 5 s to its minimum length at 9 s; the jib lowers the load by 13 s. Every
motion is a rest-to-rest quintic (or, for the slew, two quintics joined at
the 90° knot with a chosen velocity and zero acceleration), so the setpoints
are acceleration-continuous. The empty-grab cases (E) run the same functions
in reverse order: q_E(t) = q_F(T - t), T = ``cycle.end_time``. Each motion's
drive function (its velocity profile's shape and a time scaling) is chosen by
``cycle.profile.<motion>`` (:mod:`crane_twin.drives`); the defaults are the
quintics above.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crane_twin.cases import parse_case
from crane_twin.constants import NS
from crane_twin.drives import shaped_knots
from crane_twin.setpoints import SetpointInterpolator, quintic_hermite

__all__ = ["DRIVE_NAMES", "DRIVE_JOINT_INDEX", "DriveTrajectory", "operating_cycle", "drive_setpoints"]

#: Driven joints (coordinate names of crane_twin.model.simulator.COORDINATE_NAMES).
DRIVE_NAMES = ("psi_c1", "psi_c2", "psi_c3", "z_c4", "psi_c7")
#: Index of each driven joint among the 7 crane joints (0-based).
DRIVE_JOINT_INDEX = (0, 1, 2, 3, 6)

# The paper's cycle ends at t = 13 s and its indices use t = 13 s; runs go a
# little further so the residual swing is seen (model_notes.md §3).
CYCLE_END_S = 13.0
RUN_DURATION_S = 14.0


@dataclass(frozen=True)
class DriveTrajectory:
    """Knots of a piecewise quintic drive trajectory.

    Attributes
    ----------
    joint_names : tuple of str
        Column order of the arrays (:data:`DRIVE_NAMES`).
    times_ns : int64 array (K,)
        Knot times [ns] from the start of the cycle.
    positions, velocities, accelerations : arrays (K, n_drives)
        Setpoint [rad | m], its rate [rad/s | m/s] and acceleration [rad/s² | m/s²].
    """

    joint_names: tuple
    times_ns: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray

    def interpolator(self) -> SetpointInterpolator:
        """A :class:`SetpointInterpolator` holding the first knot and following these knots from t = 0."""
        interp = SetpointInterpolator(self.joint_names, self.positions[0])
        interp.replace(0, self.times_ns, self.positions, self.velocities, self.accelerations)
        return interp


def _joint_knots(cyc):
    """Each drive's own knots: list of (t [s], pos, vel, acc), each motion under its drive function
    (``cycle.profile``, :mod:`crane_twin.drives`)."""
    slew0, slew1 = cyc["slew"]
    ts = cyc["slew_times"]
    lift, lower = cyc["lift_times"], cyc["lower_times"]
    jib0, jib1 = cyc["jib"]
    tel0, tel1 = cyc["telescope"]
    tt = cyc["telescope_times"]
    slew = [(ts[0], slew0, 0.0, 0.0), (ts[1], 0.5 * (slew0 + slew1), cyc["slew_mid_velocity"], 0.0),
            (ts[2], slew1, 0.0, 0.0)]
    return [
        shaped_knots(cyc, "slew", slew),
        [(0.0, cyc["boom"], 0.0, 0.0)],
        shaped_knots(cyc, "lift", [(lift[0], jib0, 0.0, 0.0), (lift[1], jib1, 0.0, 0.0)])
        + shaped_knots(cyc, "lower", [(lower[0], jib1, 0.0, 0.0), (lower[1], jib0, 0.0, 0.0)]),
        shaped_knots(cyc, "telescope", [(tt[0], tel0, 0.0, 0.0), (tt[1], tel1, 0.0, 0.0)]),
        [(0.0, cyc["rotator"], 0.0, 0.0)],
    ]


def _eval_joint(knots, t):
    """Position, velocity, acceleration of one drive's piecewise quintic at times t [s]."""
    kt = np.array([k[0] for k in knots])
    kp = np.array([k[1:] for k in knots])
    pos = np.empty_like(t)
    vel = np.zeros_like(t)
    acc = np.zeros_like(t)
    pos[t <= kt[0]] = kp[0, 0]
    pos[t >= kt[-1]] = kp[-1, 0]
    for i in range(len(kt) - 1):
        inside = (t > kt[i]) & (t < kt[i + 1])
        p, v, a = quintic_hermite(kt[i], kt[i + 1], *kp[i], *kp[i + 1], t[inside])
        pos[inside], vel[inside], acc[inside] = p, v, a
    for i in range(len(kt)):
        at = t == kt[i]
        pos[at], vel[at], acc[at] = kp[i]
    return pos, vel, acc


def operating_cycle(case, params) -> DriveTrajectory:
    """Drive trajectory knots of the paper's cycle for a load case.

    Parameters
    ----------
    case : str or LoadCase
        Load case; E cases run the cycle in reverse.
    params : CraneParameters
        Parameters (section ``cycle``).

    Returns
    -------
    DriveTrajectory
        Knots at the union of all drives' knot times, including 0 and
        ``cycle.end_time``; quintic Hermite interpolation of them reproduces
        each drive's profile exactly (a quintic is fixed by pos/vel/acc at its
        two ends, so splitting one at an intermediate knot changes nothing).
    """
    case = parse_case(case)
    cyc = params["cycle"]
    end = cyc["end_time"]
    per_joint = _joint_knots(cyc)
    times = sorted({0.0, end} | {k[0] for knots in per_joint for k in knots})
    # The knots are evaluated at their whole-ns times, the times they are sent with: an S-curve's
    # segment ends fall between ns, and values of the exact time at the rounded one would put a
    # step of up to 1e-3 rad/s² into a knot interval of a few ms.
    t = np.unique(np.rint(np.array(times) * NS)) / NS
    values = [_eval_joint(knots, t) for knots in per_joint]
    pos = np.stack([v[0] for v in values], axis=1)
    vel = np.stack([v[1] for v in values], axis=1)
    acc = np.stack([v[2] for v in values], axis=1)
    if not case.loaded:
        # Same functions in reverse order: q(t) -> q(T - t); velocity changes sign.
        t = end - t[::-1]
        pos, vel, acc = pos[::-1].copy(), -vel[::-1], acc[::-1].copy()
    times_ns = np.rint(t * NS).astype(np.int64)
    return DriveTrajectory(DRIVE_NAMES, times_ns, pos, vel + 0.0, acc)


def drive_setpoints(case, params, t_ns):
    """Setpoint positions and velocities of the cycle at times ``t_ns`` (int64 [ns])."""
    return operating_cycle(case, params).interpolator().sample(t_ns)
