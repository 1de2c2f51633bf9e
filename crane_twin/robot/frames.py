"""The crane's TF frame tree: every frame, its parent, and the transform of each edge.

The tree is the model's own kinematics (paper sec. 2), one edge per
generalised coordinate, in the order of ``/crane/joint_states``:

* ``world`` (the ground, z up) -> the base's six coordinates as a chain of
  massless frames ``crane/x_b``, ``crane/y_b``, ``crane/z_b`` (translations
  along the world axes), ``crane/psi_b`` (about z), ``crane/theta_b`` (about
  the turned y) and ``crane/base`` (about the body x, φ): T(b) = Tx Ty Tz
  Rz(ψ) Ry(θ) Rx(φ), the paper's matrix;
* ``crane/base`` -> ``crane/column`` -> ``crane/boom`` -> ``crane/jib`` ->
  ``crane/telescope`` -> ``crane/hanger`` -> ``crane/rotator`` ->
  ``crane/grapple``: the seven crane joints, each T~(c,l) written as a fixed
  offset and turn (``xyz``, ``rpy``) followed by the joint's motion about or
  along its z axis, which is the URDF joint convention;
* ``world`` -> the seat's six coordinates (the seat is a free body in the
  reference frame, held to the column by its four spring-dampers) ending in
  ``crane/seat_body``, the paper's frame s;
* fixed frames: the four measurement points where the Imu messages say they
  are (``crane/seat_mount`` and ``crane/feet`` on the column, ``crane/seat``
  and ``crane/backrest`` on the seat, each with its carrier's axes, as the
  simulator reports their accelerations), and ``crane/log`` (loaded cases) at
  the log's centre of mass (offset d along x(c,7), ``load.com_depth`` along
  z(c,7)).

Fixed edges belong on ``/tf_static``, moving ones on ``/tf``. The URDF
(:mod:`crane_twin.robot.urdf`) is written from the same edge table, so
``robot_state_publisher`` fed with ``/crane/joint_states`` gives these frames.
A test checks the composed world frames against the kernel's
(``frames`` of ``crane_twin/model/core/kinematics.hpp``) and the paper's printed matrices.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crane_twin.cases import parse_case

__all__ = [
    "ROOT", "Edge", "COORDINATE_NAMES", "BODY_FRAMES", "POINT_FRAMES", "FRAME_TREE", "STATIC_FRAMES",
    "CRANE_JOINTS", "JOINT_LINK_FRAMES", "LOAD_TOPICS", "LOADS_TOPIC_PREFIX", "load_topic",
    "edges", "frame_tree", "static_frames", "link_transforms", "link_transforms_many", "world_transforms_many",
]

ROOT = "world"
#: The 19 generalised coordinates (= joint names), the paper's order; the same tuple as
#: crane_twin.model.simulator's (a test keeps them equal), repeated so that the tree
#: does not load the compiled kernel.
COORDINATE_NAMES = (
    "x_b", "y_b", "z_b", "psi_b", "theta_b", "phi_b",
    "psi_c1", "psi_c2", "psi_c3", "z_c4", "psi_c5", "psi_c6", "psi_c7",
    "x_s", "y_s", "z_s", "psi_s", "theta_s", "phi_s",
)
#: Frame of each of the model's nine bodies (kernel order: base, links 1..7, seat).
BODY_FRAMES = ("crane/base", "crane/column", "crane/boom", "crane/jib", "crane/telescope", "crane/hanger",
               "crane/rotator", "crane/grapple", "crane/seat_body")
#: Measurement point -> (frame id of its Imu messages, carrier body frame).
POINT_FRAMES = {
    "seat_mount": ("crane/seat_mount", "crane/column"),
    "seat": ("crane/seat", "crane/seat_body"),
    "backrest": ("crane/backrest", "crane/seat_body"),
    "feet": ("crane/feet", "crane/column"),
}
LOG_FRAME = "crane/log"
#: The seven crane joints (names of /crane/joint_states) and, for each, the frame of the
#: link it carries: the wrench that link receives at its joint is given in that frame
#: (its origin is on the joint axis, z along it), as /crane/loads/<joint> says.
CRANE_JOINTS = COORDINATE_NAMES[6:13]
JOINT_LINK_FRAMES = dict(zip(CRANE_JOINTS, BODY_FRAMES[1:8]))
LOADS_TOPIC_PREFIX = "/crane/loads/"


def load_topic(joint: str) -> str:
    """Topic of a crane joint's wrench (``geometry_msgs/msg/WrenchStamped``): ``/crane/loads/<joint>``."""
    if joint not in JOINT_LINK_FRAMES:
        raise ValueError(f"{joint!r} is not a crane joint; allowed: {', '.join(CRANE_JOINTS)}")
    return LOADS_TOPIC_PREFIX + joint


#: ``/crane/loads/<joint>`` -> frame id of its messages, in joint order.
LOAD_TOPICS = {load_topic(joint): frame for joint, frame in JOINT_LINK_FRAMES.items()}
_HALF_PI = 0.5 * np.pi


