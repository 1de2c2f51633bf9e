"""Which bag topic is which comfort location, and how its axes map to ISO axes.

A sensor mounted rotated is described by a signed axis permutation
(``-y,x,z``: ISO x is the sensor's -y, ISO y its x, ISO z its z) or by a
3×3 matrix ``R`` given row by row (``0,-1,0;1,0,0;0,0,1``), with
``a_iso = R @ a_sensor``. Only orthonormal matrices are accepted: a mounting
rotation (or reflection) preserves the acceleration's magnitude.
"""
from dataclasses import dataclass

import numpy as np

from crane_twin.constants import LOCATIONS
from crane_twin.errors import ConfigError

_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def default_topic(location):
    """Our recorder's topic for ``location``: ``/crane/<location>/imu``."""
    return f"/crane/{location}/imu"


@dataclass(frozen=True)
class Channel:
    """One location's source: bag topic and sensor-to-ISO rotation."""

    location: str
    topic: str
    rotation: np.ndarray  # (3, 3), a_iso = rotation @ a_sensor
    axes_text: str = ""  # how the user wrote it, for the report; "" = identity
    explicit: bool = False  # the user named this topic (a missing one is an error)


def _check_location(location, option):
    if location not in LOCATIONS:
        raise ConfigError(f"{option}: unknown location {location!r}; allowed: {', '.join(LOCATIONS)}")


def _split_assignment(text, option):
    if "=" not in text:
        raise ConfigError(f"{option} {text!r}: expected LOCATION=VALUE, e.g. {option} seat=/imu/data")
    location, value = text.split("=", 1)
    location = location.strip()
    _check_location(location, option)
    return location, value.strip()


def parse_axes(spec):
    """Rotation matrix from an axis spec.

    Parameters
    ----------
    spec : str
        Either three signed axis names (``-y,x,z``) or nine numbers, rows
        separated by ``;`` (``0,-1,0;1,0,0;0,0,1``) or all by commas.

    Returns
    -------
    ndarray (3, 3)
        ``R`` with ``a_iso = R @ a_sensor``.

    Raises
    ------
    ConfigError
        Malformed spec, a repeated axis, or a non-orthonormal matrix.
    """
    text = spec.replace(" ", "")
    parts = [p for p in text.replace(";", ",").split(",") if p]
    if len(parts) == 3 and all(p.lstrip("+-") in _AXIS_INDEX for p in parts):
        rotation = np.zeros((3, 3))
        used = set()
        for row, part in enumerate(parts):
            name = part.lstrip("+-")
            if name in used:
                raise ConfigError(f"--axes {spec!r}: axis {name!r} used twice; give each of x, y, z once")
            used.add(name)
            rotation[row, _AXIS_INDEX[name]] = -1.0 if part.startswith("-") else 1.0
        return rotation
    if len(parts) == 9:
        try:
            rotation = np.array([float(p) for p in parts]).reshape(3, 3)
        except ValueError:
            raise ConfigError(f"--axes {spec!r}: matrix entries must be numbers") from None
        if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6):
            raise ConfigError(f"--axes {spec!r}: the matrix is not orthonormal (R Rᵀ ≠ I); "
                              "give the sensor-to-ISO rotation, rows separated by ';'")
        return rotation
    raise ConfigError(f"--axes {spec!r}: give three signed axes like '-y,x,z' "
                      "or a 3×3 matrix like '0,-1,0;1,0,0;0,0,1'")


def build_channels(topic_options=(), axes_options=()):
    """Channels from ``--topic LOC=TOPIC`` and ``--axes LOC=SPEC`` options.

    Without any ``--topic``, every location uses its default topic
    (``/crane/<location>/imu``, not ``explicit``: absent ones are skipped).
    With ``--topic``, only the named locations are analysed.

    Returns
    -------
    list of Channel
        In the order of ``LOCATIONS``.
    """
    topics = {}
    for text in topic_options:
        location, topic = _split_assignment(text, "--topic")
        if not topic.startswith("/"):
            topic = "/" + topic
        topics[location] = topic
    axes = {}
    for text in axes_options:
        location, spec = _split_assignment(text, "--axes")
        axes[location] = (parse_axes(spec), spec)
    explicit = bool(topics)
    if explicit:
        unknown = sorted(set(axes) - set(topics))
        if unknown:
            raise ConfigError(f"--axes given for {', '.join(unknown)} without a --topic for it; "
                              f"locations with a topic: {', '.join(topics)}")
    channels = []
    for location in LOCATIONS:
        if explicit and location not in topics:
            continue
        rotation, text = axes.get(location, (np.eye(3), ""))
        channels.append(Channel(location, topics.get(location, default_topic(location)), rotation, text, explicit))
    return channels
