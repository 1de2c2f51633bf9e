"""Pack validated parameters and a load case into the compiled core's tables.

Layouts (what :class:`crane_twin.kernels.Model` reads; names in ``core/model.hpp``):

bodies (9, 13)   mass, com (3, body frame), inertia about com (3x3, body frame);
                 rows: base, links 1..7, seat
lengths (4,)     l(c,1), l(c,2), l(c,5), l(c,6)
bsup (8, 12)     base point (base frame), ground anchor (world), stiffness xyz, damping xyz
ssup (4, 12)     seat point (seat frame), column point (column frame), stiffness xyz, damping xyz
drv (7, 3)       driven flag, stiffness, damping per crane joint
fric (7, 13)     enabled, sigma0, sigma1, sigma2, mu_k, mu_s, v_S, radius, axial factor, span,
                 pre-sliding stiffness cap (coefficient reading), and for the telescope
                 (row 3) the front pad's distance from the jib pivot and the telescope length
pts (4, 4)       carrier (0 column, 1 seat), point (3, carrier frame)
misc (4,)        g, reading (0 coefficient, 1 force), loop tolerance, max loop iterations
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from crane_twin import kernels
from crane_twin.cases import parse_case
from crane_twin.constants import LOCATIONS

__all__ = ["ModelArrays", "build_arrays", "link7_inertia", "LINK_NAMES", "POINT_CARRIER"]

LINK_NAMES = ("column", "boom", "jib", "telescope", "hanger", "rotator", "grapple")
#: Carrier body of each output point: 0 = column (c,1), 1 = seat.
POINT_CARRIER = {"seat_mount": 0, "seat": 1, "backrest": 1, "feet": 0}
DRIVEN_JOINTS = (0, 1, 2, 3, 6)
#: Friction-loop tolerance (relative change of the friction forces) and iteration cap.
LOOP_TOL = 1e-6
LOOP_MAXIT = 20


@dataclass(frozen=True)
class ModelArrays:
    """The numeric model of one load case (layouts in the module docstring)."""

    bodies: np.ndarray
    lengths: np.ndarray
    bsup: np.ndarray
    ssup: np.ndarray
    drv: np.ndarray
    fric: np.ndarray
    pts: np.ndarray
    misc: np.ndarray
    base_height: float

    def model(self, supports=True) -> kernels.Model:
        """The compiled core's Model of these arrays; without ``supports``, no base or seat spring-dampers."""
        bsup, ssup = (self.bsup, self.ssup) if supports else (self.bsup[:0], self.ssup[:0])
        return kernels.Model(self.bodies, self.lengths, bsup, ssup, self.drv, self.fric, self.pts, self.misc)

    def variant(self, *, friction=True, damping=True):
        """Copy with friction and/or all damping (supports, seat, drives) switched off."""
        fric = self.fric.copy()
        bsup, ssup, drv = self.bsup.copy(), self.ssup.copy(), self.drv.copy()
        if not friction:
            fric[:, 0] = 0.0
        if not damping:
            bsup[:, 9:12] = 0.0
            ssup[:, 9:12] = 0.0
            drv[:, 2] = 0.0
        return replace(self, fric=fric, bsup=bsup, ssup=ssup, drv=drv)


def _row(mass, com, inertia):
    return np.concatenate([[mass], np.asarray(com, float), np.asarray(inertia, float).reshape(9)])