@dataclass(frozen=True)
class Edge:
    """One TF edge = one URDF joint.

    The child's pose in the parent is Trans(xyz) Rot(rpy) followed by the
    joint's motion: a turn by q about (``revolute``) or a shift by q along
    (``prismatic``) the child's ``axis`` (0 x, 1 y, 2 z); ``fixed`` has none.

    Attributes
    ----------
    parent, child : str
        Frame ids.
    joint : str or None
        Coordinate name moving the edge (a :data:`COORDINATE_NAMES` entry), None if fixed.
    kind : str
        ``"fixed"``, ``"revolute"`` or ``"prismatic"``.
    xyz : tuple of 3 float
        Fixed offset [m], parent axes.
    rpy : tuple of 3 float
        Fixed turn, URDF roll-pitch-yaw [rad]: Rz(yaw) Ry(pitch) Rx(roll).
    axis : int
        Joint axis in the child frame (0, 1, 2), -1 if fixed.
    """

    parent: str
    child: str
    joint: str | None
    kind: str
    xyz: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    axis: int = -1

    @property
    def index(self) -> int:
        """Position of the edge's coordinate in q (-1 if fixed)."""
        return COORDINATE_NAMES.index(self.joint) if self.joint is not None else -1


def _floating_chain(suffix, body):
    """Six edges x, y, z (prismatic along the world axes), ψ (z), θ (y), φ (x) from world to ``body``."""
    names = [f"{c}_{suffix}" for c in ("x", "y", "z", "psi", "theta", "phi")]
    frames = [ROOT] + [f"crane/{n}" for n in names[:-1]] + [body]
    kinds = ("prismatic",) * 3 + ("revolute",) * 3
    axes = (0, 1, 2, 2, 1, 0)
    return [Edge(frames[k], frames[k + 1], names[k], kinds[k], axis=axes[k]) for k in range(6)]


def _crane_chain(lengths):
    """The paper's T~(c,1..7) as (offset, turn, joint about/along z)."""
    l1, l2, l5, l6 = (float(v) for v in lengths)
    b = BODY_FRAMES
    up, down = (_HALF_PI, 0.0, 0.0), (-_HALF_PI, 0.0, 0.0)
    return [
        Edge(b[0], b[1], "psi_c1", "revolute", axis=2),
        Edge(b[1], b[2], "psi_c2", "revolute", (0.0, 0.0, l1), up, 2),
        Edge(b[2], b[3], "psi_c3", "revolute", (l2, 0.0, 0.0), axis=2),
        Edge(b[3], b[4], "z_c4", "prismatic", rpy=up, axis=2),
        Edge(b[4], b[5], "psi_c5", "revolute", rpy=down, axis=2),
        Edge(b[5], b[6], "psi_c6", "revolute", (l5, 0.0, 0.0), down, 2),
        Edge(b[6], b[7], "psi_c7", "revolute", (0.0, l6, 0.0), down, 2),
    ]


def edges(params, case) -> tuple[Edge, ...]:
    """Every edge of the tree, parents before children.

    Parameters
    ----------
    params : CraneParameters
        Link lengths, measurement points, load geometry.
    case : str or LoadCase
        The load case: a loaded case (``...-F``) adds ``crane/log`` at the offset d.
    """
    case = parse_case(case)
    out = _floating_chain("b", BODY_FRAMES[0]) + _crane_chain(params["links"]["lengths"])
    out += _floating_chain("s", BODY_FRAMES[8])
    for location, (frame, carrier) in POINT_FRAMES.items():
        out.append(Edge(carrier, frame, None, "fixed", tuple(float(v) for v in params["points"][location])))
    if case.loaded:
        out.append(Edge(BODY_FRAMES[7], LOG_FRAME, None, "fixed", (case.offset_m, 0.0, float(params["load"]["com_depth"]))))
    return tuple(out)


def frame_tree(params, case) -> list[tuple[str, str]]:
    """Every TF edge as (parent, child), parents first (root :data:`ROOT`)."""
    return [(e.parent, e.child) for e in edges(params, case)]


def static_frames(params, case) -> frozenset:
    """Child frames whose edge is fixed (publish on ``/tf_static``); the rest move (``/tf``)."""
    return frozenset(e.child for e in edges(params, case) if e.kind == "fixed")


# The tree's shape does not depend on the numbers, only the log on the case.
FRAME_TREE = tuple(
    (e.parent, e.child) for e in _floating_chain("b", BODY_FRAMES[0]) + _crane_chain((0, 0, 0, 0))
    + _floating_chain("s", BODY_FRAMES[8])
) + tuple((carrier, frame) for frame, carrier in POINT_FRAMES.values())
#: Fixed frames of every case (``crane/log`` is one too, in loaded cases).
STATIC_FRAMES = frozenset(frame for frame, _ in POINT_FRAMES.values())


