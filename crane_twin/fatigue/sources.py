"""Load histories to count: from a bag (ours or foreign) or a ``simulate`` output folder.

A load signal is one scalar history, named ``<topic>/<field>``:

- ``geometry_msgs/msg/WrenchStamped``: ``wrench.force.x|y|z`` [N],
  ``wrench.torque.x|y|z`` [N·m], and two derived ones, ``wrench.force.norm``
  (|F|) and ``wrench.torque.bending`` (sqrt(M_x^2 + M_y^2), the moment about
  the frame's x and y axes: on ``/crane/loads/<joint>``, whose frame has z
  along the joint axis, the link's bending moment at the joint);
- ``sensor_msgs/msg/JointState``: ``effort.<joint name>`` [N·m | N];
- scalar messages of one numeric ``data`` field (``std_msgs/msg/Float64``
  and its kin, :data:`crane_twin.bag.decode.SCALAR_TYPES`): ``data``, unit as recorded.

A ``simulate`` folder (``timeseries.npz``) is read as the topics the ROS run
records: ``/crane/loads/<joint>`` WrenchStamped at the loads stream's rate, so
its keys equal a bag's. Times are the header stamps where they are usable
(:func:`crane_twin.bag.cdr.choose_time_base`), else the log times.

Without picks every WrenchStamped topic is taken whole; a source with none
falls back to the JointState efforts and scalar topics; channels that hold
no cycle (a constant component, the efforts of undriven joints) are left
out with a note. ``--topic NAME=/topic[:field]``
picks topics (and fields, or a group such as ``wrench.force``) by hand.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crane_twin.bag import open_bag, read_vectors
from crane_twin.bag.cdr import choose_time_base
from crane_twin.bag.decode import SCALAR_TYPES, decode_joint_state_arrays, decode_scalar
from crane_twin.bag.msgdefs import normalize_type_name
from crane_twin.errors import BagError, ConfigError
from crane_twin.fatigue.rainflow import turning_points
from crane_twin.robot.frames import CRANE_JOINTS, JOINT_LINK_FRAMES, LOAD_TOPICS, load_topic

__all__ = ["LoadSignal", "TopicPick", "parse_pick", "read_signals", "WRENCH", "JOINT_STATE", "WRENCH_FIELDS"]

WRENCH = "geometry_msgs/msg/WrenchStamped"
JOINT_STATE = "sensor_msgs/msg/JointState"
#: WrenchStamped signal fields -> unit; the components and the two derived magnitudes.
WRENCH_FIELDS = {**{f"wrench.force.{c}": "N" for c in "xyz"}, "wrench.force.norm": "N",
                 **{f"wrench.torque.{c}": "N*m" for c in "xyz"}, "wrench.torque.bending": "N*m"}
_SIMULATE_FILE = "timeseries.npz"


@dataclass(frozen=True)
class LoadSignal:
    """One scalar load history.

    Attributes
    ----------
    key : str
        ``<topic>/<field>``, the key of ``fatigue.json``'s ``signals``.
    topic, field, unit : str
        Unit in SI (``N``, ``N*m``, ``N*m | N``) or ``""`` where the source does not say.
    time_s : (n,)
        Sample times [s] from the source's first sample.
    values : (n,)
    name : str
        The ``--topic`` NAME that picked it ("" by default).
    frame : str
        Frame id of the samples where known.
    time_base : str
        ``header stamps`` or ``log time (...)``.
    """

    key: str
    topic: str
    field: str
    unit: str
    time_s: np.ndarray
    values: np.ndarray
    name: str = ""
    frame: str = ""
    time_base: str = ""


@dataclass(frozen=True)
class TopicPick:
    """One ``--topic NAME=/topic[:field]``; ``field`` None takes every field of the topic."""

    name: str
    topic: str
    field: str | None = None


def parse_pick(text: str) -> TopicPick:
    """Parse ``NAME=/topic[:field]``.

    Raises
    ------
    ConfigError
        No ``=``, an empty name, or a topic that does not start with ``/``.
    """
    text = str(text)
    name, sep, rest = text.partition("=")
    topic, _, field = rest.partition(":")
    name, topic, field = name.strip(), topic.strip(), field.strip()
    if not sep or not name or not topic.startswith("/"):
        raise ConfigError(f"--topic {text!r}: expected NAME=/topic or NAME=/topic:field, e.g. "
                          f"boom=/crane/loads/psi_c2:wrench.force.norm")
    return TopicPick(name, topic, field or None)


# ---------------------------------------------------------------- per-type field tables
def _wrench_fields(force, torque):
    """``{field: values}`` of a WrenchStamped history (n, 3) force and torque."""
    out = {f"wrench.force.{c}": force[:, i] for i, c in enumerate("xyz")}
    out["wrench.force.norm"] = np.linalg.norm(force, axis=1)
    out.update({f"wrench.torque.{c}": torque[:, i] for i, c in enumerate("xyz")})
    out["wrench.torque.bending"] = np.hypot(torque[:, 0], torque[:, 1])
    return out


class _Source:
    """Topics of a bag or simulate folder and, per topic, its fields' histories."""

    def __init__(self, path):
        self.path = Path(path)
        self.warnings: list[str] = []

    def topics(self) -> dict:
        raise NotImplementedError

    def read(self, topic):
        """(time_ns (n,), time base, {field: values (n,)}, {field: unit}, frame)."""
        raise NotImplementedError

    def close(self):
        pass