def link7_inertia(params, case):
    """Mass [kg], CoM [m] (frame (c,7)) and inertia about the CoM [kg·m²] of grapple plus load.

    The log is a solid cylinder along x(c,7), its CoM at (d, 0, com_depth)
    with d the case's offset; empty cases (E) carry the grapple alone.
    """
    case = parse_case(case)
    grapple = params["links"]["grapple"]
    m_g, c_g, i_g = grapple["mass"], grapple["com"], grapple["inertia"]
    if not case.loaded:
        return m_g, c_g.copy(), i_g.copy()
    load = params["load"]
    m_l = load["mass"]
    r = 0.5 * load["diameter"]
    length = load["length"]
    c_l = np.array([case.offset_m, 0.0, load["com_depth"]])
    i_l = np.diag([0.5 * m_l * r * r, m_l * (3 * r * r + length ** 2) / 12, m_l * (3 * r * r + length ** 2) / 12])
    m = m_g + m_l
    c = (m_g * c_g + m_l * c_l) / m
    inertia = np.zeros((3, 3))
    for mi, ci, ii in ((m_g, c_g, i_g), (m_l, c_l, i_l)):
        d = ci - c
        inertia += ii + mi * (d @ d * np.eye(3) - np.outer(d, d))  # parallel-axis theorem
    return m, c, inertia


def build_arrays(params, case) -> ModelArrays:
    """Numeric arrays of the model for ``case`` (seat damping, friction set, load, offset)."""
    case = parse_case(case)
    bodies = np.zeros((9, 13))
    base = params["base"]
    bodies[0] = _row(base["mass"], base["com"], base["inertia"])
    for i, name in enumerate(LINK_NAMES[:-1]):
        link = params["links"][name]
        bodies[1 + i] = _row(link["mass"], link["com"], link["inertia"])
    bodies[7] = _row(*link7_inertia(params, case))
    seat = params["seat"]
    bodies[8] = _row(seat["mass"], seat["com"], seat["inertia"])

    lengths = np.asarray(params["links"]["lengths"], float).copy()

    # Base supports: zero force at the nominal pose (base frame level, its
    # origin at height -z of the support points, anchors on the ground z = 0).
    pts_b = base["support_points"]
    base_height = float(-pts_b[:, 2].mean())
    bsup = np.zeros((8, 12))
    bsup[:, 0:3] = pts_b
    bsup[:, 3:6] = pts_b + np.array([0.0, 0.0, base_height])
    bsup[:, 6:9] = base["support_stiffness"]
    bsup[:, 9:12] = base["support_damping"]

    ssup = np.zeros((4, 12))
    ssup[:, 0:3] = seat["seat_points"]
    ssup[:, 3:6] = seat["column_points"]
    ssup[:, 6:9] = seat["support_stiffness"]
    ssup[:, 9:12] = seat["support_damping"] if case.seat_damping else 0.0

    drv = np.zeros((7, 3))
    for k, joint in enumerate(DRIVEN_JOINTS):
        drv[joint] = (1.0, params["drives"]["stiffness"][k], params["drives"]["damping"][k])

    fr = params["friction"]
    s = case.friction_set
    fric = np.zeros((7, 13))
    fric[:, 0] = 1.0
    fric[:, 1] = fr["sigma0"]
    fric[:, 2] = fr["sigma1"]
    fric[:, 3] = fr["sigma2"]
    fric[:, 4] = fr[f"set{s}_mu_k"]
    fric[:, 5] = fr[f"set{s}_mu_s"]
    fric[:, 6] = fr["transition_velocity"]
    fric[:, 7] = fr["pin_radius"]
    fric[:, 8] = fr["axial_factor"]
    fric[:, 9] = fr["span"]
    fric[:, 10] = fr["presliding_stiffness_max"]
    fric[3, 11] = params["links"]["jib_length"]  # front slide pad in the jib mouth
    fric[3, 12] = fr["telescope_length"]

    pts = np.zeros((4, 4))
    for k, loc in enumerate(LOCATIONS):
        pts[k, 0] = POINT_CARRIER[loc]
        pts[k, 1:4] = params["points"][loc]

    reading = 0.0 if fr["reading"] == "coefficient" else 1.0
    misc = np.array([params["gravity"], reading, LOOP_TOL, LOOP_MAXIT])
    return ModelArrays(bodies, lengths, bsup, ssup, drv, fric, pts, misc, base_height)
