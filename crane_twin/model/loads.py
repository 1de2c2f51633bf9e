"""Component loads of a run: the joint reactions' derived signals and the support forces.

The kernel gives, at every step, the wrench each crane link (c,i) receives
from link (c,i-1) at its joint (frame (c,i)'s origin, frame (c,i) axes:
``reaction_force`` [N], ``reaction_moment`` [N·m]); z of frame (c,i) is the
joint's axis (the URDF convention of :mod:`crane_twin.robot.frames`), so

- the force magnitude |F| is what the joint's pin and bearing carry, and
- the bending moment |M_xy| = sqrt(M_x^2 + M_y^2) is the moment about the
  two axes normal to the joint axis, which the link's structure at the joint
  carries (M_z is the drive's torque and friction).

The base and seat support forces are not kernel outputs: they follow from
the state through the paper-form spring-damper deflections of
:class:`crane_twin.model.reference.ReferenceModel` (numpy), sample by sample.

The loads stream's rate, :data:`LOADS_DECIMATION` (10 kHz / 50 = 200 Hz),
comes from the load spectra (benchmarks/loads_spectrum.py, docs/model.md
"Component loads"): the share of each joint's |F| and |M_xy| variance above
its 100 Hz Nyquist frequency.
"""
from __future__ import annotations

import numpy as np

from crane_twin.model.reference import ReferenceModel

__all__ = ["LOADS_DECIMATION", "force_magnitude", "bending_moment", "support_force_history"]

#: 10 kHz step rate / 50 = 200 Hz for the loads stream (module docstring).
LOADS_DECIMATION = 50


def force_magnitude(force):
    """|F| [N] of ``force`` (..., 3)."""
    return np.linalg.norm(np.asarray(force, float), axis=-1)


def bending_moment(moment):
    """|M_xy| [N·m] of ``moment`` (..., 3) in a joint frame: the moment about the two axes normal to z."""
    moment = np.asarray(moment, float)
    return np.hypot(moment[..., 0], moment[..., 1])


def support_force_history(arrays, q, qd):
    """Base and seat support forces along a recorded state.

    Parameters
    ----------
    arrays : ModelArrays
        The run's numeric model (``Simulator(...).arrays``).
    q, qd : (n, 19)
        Coordinates [m | rad] and rates.

    Returns
    -------
    base : (n, 8, 3)
        Force of each base support on the base [N], world axes (Table 1 order).
    seat : (n, 4, 3)
        Force of each seat support on the seat [N], world axes (Table 2 order).
    """
    model = ReferenceModel(arrays)
    q = np.asarray(q, float).reshape(-1, 19)
    qd = np.asarray(qd, float).reshape(-1, 19)
    base, seat = np.empty((q.shape[0], 8, 3)), np.empty((q.shape[0], 4, 3))
    for k in range(q.shape[0]):
        base[k], seat[k] = model.support_point_forces(q[k], qd[k])
    return base, seat