class _BagSource(_Source):
    def __init__(self, path):
        super().__init__(path)
        self.reader = open_bag(path)
        self.warnings = self.reader.warnings
        self._types = {}
        for topic, raw in self.reader.topics().items():
            try:
                self._types[topic] = normalize_type_name(raw)
            except BagError:
                self._types[topic] = raw

    def topics(self):
        return dict(self._types)

    def read(self, topic):
        kind = self._types[topic]
        if kind == WRENCH:
            force = read_vectors(self.reader, topic, "wrench.force")
            torque = read_vectors(self.reader, topic, "wrench.torque")
            times, base = choose_time_base(force.stamps_ns, force.log_ns)
            fields = _wrench_fields(force.values, torque.values)
            return times, base, fields, dict(WRENCH_FIELDS), LOAD_TOPICS.get(topic, "")
        if kind == JOINT_STATE:
            return self._joint_state(topic)
        if kind in SCALAR_TYPES:
            values, logs = [], []
            for _topic, _type, data, log_ns in self.reader.messages([topic]):
                try:
                    values.append(decode_scalar(data, kind))
                except BagError as error:
                    self.warnings.append(f"{topic}: a message dropped ({error})")
                    continue
                logs.append(log_ns)
            return np.array(logs, np.int64), "log time (scalar messages have no header)", \
                {"data": np.array(values, float)}, {"data": ""}, ""
        raise BagError(f"topic {topic!r} has type {kind}, which holds no load; load types: {WRENCH}, "
                       f"{JOINT_STATE} (effort), {', '.join(SCALAR_TYPES)}")

    def _joint_state(self, topic):
        stamps, logs, rows, names = [], [], [], None
        for _topic, _type, data, log_ns in self.reader.messages([topic]):
            try:
                stamp, msg_names, _pos, _vel, effort = decode_joint_state_arrays(data, ("effort",))
            except BagError as error:
                self.warnings.append(f"{topic}: a message dropped ({error})")
                continue
            if names is None:
                names = msg_names
            if msg_names != names:
                lookup = dict(zip(msg_names, effort))
                if not all(n in lookup for n in names):
                    self.warnings.append(f"{topic}: a message without the joints of the first one dropped")
                    continue
                effort = np.array([lookup[n] for n in names])
            stamps.append(stamp)
            logs.append(log_ns)
            rows.append(effort)
        names = names or []
        values = np.array(rows, float).reshape(len(rows), len(names))
        times, base = choose_time_base(np.array(stamps, np.int64), np.array(logs, np.int64))
        fields = {f"effort.{n}": values[:, i] for i, n in enumerate(names)}
        return times, base, fields, dict.fromkeys(fields, "N*m | N"), ""

    def close(self):
        self.reader.close()


class _SimulateSource(_Source):
    """A ``crane-twin simulate`` folder, read as the ``/crane/loads/<joint>`` topics of a run."""

    def __init__(self, path):
        super().__init__(path)
        file = self.path / _SIMULATE_FILE
        try:
            with np.load(file) as data:
                self._force = np.asarray(data["reaction_force"], float)
                self._moment = np.asarray(data["reaction_moment"], float)
                self._time_ns = np.asarray(data["loads_time_ns"] if "loads_time_ns" in data.files
                                           else data["joint_time_ns"], np.int64)
        except (OSError, ValueError, KeyError) as error:
            raise BagError(f"{file} is not a readable simulate output ({error}); give a bag or a folder "
                           f"written by crane-twin simulate") from None
        if self._force.ndim != 3 or self._force.shape[1:] != (7, 3) or self._moment.shape != self._force.shape \
                or self._time_ns.shape != self._force.shape[:1]:
            raise BagError(f"{file}: reaction_force/reaction_moment are not (n, 7, 3) with one time per sample")

    def topics(self):
        return {load_topic(j): WRENCH for j in CRANE_JOINTS}

    def read(self, topic):
        j = CRANE_JOINTS.index(topic.rsplit("/", 1)[-1])
        fields = _wrench_fields(self._force[:, j], self._moment[:, j])
        return self._time_ns, "simulation time", fields, dict(WRENCH_FIELDS), JOINT_LINK_FRAMES[CRANE_JOINTS[j]]


