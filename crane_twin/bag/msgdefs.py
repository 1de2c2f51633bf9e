"""ROS 2 message definitions as rosbag2 stores them, found without rclpy.

rosbag2's MCAP storage plugin puts into each ``ros2msg`` schema the ``.msg``
text of the type followed by every nested definition, each introduced by a
line of 80 ``=`` and ``MSG: pkg/Type``. Dependencies are taken in sorted
order, depth first, each once (rosbag2_storage_mcap
``message_definition_cache.cpp``). This module rebuilds the same text from the
installed ``share/<pkg>/msg/<Type>.msg`` files, and reads the type hash
(``RIHS01_…``) from the ``.json`` type description generated beside them.
"""
from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

from crane_twin.errors import BagError

#: The separator rosbag2 puts before each nested definition.
SEPARATOR = "=" * 80 + "\n"

#: Definitions the twin writes although their interface package may be
#: missing: no tf2_msgs wheel exists on PyPI, so a pip-only set-up has no
#: TFMessage.msg. Text and hash as in ROS 2 Jazzy's tf2_msgs (the hash is
#: the one ``rosbags`` computes for its built-in Jazzy type, which equals the
#: installed .json for every type we have both of). An installed file wins.
BUILTIN_DEFINITIONS = {
    ("tf2_msgs", "msg", "TFMessage"): (
        "geometry_msgs/TransformStamped[] transforms\n",
        "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    ),
}

# ``pkg/Type`` or ``pkg/msg/Type`` (the forms rosbag2 accepts).
_TYPE_NAME = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")
# First token of a line of a .msg file: the field type (same pattern as rosbag2).
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 "
    "int64 uint64 string".split()
)


def normalize_type_name(type_name: str) -> str:
    """Return ``pkg/msg/Type`` for ``pkg/Type`` or ``pkg/msg/Type``.

    Raises
    ------
    BagError
        If the name has neither form.
    """
    match = _TYPE_NAME.match(type_name or "")
    if match is None:
        raise BagError(
            f"message type name {type_name!r} is not of the form 'pkg/msg/Type' or 'pkg/Type'"
        )
    package, namespace, name = match.groups()
    return f"{package}/{namespace or 'msg'}/{name}"


def share_directories() -> list[Path]:
    """Directories searched for ``<pkg>/msg/<Type>.msg``, in order.

    Every prefix of ``AMENT_PREFIX_PATH`` (a sourced ROS install or colcon
    workspace) and then this interpreter's prefix (the PyPI wheels of the ROS
    interfaces install their ``share/`` into the virtual environment).
    """
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix, sys.base_prefix]
    seen: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / "share"
        if share.is_dir() and share not in seen:
            seen.append(share)
    return seen


def _find_file(package: str, namespace: str, name: str, suffix: str) -> Path | None:
    for share in share_directories():
        path = share / package / namespace / f"{name}{suffix}"
        if path.is_file():
            return path
    return None


@functools.cache
def _msg_text(package: str, namespace: str, name: str) -> str:
    path = _find_file(package, namespace, name, ".msg")
    if path is None and (package, namespace, name) in BUILTIN_DEFINITIONS:
        return BUILTIN_DEFINITIONS[package, namespace, name][0]
    if path is None:
        searched = ", ".join(str(s) for s in share_directories()) or "(none)"
        raise BagError(
            f"no message definition for {package}/{namespace}/{name}: "
            f"{package}/{namespace}/{name}.msg is in none of the share directories "
            f"searched ({searched}); install the interface package or source its workspace "
            "(AMENT_PREFIX_PATH)"
        )
    # Bytes as on disk (no newline translation): rosbag2 copies the file verbatim.
    return path.read_bytes().decode("utf-8")


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    # std::set<std::string> in rosbag2: byte-wise sorted.
    return sorted(deps)


@functools.cache
def message_definition(type_name: str) -> str:
    """Full ``ros2msg`` text of a type with all nested definitions, as rosbag2 writes it.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` (or ``pkg/Type``).

    Raises
    ------
    BagError
        If the type or one of its nested types has no ``.msg`` file installed.
    """
    root = normalize_type_name(type_name)
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"message definition of {root} nests more than 50 levels deep")
        package, namespace, short = normalize_type_name(name).split("/")
        text = _msg_text(package, namespace, short)
        result = text
        for dep in _dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                result += "\n" + SEPARATOR + f"MSG: {dep}\n" + append(dep, depth - 1)
        return result

    return append(root, 50)


@functools.cache
def type_hash(type_name: str) -> str:
    """The type's ``RIHS01_…`` hash from its generated ``.json`` description, or ``""``.

    rosbag2 Jazzy stores this hash as the channel's ``topic_type_hash`` and as
    ``type_description_hash`` in the bag metadata; an empty string is what it
    writes when the hash is unknown.
    """
    package, namespace, name = normalize_type_name(type_name).split("/")
    path = _find_file(package, namespace, name, ".json")
    if path is None:
        return BUILTIN_DEFINITIONS.get((package, namespace, name), ("", ""))[1]
    try:
        hashes = json.loads(path.read_text(encoding="utf-8"))["type_hashes"]
    except (OSError, ValueError, KeyError, TypeError):
        return ""
    full = f"{package}/{namespace}/{name}"
    for entry in hashes:
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""
