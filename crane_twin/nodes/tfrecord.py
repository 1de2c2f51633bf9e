"""The recorder's ``/tf`` and ``/tf_static`` when no live TF exists (numpy, no rclpy).

In a pip-only set-up nothing can publish ``tf2_msgs/TFMessage`` (no
interface wheel), yet the bag must hold the TF tree so that Foxglove's 3D
panel shows the crane from the bag alone. The recorder hands every
``/crane/joint_states`` message it records to :class:`JointStateTf`, which
writes one ``/tf`` message per sample (header stamp = the sample's, log time
= the joint state's, so both topics line up) and, before the first, the one
``/tf_static`` message. The work is batched per poller pass: ~0.1 ms a
pass, where evaluating and serializing sample by sample cost the same per
sample.
"""
from __future__ import annotations

import numpy as np

from crane_twin.bag import qos_profiles_yaml
from crane_twin.bag.decode import decode_joint_state
from crane_twin.bag.encode import TF_MESSAGE
from crane_twin.errors import BagError
from crane_twin.view.tf import TF_STATIC_TOPIC, TF_TOPIC, TfSource

__all__ = ["JointStateTf", "TF_QOS_DICT", "TF_STATIC_QOS_DICT"]

#: What tf2_ros' TransformBroadcaster offers (reliable, volatile, keep last 100).
TF_QOS_DICT = {"history": "keep_last", "depth": 100, "reliability": "reliable", "durability": "volatile"}
#: What tf2_ros' StaticTransformBroadcaster offers (reliable, transient local, keep last 1):
#: replayed latched, so a late subscriber still gets the fixed frames.
TF_STATIC_QOS_DICT = {"history": "keep_last", "depth": 1, "reliability": "reliable",
                      "durability": "transient_local"}


class JointStateTf:
    """Derive and write a bag's ``/tf`` + ``/tf_static`` from its joint states.

    Parameters
    ----------
    bag : BagWriter
        Gets the two topics at once (so they are declared even in a bag cut short).
    source : TfSource
        The crane's tree (parameters + case).
    """

    def __init__(self, bag, source: TfSource):
        self.bag = bag
        self.source = source
        bag.add_topic(TF_STATIC_TOPIC, TF_MESSAGE, qos_profiles_yaml([TF_STATIC_QOS_DICT]))
        bag.add_topic(TF_TOPIC, TF_MESSAGE, qos_profiles_yaml([TF_QOS_DICT]))
        self._stamps, self._logs, self._rows = [], [], []
        self._order = None
        self._names = None
        self._static_written = False
        self.written = 0
        self.skipped = 0

    def add(self, data: bytes, log_ns: int) -> None:
        """Queue one serialized JointState (taken by :meth:`flush`)."""
        try:
            stamp, names, position = decode_joint_state(data)
        except BagError:
            self.skipped += 1  # not ours to judge: the message itself is recorded as it came
            return
        if names != self._names:
            self._names, self._order = names, self.source.order_of(names)
        if self._order is None or position.size != 19:
            self.skipped += 1
            return
        self._stamps.append(stamp)
        self._logs.append(log_ns)
        self._rows.append(position[self._order])

    def flush(self) -> int:
        """Write the queued samples' ``/tf`` messages; returns how many."""
        if not self._rows:
            return 0
        if not self._static_written:
            self.bag.write(TF_STATIC_TOPIC, self.source.static_message(self._stamps[0]), self._logs[0])
            self._static_written = True
        messages = self.source.moving_messages(self._stamps, np.array(self._rows))
        for data, log_ns in zip(messages, self._logs):
            self.bag.write(TF_TOPIC, data, log_ns)
        n = len(messages)
        self.written += n
        self._stamps, self._logs, self._rows = [], [], []
        return n