# ---------------------------------------------------------------- quaternions (x, y, z, w)
def _quat_mul(a, b):
    """Hamilton product a ⊗ b of (..., 4) arrays (x, y, z, w)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


def _axis_quat(axis, angle):
    """Quaternions (..., 4) of turns by ``angle`` [rad] about the unit axis 0, 1 or 2."""
    angle = np.asarray(angle, float)
    out = np.zeros(angle.shape + (4,))
    out[..., axis] = np.sin(0.5 * angle)
    out[..., 3] = np.cos(0.5 * angle)
    return out


def _rpy_quat(rpy):
    roll, pitch, yaw = rpy
    return _quat_mul(_quat_mul(_axis_quat(2, yaw), _axis_quat(1, pitch)), _axis_quat(0, roll))


def _rotate(quat, v):
    """Rotate vectors v (..., 3) by unit quaternions (..., 4)."""
    u, w = quat[..., :3], quat[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _quat_matrix(quat):
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    x, y, z, w = np.moveaxis(quat, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


# ---------------------------------------------------------------- transforms
def _check_q(Q, vector):
    Q = np.asarray(Q, float)
    want = "(19,)" if vector else "(n, 19)"
    if (vector and Q.shape != (19,)) or (not vector and (Q.ndim != 2 or Q.shape[1] != 19)):
        raise ValueError(f"q must have shape {want} (coordinates {', '.join(COORDINATE_NAMES)}), got {Q.shape}")
    if not np.all(np.isfinite(Q)):
        raise ValueError("q must be finite")
    return Q


class _Tree:
    """The edges of one (params, case) with each edge's constant parts worked out once.

    A revolute edge's quaternion is r0 ⊗ (sin(q/2) e_k, cos(q/2)) = cos(q/2) r0 + sin(q/2) (r0 ⊗ e_k),
    a prismatic edge's translation xyz + q R0 e_k: two multiply-adds per state.
    """

    def __init__(self, params, case):
        self.params = params  # held, so that the cache key id(params) cannot be reused meanwhile
        self.edges = edges(params, case)
        self.rows = []
        for e in self.edges:
            r0 = _rpy_quat(e.rpy)
            unit = np.zeros(4)
            if e.axis >= 0:
                unit[e.axis] = 1.0
            along = _rotate(r0, unit[:3])  # R0 e_k
            self.rows.append((e.parent, e.child, e.kind, e.index, np.asarray(e.xyz, float), r0,
                              _quat_mul(r0, unit), along))

    def local(self, Q):
        n = Q.shape[0]
        out = {}
        for parent, child, kind, index, xyz, r0, r0_axis, along in self.rows:
            if kind == "revolute":
                half = 0.5 * Q[:, index, None]
                t, r = np.tile(xyz, (n, 1)), np.cos(half) * r0 + np.sin(half) * r0_axis
            elif kind == "prismatic":
                t, r = xyz + Q[:, index, None] * along, np.tile(r0, (n, 1))
            else:
                t, r = np.tile(xyz, (n, 1)), np.tile(r0, (n, 1))
            out[child] = (parent, t, r)
        return out


_TREES: dict = {}


def _tree(params, case) -> _Tree:
    """The cached :class:`_Tree` of (params, case); a few recent ones are kept."""
    case = parse_case(case)
    key = (id(params), case.name)
    tree = _TREES.get(key)
    if tree is None or tree.params is not params:
        if len(_TREES) >= 8:
            _TREES.pop(next(iter(_TREES)))
        tree = _TREES[key] = _Tree(params, case)
    return tree


def link_transforms_many(params, case, Q) -> dict:
    """Transform of every edge for n states at once.

    Parameters
    ----------
    params : CraneParameters
    case : str or LoadCase
    Q : array (n, 19)
        Generalised coordinates [m | rad], order :data:`COORDINATE_NAMES`.

    Returns
    -------
    dict
        child frame -> (parent frame, translation (n, 3) [m], quaternion
        (n, 4) x, y, z, w): the child's pose in its parent, as
        ``geometry_msgs/TransformStamped`` carries it. Fixed edges repeat
        their one value n times.
    """
    return _tree(params, case).local(_check_q(Q, vector=False))


def link_transforms(params, case, q) -> dict:
    """Transform of every edge at one state q (19,): child -> (parent, translation (3,), quaternion xyzw (4,))."""
    q = _check_q(q, vector=True)
    many = link_transforms_many(params, case, q[None, :])
    return {child: (parent, t[0], r[0]) for child, (parent, t, r) in many.items()}


def world_transforms_many(params, case, Q) -> dict:
    """World pose of every frame for n states: frame -> (rotation (n, 3, 3), position (n, 3) [m]).

    The composition of :func:`link_transforms_many` along the tree, e.g. for
    drawing the crane or checking a bag's ``/tf`` against the simulator.
    """
    Q = _check_q(Q, vector=False)
    local = link_transforms_many(params, case, Q)
    n = Q.shape[0]
    quat = {ROOT: np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), (n, 4))}
    pos = {ROOT: np.zeros((n, 3))}
    for child, (parent, t, r) in local.items():  # parents come first
        quat[child] = _quat_mul(quat[parent], r)
        pos[child] = pos[parent] + _rotate(quat[parent], t)
    return {frame: (_quat_matrix(quat[frame]), pos[frame]) for frame in local}
