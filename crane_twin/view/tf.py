"""The crane's ``/tf`` and ``/tf_static`` messages from its joint states (numpy, no ROS).

One source of TF for every place that needs it, whether or not ``tf2_msgs``
is installed: the recorder writes ``/tf`` into the bag from the
``/crane/joint_states`` it records when no live ``/tf`` exists (a pip-only
set-up), the viewer sends it to Foxglove, and the simulator publishes it
where ``tf2_msgs`` is importable. The tree and the transforms are the robot
model's (:mod:`crane_twin.robot.frames`), the serialization
:class:`crane_twin.bag.encode.TFEncoder`'s: each joint-state sample gives
one TFMessage of all moving edges, stamped as the sample; the fixed edges
form one ``/tf_static`` message.
"""
from __future__ import annotations

import numpy as np

from crane_twin.bag.encode import TFEncoder
from crane_twin.robot import frames

__all__ = ["TfSource", "tf2_msgs_available", "tf_source_from_metadata", "TF_TOPIC", "TF_STATIC_TOPIC"]

TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"


def tf2_msgs_available() -> bool:
    """Whether ``tf2_msgs``' Python interface is importable (a full ROS install, not pip-only).

    The simulator publishes live ``/tf`` exactly when this is true; the
    recorder computes ``/tf`` from the joint states exactly when it is false,
    so a bag never gets two writers of one topic.
    """
    try:
        from tf2_msgs.msg import TFMessage  # noqa: F401
    except ImportError:
        return False
    return True


def _left_matrix(r):
    """(K, 4, 4) matrices L with r ⊗ p = L p for quaternions r (K, 4), order x, y, z, w."""
    x, y, z, w = r.T
    return np.stack([np.stack([w, -z, y, x], -1), np.stack([z, w, -x, y], -1),
                     np.stack([-y, x, w, z], -1), np.stack([-x, -y, -z, w], -1)], axis=1)


class TfSource:
    """Serialized TF of one crane (parameters + load case).

    The moving edges are evaluated here in closed form rather than through
    :func:`crane_twin.robot.frames.link_transforms_many` (whose general edge
    loop costs ~10 ms a call on this machine, which at the simulator's
    100 Hz joint rate would be a core): every edge is a constant offset and
    turn followed by one turn about, or shift along, a child axis, so for
    the turn by q about axis a the quaternion is r0 ⊗ (sin(q/2) e_a,
    cos(q/2)) = sin(q/2) L(r0)[:, a] + cos(q/2) r0, and the shift by q adds q
    times column a of r0's matrix. The constants are taken from the robot
    model itself (its transforms at q = 0 and q = 1); a test keeps the two
    equal to 1e-15.

    Parameters
    ----------
    params : CraneParameters
    case : str or LoadCase
    """

    def __init__(self, params, case):
        self.params = params
        self.case = case
        tree = frames.edges(params, case)
        self.coordinate_names = frames.COORDINATE_NAMES
        self.static_children = [e.child for e in tree if e.kind == "fixed"]
        moving = [e for e in tree if e.kind != "fixed"]
        self.moving_children = [e.child for e in moving]
        parent = {e.child: e.parent for e in tree}
        self.frames = {frames.ROOT, *parent}
        self._static = TFEncoder([parent[c] for c in self.static_children], self.static_children)
        self._moving = TFEncoder([parent[c] for c in self.moving_children], self.moving_children)
        # Constants of each edge, from the robot model at q = 0 and q = 1.
        at0 = frames.link_transforms_many(params, case, np.zeros((1, 19)))
        at1 = frames.link_transforms_many(params, case, np.ones((1, 19)))
        self._static_t = np.stack([at0[c][1][0] for c in self.static_children])
        self._static_r = np.stack([at0[c][2][0] for c in self.static_children])
        self._index = np.array([e.index for e in moving])
        self._xyz = np.stack([at0[c][1][0] for c in self.moving_children])
        r0 = np.stack([at0[c][2][0] for c in self.moving_children])
        revolute = np.array([e.kind == "revolute" for e in moving])
        left = _left_matrix(r0)
        axes = np.array([e.axis for e in moving])
        self._turn_sin = np.where(revolute[:, None], left[np.arange(len(moving)), :, axes], 0.0)
        self._turn_cos = r0
        self._revolute = revolute
        # Shift per unit q of a prismatic edge: its translation at q = 1 minus that at q = 0.
        self._shift = np.where(revolute[:, None], 0.0,
                               np.stack([at1[c][1][0] for c in self.moving_children]) - self._xyz)

    def transforms(self, Q):
        """Translations (n, K, 3) [m] and quaternions (n, K, 4) of the K moving edges for Q (n, 19)."""
        q = np.asarray(Q, dtype=float).reshape(-1, 19)[:, self._index]  # (n, K)
        half = np.where(self._revolute, 0.5 * q, 0.0)
        rotations = np.sin(half)[..., None] * self._turn_sin + np.cos(half)[..., None] * self._turn_cos
        translations = self._xyz + np.where(self._revolute, 0.0, q)[..., None] * self._shift
        return translations, rotations

    def static_message(self, stamp_ns: int = 0) -> bytes:
        """The one ``/tf_static`` TFMessage (every fixed edge), serialized."""
        return self._static.encode([stamp_ns], self._static_t[None], self._static_r[None])[0]

    def moving_messages(self, stamps_ns, Q) -> list[bytes]:
        """One ``/tf`` TFMessage (every moving edge) per state, serialized.

        Parameters
        ----------
        stamps_ns : int (n,)
            Header stamps [ns], those of the joint-state samples.
        Q : (n, 19)
            Generalised coordinates [m | rad], order of ``/crane/joint_states``.
        """
        Q = np.asarray(Q, dtype=float).reshape(-1, 19)
        if Q.shape[0] == 0:
            return []
        return self._moving.encode(stamps_ns, *self.transforms(Q))

    def order_of(self, names) -> np.ndarray | None:
        """Index array that puts a JointState's ``names`` into the model's order; None if they differ.

        None when ``names`` is not a permutation of the 19 coordinates.
        """
        names = list(names)
        if names == list(self.coordinate_names):
            return np.arange(19)
        if sorted(names) != sorted(self.coordinate_names):
            return None
        return np.array([names.index(n) for n in self.coordinate_names])


def tf_source_from_metadata(record) -> TfSource | None:
    """The TF source of the crane a bag of ours was recorded with, from its ``crane_twin`` record.

    For bags recorded before ``/tf`` was written (or with ``derive_tf: off``):
    the record holds the case and the full crane parameter set. None when it
    does not (a foreign bag), or they are not valid.
    """
    from crane_twin.errors import CraneTwinError
    from crane_twin.model.parameters import parameters_from_dict

    try:
        raw = record["parameters"]["crane"]
        return TfSource(parameters_from_dict(raw, "the bag's crane_twin record"), record["case"])
    except (KeyError, TypeError, ValueError, CraneTwinError):
        return None
