"""Bounded, strict reading of the YAML and JSON files crane_twin takes from users.

Every YAML file the project reads goes through :func:`load_yaml_file` (or
:func:`load_yaml_text` for YAML held in a bag record): ``config/crane.yaml``
and ``--config`` files, ``config/nodes.yaml`` and ``--params`` files, and a
bag's ``metadata.yaml``. Hostile or damaged input ends in one error of the
caller's class (:class:`~crane_twin.errors.ConfigError` for parameter files,
:class:`~crane_twin.errors.BagError` for bag metadata) whose message is one
line naming the file, the line and the problem; never a traceback, never
unbounded time or memory:

- **size**: at most :data:`MAX_BYTES` (4 MiB) are read; a larger file is
  refused from its ``stat`` size before reading, and the read itself stops
  at the bound (a file growing under us). ``crane.yaml`` is 16 kB and a
  rosbag2 ``metadata.yaml`` about 1 kB per topic, so the bound is 250 times
  what a real file needs, and the libyaml parser takes ~0.3 s for 4 MiB;
  a 50 MB file took over 90 s before (issue 11);
- **only regular files**: a FIFO or device would block the read forever;
- **no anchors or aliases** (``&a`` / ``*a``): none of our files has a use
  for them and yaml-cpp's rosbag2 writer emits none, while nine nested
  aliases expand to a billion nodes ("billion laughs", minutes and > 1 GB);
- **values**: at most :data:`MAX_NODES` (50 000) scalars and collections,
  which bounds the time to build the result (4 MiB of numbers took 21 s);
- **nesting depth** at most :data:`MAX_DEPTH` (64; crane.yaml needs 5):
  deeper input is refused while scanning the event stream, before the
  recursive composer could raise RecursionError;
- **UTF-8 only**, with a message giving the offset of the first bad byte;
- **duplicate keys** in a mapping are refused naming the key and both line
  numbers (PyYAML silently keeps the last: a second ``gravity: 0.0`` won).

The checks run on libyaml's event stream (C) before anything is built, so
a refusal costs a fraction of a second even at the size bound.

:func:`loads_json` applies the same size and depth bounds to JSON text.
"""
from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path

import numpy as np
import yaml

from crane_twin.errors import ConfigError

__all__ = ["MAX_BYTES", "MAX_DEPTH", "MAX_NODES", "load_yaml_file", "load_yaml_text", "loads_json", "read_bounded"]

#: Largest YAML/JSON input read [B] (4 MiB).
MAX_BYTES = 4 * 1024 * 1024
#: Deepest nesting of mappings and sequences accepted [levels].
MAX_DEPTH = 64
#: Most scalars, mappings and sequences in one document [nodes]: building a
#: node costs PyYAML ~12 µs (a float), so this keeps any accepted document
#: under ~0.6 s; crane.yaml has ~900, metadata.yaml ~30 per topic.
MAX_NODES = 50_000

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _StrictLoader(_Loader):
    """SafeLoader (libyaml when present) that refuses duplicate keys."""

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _value in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # "<<": the constructor merges it below; its keys may be overridden
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise yaml.constructor.ConstructorError(
                    None, None, f"a mapping key must be a plain value, got {type(key).__name__}",
                    key_node.start_mark) from None
            line = key_node.start_mark.line + 1
            if key in seen:
                raise _DuplicateKey(f"duplicate key {key!r} at lines {seen[key]} and {line}")
            seen[key] = line
        return super().construct_mapping(node, deep)


class _DuplicateKey(Exception):
    pass


def _one_line(error) -> str:
    """A YAML error as one line: problem, context, position."""
    if isinstance(error, yaml.MarkedYAMLError):
        mark = error.problem_mark or error.context_mark
        parts = [p for p in (error.context, error.problem) if p]
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        return where + "; ".join(" ".join(str(p).split()) for p in parts)
    return " ".join(str(error).split())


def _check_events(text: str, source: str, error, allow_aliases: bool, max_depth: int) -> None:
    """Scan the event stream: anchors, aliases and depth, without building anything."""
    depth = nodes = 0
    for event in yaml.parse(text, Loader=_Loader):
        if isinstance(event, yaml.NodeEvent):
            nodes += 1
            if nodes > MAX_NODES:
                raise error(f"{source}: more than {MAX_NODES} values (the limit for YAML read by "
                            f"crane_twin; this file's kind needs a few thousand at most)")
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None):
            if not allow_aliases:
                line = event.start_mark.line + 1
                raise error(f"{source}: line {line}: YAML anchors and aliases (&name, *name) are not "
                            f"accepted in this file; write the values out")
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > max_depth:
                line = event.start_mark.line + 1
                raise error(f"{source}: line {line}: nested deeper than {max_depth} levels "
                            f"(the limit for YAML read by crane_twin)")
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


