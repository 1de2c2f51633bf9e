"""rosbag2's own metadata: the QoS YAML of each channel and the bag metadata.

rosbag2 Jazzy (metadata version 9) writes

* per channel ``offered_qos_profiles``: a YAML block sequence (yaml-cpp
  ``Dump``) of the publishers' profiles, enums as lower-case strings
  (``keep_last``, ``reliable``, ``volatile``, ``automatic``) and durations as
  ``{sec, nsec}``; an infinite duration is ``sec: 9223372036``,
  ``nsec: 854775807`` (``RMW_DURATION_INFINITE``);
* a Metadata record named ``rosbag2`` with one key ``serialized_metadata``:
  the YAML of the bag metadata (the body of ``metadata.yaml`` without its
  ``rosbag2_bagfile_information`` key);
* ``metadata.yaml`` beside the ``.mcap`` file(s).
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import yaml

from crane_twin.errors import BagError
from crane_twin.safeyaml import load_yaml_text

#: ``RMW_DURATION_INFINITE`` as rmw reports it in Jazzy.
INFINITE = {"sec": 9223372036, "nsec": 854775807}

#: rosbag2 metadata version written by Jazzy.
METADATA_VERSION = 9

# rmw enum values (rmw/types.h) -> the names rosbag2 v9 writes.
_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown",
                4: "best_available"}
_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown",
               4: "best_available"}
_LIVELINESS = {0: "system_default", 1: "automatic", 2: "manual_by_node",
               3: "manual_by_topic", 4: "unknown", 5: "best_available"}


def _enum(value: Any, names: dict[int, str], what: str) -> str:
    """Accept an rclpy enum, its int value or its lower-case name."""
    if isinstance(value, str):
        name = value.lower()
    elif hasattr(value, "name"):
        name = str(value.name).lower()
    else:
        try:
            name = names.get(int(value), "")
        except (ValueError, TypeError):
            name = ""
    if name not in names.values():
        raise ValueError(f"QoS {what} {value!r} is not one of {', '.join(names.values())}")
    return name


def _duration(value: Any) -> dict[str, int]:
    """``{sec, nsec}`` from a mapping, an rclpy Duration or a count of nanoseconds."""
    if value is None:
        return dict(INFINITE)
    if isinstance(value, Mapping):
        return {"sec": int(value["sec"]), "nsec": int(value["nsec"])}
    if hasattr(value, "nanoseconds"):
        value = value.nanoseconds
    ns = int(value)
    # rclpy reports an unset (infinite) duration as 0 or as RMW_DURATION_INFINITE.
    if ns == 0 or ns >= INFINITE["sec"] * 10**9 + INFINITE["nsec"]:
        return dict(INFINITE)
    return {"sec": ns // 10**9, "nsec": ns % 10**9}


def qos_profile_dict(profile: Any = None, **overrides: Any) -> dict[str, Any]:
    """One offered QoS profile in rosbag2's v9 form.

    Parameters
    ----------
    profile : mapping or rclpy.qos.QoSProfile-like, optional
        Attributes ``history``, ``depth``, ``reliability``, ``durability``,
        ``deadline``, ``lifespan``, ``liveliness``,
        ``liveliness_lease_duration``, ``avoid_ros_namespace_conventions``;
        missing ones take rclpy's defaults (keep_last 10, reliable, volatile,
        automatic, infinite durations).
    **overrides
        The same keys, applied after ``profile``.
    """
    fields = {
        "history": "keep_last", "depth": 10, "reliability": "reliable",
        "durability": "volatile", "deadline": None, "lifespan": None,
        "liveliness": "automatic", "liveliness_lease_duration": None,
        "avoid_ros_namespace_conventions": False,
    }
    for key in fields:
        if isinstance(profile, Mapping) and key in profile:
            fields[key] = profile[key]
        elif profile is not None and not isinstance(profile, Mapping) and hasattr(profile, key):
            fields[key] = getattr(profile, key)
    unknown = set(overrides) - set(fields)
    if unknown:
        raise ValueError(f"unknown QoS keys {sorted(unknown)}; allowed: {sorted(fields)}")
    fields.update(overrides)
    return {
        "history": _enum(fields["history"], _HISTORY, "history"),
        "depth": int(fields["depth"]),
        "reliability": _enum(fields["reliability"], _RELIABILITY, "reliability"),
        "durability": _enum(fields["durability"], _DURABILITY, "durability"),
        "deadline": _duration(fields["deadline"]),
        "lifespan": _duration(fields["lifespan"]),
        "liveliness": _enum(fields["liveliness"], _LIVELINESS, "liveliness"),
        "liveliness_lease_duration": _duration(fields["liveliness_lease_duration"]),
        "avoid_ros_namespace_conventions": bool(fields["avoid_ros_namespace_conventions"]),
    }


def qos_profiles_yaml(profiles: Iterable[Any] | None = None) -> str:
    """The ``offered_qos_profiles`` string of a channel, as rosbag2 Jazzy writes it.

    Parameters
    ----------
    profiles : iterable of profiles, optional
        Each accepted by :func:`qos_profile_dict`. ``None`` gives one default
        reliable, volatile keep-last-10 profile.
    """
    if profiles is None:
        profiles = [None]
    dicts = [qos_profile_dict(p) for p in profiles]
    if not dicts:
        return "[]"
    return yaml.safe_dump(dicts, default_flow_style=False, sort_keys=False).rstrip("\n")


def parse_qos_yaml(text: str) -> list[dict[str, Any]]:
    """The profiles of an ``offered_qos_profiles`` string as written (empty list if blank or invalid;
    :func:`qos_offers` also says why, and reads the policies)."""
    if not text:
        return []
    try:
        value = load_yaml_text(text, "offered_qos_profiles", error=BagError)
    except BagError:
        return []
    return value if isinstance(value, list) else []


#: rmw's enum values as rosbag2 before Iron wrote them (ints), and the names since.
_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}


def qos_offers(text: str) -> tuple[list[dict[str, Any]], str | None]:
    """The profiles of an ``offered_qos_profiles`` string, and why they cannot be used.

    Returns
    -------
    offers : list of dict
        The profiles, their ``reliability`` and ``durability`` as names
        (``reliable``, ``best_effort``, ``transient_local``, ``volatile``, ...;
        the integers older rosbag2 wrote are translated); empty if blank or unusable.
    problem : str or None
        None for blank text (nothing said) or usable profiles; else one
        phrase saying what made them unusable (not YAML within the bounds of
        :func:`crane_twin.safeyaml.load_yaml_text`, nested too deep, not a
        list of mappings, a policy value that is no QoS policy).
    """
    if not text or not text.strip():
        return [], None
    try:
        value = load_yaml_text(text, "offered_qos_profiles", error=BagError)
    except BagError as error:
        return [], f"cannot be read ({error})"
    if not isinstance(value, list) or not all(isinstance(o, dict) for o in value):
        return [], "is not a list of QoS profiles"
    offers = []
    for offer in value:
        offer = dict(offer)
        for key, names in (("reliability", _RELIABILITY), ("durability", _DURABILITY)):
            policy = offer.get(key)
            if isinstance(policy, int) and not isinstance(policy, bool):
                policy = names.get(policy, policy)
            if policy is not None and policy not in names.values():
                return [], f"has {key} {str(policy)[:40]!r}, no QoS policy ({', '.join(names.values())})"
            offer[key] = policy
        offers.append(offer)
    return offers, None


@dataclass
class TopicSummary:
    """What ``metadata.yaml`` says about one topic."""

    name: str
    type: str
    qos_yaml: str
    type_hash: str
    message_count: int


def bag_metadata(
    file_name: str,
    topics: Iterable[TopicSummary],
    start_ns: int,
    end_ns: int,
    custom_data: Mapping[str, str] | None = None,
    compression_format: str = "",
) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping (version 9) of a one-file bag.

    ``compression_format`` stays empty for MCAP chunk compression: rosbag2
    reserves it for its own file/message compression modes.
    """
    topics = list(topics)
    count = sum(t.message_count for t in topics)
    duration = max(0, end_ns - start_ns) if count else 0
    start = start_ns if count else 0
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": parse_qos_yaml(t.qos_yaml),
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": compression_format,
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": "jazzy",
    }


def dump_serialized_metadata(info: Mapping[str, Any]) -> str:
    """``serialized_metadata`` of the ``rosbag2`` record."""
    return yaml.safe_dump(dict(info), default_flow_style=False, sort_keys=False)


def dump_metadata_yaml(info: Mapping[str, Any]) -> str:
    """Text of ``metadata.yaml``."""
    return yaml.safe_dump(
        {"rosbag2_bagfile_information": dict(info)}, default_flow_style=False, sort_keys=False
    )
