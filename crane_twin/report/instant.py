"""The report instant of the run that recorded a bag, from its ``crane_twin`` metadata record.

The online comfort node reports at ``min(report_at_s, duration_s)`` of
simulation time (positive values only; the paper's t = 13 s by default),
while a bag of a default ``crane-twin run`` holds 14 s. ``crane-twin
analyze`` uses this instant as its default end so that, on our own bags,
its figures are the online node's. Foreign bags carry no such record: they
are evaluated whole.
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RecordedInstant", "recorded_report_instant"]

#: Keys under which a ROS parameter file may hold the comfort node's
#: parameters, in the order rclcpp applies them (wildcard first, the node's own last).
_COMFORT_KEYS = ("/**", "comfort", "/comfort")


@dataclass(frozen=True)
class RecordedInstant:
    """The online report instant of a recorded run.

    Attributes
    ----------
    t_s : float
        Report instant [s of simulation time, the bag's header stamps].
    reason : str
        Where it was read, for the report's ``source`` block and the console.
    """

    t_s: float
    reason: str


def _comfort_parameters(node_files, order) -> dict:
    """The comfort node's parameters as the run's parameter files set them (later files win).

    ``order`` is the recorder's ``parameter_files`` list: the record's JSON
    sorts the keys of ``node_files``, so their own order is not the run's.
    """
    merged: dict = {}
    if not isinstance(node_files, dict):
        return merged
    # The record is the bag's text: names that are not strings name no file.
    order = [f for f in order if isinstance(f, str) and f in node_files] if isinstance(order, list) else []
    names = order + sorted(f for f in node_files if f not in order)
    for content in (node_files[f] for f in names):
        if not isinstance(content, dict):
            continue
        for key in _COMFORT_KEYS:
            params = (content.get(key) or {}).get("ros__parameters") if isinstance(content.get(key), dict) else None
            if isinstance(params, dict):
                merged.update(params)
    return merged


def _positive(value) -> float | None:
    """A finite positive number, else None (the record may hold anything: 1e400, "inf", [])."""
    if isinstance(value, bool):
        return None
    try:
        value = float(value)
    except (TypeError, ValueError, OverflowError):
        return None
    return value if 0 < value < 1e15 else None  # ~30 million years of simulation: not a run


def recorded_report_instant(metadata: dict | None) -> RecordedInstant | None:
    """The comfort node's report instant from a bag's ``crane_twin`` record.

    Parameters
    ----------
    metadata : dict or None
        ``BagReader.crane_twin``: ``parameters.nodes`` holds the run's node
        parameter files (``{path: {node: {"ros__parameters": ...}}}``),
        ``recorder.parameter_files`` their order (bags recorded before it
        was stored: sorted by path), ``recorder.end_time_s`` the run's duration (``crane-twin run`` gives
        the comfort node the same ``duration_s``).

    Returns
    -------
    RecordedInstant or None
        None for a bag without the record or without a recorded comfort
        ``report_at_s`` (evaluate the whole record).
    """
    if not isinstance(metadata, dict):
        return None
    parameters = metadata.get("parameters")
    recorder = metadata.get("recorder") if isinstance(metadata.get("recorder"), dict) else {}
    comfort = _comfort_parameters(parameters.get("nodes") if isinstance(parameters, dict) else None,
                                  recorder.get("parameter_files"))
    if "report_at_s" not in comfort:
        return None
    report_at = _positive(comfort.get("report_at_s"))
    # crane-twin run sets the comfort node's duration_s on the command line
    # (not in a file) to the recorder's end_time_s; a file's value counts otherwise.
    duration = _positive(recorder.get("end_time_s")) or _positive(comfort.get("duration_s"))
    candidates = [(t, why) for t, why in ((report_at, f"comfort report_at_s = {report_at:g} s" if report_at else ""),
                                          (duration, f"run duration {duration:g} s" if duration else ""))
                  if t is not None]
    if not candidates:
        return None
    t, why = min(candidates, key=lambda c: c[0])
    return RecordedInstant(t, f"the online comfort node's report instant ({why}, from the bag's crane_twin "
                              f"metadata)")