def load_yaml_text(text, source: str = "<text>", *, error=ConfigError, allow_aliases: bool = False,
                   max_bytes: int = MAX_BYTES, max_depth: int = MAX_DEPTH):
    """Parse one YAML document under the bounds of this module.

    Parameters
    ----------
    text : str or bytes
        The document; bytes must be UTF-8.
    source : str
        What to call it in messages (a path, or "the rosbag2 record of X").
    error : type
        Exception class raised (a :class:`~crane_twin.errors.CraneTwinError`).
    allow_aliases : bool
        Accept anchors and aliases (expansion is still bounded by size and depth
        of the text, not of the result: leave False for anything user-supplied).
    max_bytes, max_depth : int
        Bounds [B], [levels].

    Returns
    -------
    object
        The document (None for an empty one).

    Raises
    ------
    error
        One line naming ``source`` and the problem.
    """
    if isinstance(text, (bytes, bytearray)):
        if len(text) > max_bytes:
            raise error(f"{source}: {len(text)} bytes, more than the {max_bytes} accepted")
        text = _decode(bytes(text), source, error)
    elif len(text) > max_bytes:
        raise error(f"{source}: {len(text)} characters, more than the {max_bytes} accepted")
    try:
        _check_events(text, source, error, allow_aliases, max_depth)
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except error:
        raise
    except _DuplicateKey as dup:
        raise error(f"{source}: {dup}") from None
    except yaml.YAMLError as exc:
        raise error(f"{source}: not valid YAML: {_one_line(exc)}") from None
    except (ValueError, OverflowError, RecursionError) as exc:
        # Constructors of valid-looking scalars: an integer of more than
        # 4300 digits, a date such as 2001-13-45.
        raise error(f"{source}: a value cannot be read: {' '.join(str(exc).split())}") from None


def _decode(data: bytes, source: str, error) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{source}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
                    f"save the file as UTF-8") from None


def read_bounded(path, *, error=ConfigError, what: str = "file", max_bytes: int = MAX_BYTES) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``.

    Raises
    ------
    error
        The file is missing, unreadable, not a regular file (a FIFO would
        block), or larger than ``max_bytes``.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise error(f"{what} {path} is not a regular file")
        if info.st_size > max_bytes:
            raise error(f"{what} {path} is {info.st_size} bytes, more than the {max_bytes} accepted "
                        f"(crane_twin's {what}s are a few kB)")
        with os.fdopen(fd, "rb", closefd=False) as stream:
            data = stream.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror}") from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise error(f"{what} {path} is more than the {max_bytes} bytes accepted")
    return data


def load_yaml_file(path, *, error=ConfigError, what: str = "parameter file", allow_aliases: bool = False,
                   max_bytes: int = MAX_BYTES, max_depth: int = MAX_DEPTH):
    """Read and parse a YAML file under the bounds of this module.

    Parameters
    ----------
    path : path-like
    error : type
        Exception class raised, one line naming the file.
    what : str
        What the file is, for messages ("parameter file", "bag metadata").
    allow_aliases, max_bytes, max_depth
        As for :func:`load_yaml_text`.
    """
    data = read_bounded(path, error=error, what=what, max_bytes=max_bytes)
    return load_yaml_text(data, str(path), error=error, allow_aliases=allow_aliases,
                          max_bytes=max_bytes, max_depth=max_depth)


# A JSON string literal; what remains outside them is structure and scalars.
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_OPEN = np.frombuffer(b"[{", dtype=np.uint8)
_CLOSE = np.frombuffer(b"]}", dtype=np.uint8)


def loads_json(text, source: str = "<json>", *, error=ConfigError, max_bytes: int = MAX_BYTES,
               max_depth: int = MAX_DEPTH):
    """``json.loads`` under the size and depth bounds (json recurses per level).

    Raises
    ------
    error
        Too large, nested deeper than ``max_depth``, not UTF-8 or not JSON.
    """
    if isinstance(text, (bytes, bytearray)):
        text = _decode(bytes(text), source, error)
    if len(text) > max_bytes:
        raise error(f"{source}: {len(text)} characters of JSON, more than the {max_bytes} accepted")
    structure = np.frombuffer(_JSON_STRING.sub("", text).encode("utf-8", "replace"), dtype=np.uint8)
    steps = (np.isin(structure, _OPEN).astype(np.int64) - np.isin(structure, _CLOSE))
    if steps.size and int(np.cumsum(steps).max()) > max_depth:
        raise error(f"{source}: JSON nested deeper than {max_depth} levels")
    try:
        return json.loads(text)
    except ValueError as exc:
        raise error(f"{source}: not valid JSON: {exc}") from None