def _open(path):
    path = Path(path)
    if path.is_dir() and (path / _SIMULATE_FILE).is_file():
        return _SimulateSource(path)
    if not path.exists():
        raise BagError(f"{path} does not exist; give a bag (.mcap file or rosbag2 folder) or a crane-twin "
                       f"simulate output folder")
    return _BagSource(path)


def _loads_kind(kind):
    return kind == WRENCH or kind == JOINT_STATE or kind in SCALAR_TYPES


def _select(fields, pick, topic):
    """The fields of ``fields`` a pick names: all, one, or a group (``wrench.force``)."""
    if pick is None or pick.field is None:
        return list(fields)
    if pick.field in fields:
        return [pick.field]
    group = [f for f in fields if f.startswith(pick.field + ".")]
    if group:
        return group
    listing = ", ".join(fields) or "(none: the topic has no messages)"
    raise ConfigError(f"--topic {pick.name}={topic}:{pick.field}: no field {pick.field!r}; fields of {topic}: {listing}")


def read_signals(path, picks=()):
    """The load signals of a bag or simulate folder.

    Parameters
    ----------
    path : path-like
        A bare ``.mcap``, a rosbag2 folder, or a ``crane-twin simulate`` output folder.
    picks : sequence of TopicPick
        Topics (and fields) to read; empty: the defaults (module docstring).

    Returns
    -------
    signals : list of LoadSignal
    notes : list of str
        What was left out and why, and the source's warnings.
    kind : str
        ``"bag"`` or ``"simulate"``.

    Raises
    ------
    BagError
        An unreadable source, a picked topic that is missing or not of a load
        type, a picked topic without messages, or no load topic at all.
    ConfigError
        A picked field that does not exist (the topic's fields are listed).
    """
    source = _open(path)
    kind = "simulate" if isinstance(source, _SimulateSource) else "bag"
    try:
        topics = source.topics()
        notes = []
        if picks:
            plan = []
            for pick in picks:
                if pick.topic not in topics:
                    listing = ", ".join(f"{t} ({ty})" for t, ty in sorted(topics.items())) or "(no topics)"
                    raise BagError(f"--topic {pick.name}={pick.topic}: no such topic in {path}; it has: {listing}")
                if not _loads_kind(topics[pick.topic]):
                    raise BagError(f"--topic {pick.name}={pick.topic}: type {topics[pick.topic]} holds no load; "
                                   f"load types: {WRENCH}, {JOINT_STATE} (effort), {', '.join(SCALAR_TYPES)}")
                plan.append((pick.topic, pick))
        else:
            wrenches = [t for t, ty in topics.items() if ty == WRENCH]
            others = [t for t, ty in topics.items() if ty == JOINT_STATE or ty in SCALAR_TYPES]
            plan = [(t, None) for t in sorted(wrenches) or sorted(others)]
            if not plan:
                listing = ", ".join(f"{t} ({ty})" for t, ty in sorted(topics.items())) or "(no topics)"
                raise BagError(f"{path} holds no load topic ({WRENCH}, {JOINT_STATE} effort or a scalar like "
                               f"std_msgs/msg/Float64); it has: {listing}")
        signals = []
        for topic, pick in plan:
            times, base, fields, units, frame = source.read(topic)
            if times.size == 0 or not fields:
                if pick is not None:
                    raise BagError(f"--topic {pick.name}={topic}: the topic holds no load messages "
                                   f"({'no decodable message' if times.size == 0 else 'no effort values'})")
                notes.append(f"{topic}: no load messages; left out")
                continue
            for field in _select(fields, pick, topic):
                values = np.asarray(fields[field], float)
                if pick is None and np.all(np.isfinite(values)) and turning_points(values).size < 3:
                    # a default channel that never cycles (a constant component, an undriven joint's
                    # effort) is said, not an error; a picked one goes on to be refused by the count
                    notes.append(f"{topic}/{field}: no load cycle (constant or monotonic); left out")
                    continue
                signals.append(LoadSignal(f"{topic}/{field}", topic, field, units[field],
                                          (times - times[0]) * 1e-9, values, pick.name if pick else "", frame, base))
        if not signals:
            raise BagError(f"{path}: none of the load topics {', '.join(t for t, _ in plan)} holds a varying "
                           f"load history")
        notes += [f"source: {w}" for w in source.warnings]
        return signals, notes, kind
    finally:
        source.close()


def simulate_summary(path):
    """``summary.json`` of a simulate folder (case, rates), or None for a bag."""
    file = Path(path) / "summary.json"
    if Path(path).is_dir() and file.is_file():
        try:
            return json.loads(file.read_text())
        except (OSError, ValueError):
            return None
    return None
