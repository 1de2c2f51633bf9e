"""Drive setpoints from trajectory knots: piecewise quintic Hermite interpolation.

Between two knots with position, velocity and acceleration at both ends the
setpoint is the unique quintic matching all six values, so setpoints are
acceleration-continuous and a piecewise quintic given by its knots is
reproduced exactly. :class:`SetpointInterpolator` follows ros2_control's
joint trajectory controller when a new trajectory arrives: its points replace
everything of the old trajectory from ``start_ns`` on, and before the new
first point the setpoint runs from the current one.
"""
from __future__ import annotations

import numpy as np

from crane_twin import kernels

__all__ = ["SetpointInterpolator", "quintic_hermite"]


def quintic_hermite(t0, t1, p0, v0, a0, p1, v1, a1, t):
    """Evaluate the quintic Hermite segment on [t0, t1] at times ``t``.

    Parameters
    ----------
    t0, t1 : float or array
        Segment ends [s] (any consistent unit; velocities per that unit).
    p0, v0, a0, p1, v1, a1 : float or array
        Position, velocity, acceleration at both ends.
    t : float or array
        Evaluation times, broadcast against the other arguments.

    Returns
    -------
    (pos, vel, acc)
    """
    h = t1 - t0
    s = (t - t0) / h
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
    h1 = s - 6 * s3 + 8 * s4 - 3 * s5
    h2 = 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
    h3 = 10 * s3 - 15 * s4 + 6 * s5
    h4 = -4 * s3 + 7 * s4 - 3 * s5
    h5 = 0.5 * (s3 - 2 * s4 + s5)
    d0 = -30 * s2 + 60 * s3 - 30 * s4
    d1 = 1 - 18 * s2 + 32 * s3 - 15 * s4
    d2 = 0.5 * (2 * s - 9 * s2 + 12 * s3 - 5 * s4)
    d4 = -12 * s2 + 28 * s3 - 15 * s4
    d5 = 0.5 * (3 * s2 - 8 * s3 + 5 * s4)
    e0 = -60 * s + 180 * s2 - 120 * s3
    e1 = -36 * s + 96 * s2 - 60 * s3
    e2 = 0.5 * (2 - 18 * s + 36 * s2 - 20 * s3)
    e4 = -24 * s + 84 * s2 - 60 * s3
    e5 = 0.5 * (6 * s - 24 * s2 + 20 * s3)
    pos = h0 * p0 + h1 * h * v0 + h2 * h * h * a0 + h3 * p1 + h4 * h * v1 + h5 * h * h * a1
    vel = (d0 * p0 - d0 * p1) / h + d1 * v0 + d2 * h * a0 + d4 * v1 + d5 * h * a1
    acc = (e0 * p0 - e0 * p1) / (h * h) + (e1 * v0 + e4 * v1) / h + e2 * a0 + e5 * a1
    return pos, vel, acc


class SetpointInterpolator:
    """Drive setpoints at arbitrary int64 nanosecond times from trajectory knots.

    Parameters
    ----------
    joint_names : sequence of str
        Names of the driven joints, the column order of every array.
    hold_positions : array (n_drives,)
        Setpoint held while no trajectory was ever given [rad | m].
    """

    def __init__(self, joint_names, hold_positions):
        self.joint_names = tuple(joint_names)
        hold = np.asarray(hold_positions, dtype=float).reshape(len(self.joint_names))
        # Knots: one row per time; a single knot means "hold".
        self._t = np.zeros(1, dtype=np.int64)
        self._p = hold[None, :].copy()
        self._v = np.zeros_like(self._p)
        self._a = np.zeros_like(self._p)

    @property
    def knots(self):
        """Current knots ``(times_ns, positions, velocities, accelerations)`` (copies)."""
        return self._t.copy(), self._p.copy(), self._v.copy(), self._a.copy()

    def _evaluate(self, t_ns):
        t_ns = np.ascontiguousarray(t_ns, dtype=np.int64).reshape(-1)
        n = len(self.joint_names)
        pos = np.empty((t_ns.size, n))
        vel = np.empty((t_ns.size, n))
        acc = np.empty((t_ns.size, n))
        kernels.evaluate_knots(self._t, self._p, self._v, self._a, t_ns, pos, vel, acc)
        return pos, vel, acc

    def sample(self, t_ns):
        """Setpoint position [rad | m] and velocity [rad/s | m/s] at times ``t_ns``.

        Parameters
        ----------
        t_ns : int64 array (m,)
            Simulation times [ns].

        Returns
        -------
        pos, vel : arrays (m, n_drives)
        """
        pos, vel, _ = self._evaluate(t_ns)
        return pos, vel

    def sample_acceleration(self, t_ns):
        """Setpoint acceleration [rad/s² | m/s²] at times ``t_ns``, shape (m, n_drives)."""
        return self._evaluate(t_ns)[2]

    def replace(self, start_ns, times_ns, positions, velocities=None, accelerations=None):
        """Replace the trajectory from ``start_ns`` on by new knots.

        Parameters
        ----------
        start_ns : int
            Time from which the new trajectory takes over [ns] (the message stamp).
        times_ns : int64 array (K,)
            Absolute knot times [ns], increasing. Points before ``start_ns`` are dropped.
        positions, velocities, accelerations : arrays (K, n_drives)
            Knot values; missing velocities / accelerations are zero.
        """
        n = len(self.joint_names)
        times = np.asarray(times_ns, dtype=np.int64).reshape(-1)
        pos = np.asarray(positions, dtype=float).reshape(times.size, n)
        vel = np.zeros_like(pos) if velocities is None else np.asarray(velocities, dtype=float).reshape(times.size, n)
        acc = np.zeros_like(pos) if accelerations is None else np.asarray(accelerations, dtype=float).reshape(times.size, n)
        if times.size and np.any(np.diff(times) <= 0):
            raise ValueError("trajectory knot times must be strictly increasing")
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)) and np.all(np.isfinite(acc))):
            raise ValueError("trajectory knots must be finite")
        start_ns = int(start_ns)
        keep_new = times >= start_ns
        times, pos, vel, acc = times[keep_new], pos[keep_new], vel[keep_new], acc[keep_new]
        if times.size == 0:
            return
        old = self._t < start_ns
        if times[0] > start_ns:
            # The new trajectory starts from the current setpoint at start_ns.
            p0, v0, a0 = self._evaluate(np.array([start_ns], dtype=np.int64))
            if self._t.size == 1 and self._t[0] >= start_ns:
                v0[:], a0[:] = 0.0, 0.0  # pure hold
            head_t = np.concatenate([self._t[old], [start_ns]])
            head_p = np.concatenate([self._p[old], p0])
            head_v = np.concatenate([self._v[old], v0])
            head_a = np.concatenate([self._a[old], a0])
        else:
            head_t, head_p, head_v, head_a = self._t[old], self._p[old], self._v[old], self._a[old]
        self._t = np.concatenate([head_t, times])
        self._p = np.concatenate([head_p, pos])
        self._v = np.concatenate([head_v, vel])
        self._a = np.concatenate([head_a, acc])
