"""A bag's TF tree (``/tf_static`` + ``/tf``) as arrays, and poses looked up in it.

What ``crane-twin analyze`` draws the crane from (report/pose.py) and what
the tests check a recorded bag against: every edge's samples in stamp
order, a frame's pose in the root frame at any time (each moving edge at its
latest sample at or before that time, as tf2's ``lookupTransform`` with a
zero tolerance would take the one at the instant), and which frame ids the
tree resolves.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from crane_twin.errors import BagError

from .decode import decode_tf_message

__all__ = ["Edge", "TransformTree", "read_transforms", "quaternion_matrix", "TF_TOPICS"]

TF_TOPICS = ("/tf_static", "/tf")


def quaternion_matrix(q) -> np.ndarray:
    """Rotation matrix (..., 3, 3) of quaternion(s) (x, y, z, w), normalised first (scipy's)."""
    q = np.asarray(q, dtype=float)
    return Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(q.shape[:-1] + (3, 3))


@dataclass
class Edge:
    """The samples of one parent -> child transform, in stamp order."""

    parent: str
    child: str
    static: bool
    stamps_ns: np.ndarray  # (N,) int64
    translations: np.ndarray  # (N, 3) [m]
    rotations: np.ndarray  # (N, 4) x, y, z, w

    def at(self, t_ns: int):
        """(R (3, 3), p (3,)) of the latest sample at or before ``t_ns`` (the first one before it)."""
        k = max(0, int(np.searchsorted(self.stamps_ns, t_ns, side="right")) - 1)
        return quaternion_matrix(self.rotations[k]), self.translations[k]


@dataclass
class TransformTree:
    """Every edge of a bag's TF tree, by child frame."""

    edges: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)

    @property
    def frames(self) -> set:
        """Every frame id the tree names (parents and children)."""
        return {e.child for e in self.edges.values()} | {e.parent for e in self.edges.values()}

    def root_of(self, frame: str) -> str:
        """The frame at the top of ``frame``'s chain."""
        return self.chain(frame)[-1] if frame in self.edges else frame

    def chain(self, frame: str) -> list:
        """``[frame, parent, grandparent, ..., root]``.

        Raises
        ------
        BagError
            A frame the tree does not name, or a cycle.
        """
        if frame not in self.frames:
            raise BagError(f"frame {frame!r} is not in the bag's TF tree; its frames: "
                           f"{', '.join(sorted(self.frames)) or '(none: no /tf or /tf_static)'}")
        out = [frame]
        while out[-1] in self.edges:
            out.append(self.edges[out[-1]].parent)
            if len(out) > len(self.edges) + 1:
                raise BagError(f"the TF tree has a cycle through {frame!r}: {' -> '.join(out)}")
        return out

    def pose(self, frame: str, t_ns: int):
        """(R (3, 3), p (3,)) of ``frame`` in its root frame at ``t_ns`` [ns]."""
        R, p = np.eye(3), np.zeros(3)
        for child in self.chain(frame)[:-1]:
            Re, pe = self.edges[child].at(t_ns)
            # child in root = parent in root ∘ child in parent, applied from the leaf up
            R, p = Re @ R, Re @ p + pe
        return R, p

    def moving_stamps(self) -> np.ndarray:
        """Stamps [ns] of the moving edges' samples (those of the first moving edge)."""
        moving = [e for e in self.edges.values() if not e.static]
        return moving[0].stamps_ns if moving else np.zeros(0, np.int64)


def read_transforms(reader, topics=TF_TOPICS) -> TransformTree:
    """The TF tree of an opened bag.

    Parameters
    ----------
    reader : BagReader
    topics : sequence of str
        TF topics to read (those absent are skipped); ``/tf_static`` marks its
        edges static.

    Raises
    ------
    BagError
        None of ``topics`` is in the bag, or a frame has two parents.
    """
    present = [t for t in topics if t in reader.topics()]
    if not present:
        raise BagError(f"the bag has none of the TF topics {', '.join(topics)}; its topics: "
                       f"{', '.join(sorted(reader.topics())) or '(none)'}")
    samples: dict = {}
    tree = TransformTree()
    for topic, _type, data, _log in reader.messages(present):
        try:
            transforms = decode_tf_message(data)
        except BagError as error:
            tree.warnings.append(f"{topic}: {error}; message skipped")
            continue
        for tf in transforms:
            entry = samples.setdefault(tf.child, (tf.parent, topic == "/tf_static", []))
            if entry[0] != tf.parent:
                raise BagError(f"frame {tf.child!r} has two parents in the bag's TF: {entry[0]!r} "
                               f"and {tf.parent!r}")
            entry[2].append((tf.stamp_ns, *tf.translation, *tf.rotation))
    for child, (parent, static, rows) in samples.items():
        arr = np.array(rows, dtype=float).reshape(-1, 8)
        stamps = np.array([r[0] for r in rows], dtype=np.int64)
        order = np.argsort(stamps, kind="stable")
        tree.edges[child] = Edge(parent, child, static, stamps[order], arr[order, 1:4], arr[order, 4:8])
    return tree
