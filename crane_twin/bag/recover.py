"""Rewrite a damaged (e.g. killed-while-recording) bag as a valid, indexed MCAP."""
from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from crane_twin.errors import BagError

from .reader import open_bag
from .rosbag2_meta import parse_qos_yaml, qos_profiles_yaml
from .writer import CRANE_TWIN_RECORD, ROSBAG2_RECORD, McapSink, rosbag2_custom_data


def recover_bag(src: str | os.PathLike, dst: str | os.PathLike | None = None, *,
                compression: str = "zstd", write_metadata_yaml: bool = True) -> list[str]:
    """Copy everything readable of ``src`` into a new, finished MCAP ``dst``.

    Schemas and channel metadata (QoS, type hash) are copied unchanged
    (the QoS of a bag older than metadata version 9 in version-9 form),
    messages in log-time order with their publish times and sequence
    numbers, metadata records as they were, except ``rosbag2``'s, which is
    rebuilt with the recovered counts (as is ``metadata.yaml``).

    Parameters
    ----------
    src : path-like
        A ``.mcap`` file or rosbag2 directory, damaged or not.
    dst : path-like, optional
        The ``.mcap`` to write. Default: ``<name>.recovered/<name>.recovered.mcap``
        beside the bag directory ``src`` (or beside the file ``src``, ``<name>`` its
        stem), a bag directory of its own. With ``write_metadata_yaml`` it must not
        be in a directory that holds a source file: the new ``metadata.yaml``
        would overwrite the source bag's (and hide its files).
    compression : {"zstd", "lz4", "none"}
        Chunk compression of the new file.
    write_metadata_yaml : bool
        Write rosbag2's ``metadata.yaml`` beside ``dst``.

    Returns
    -------
    list of str
        The reader's warnings: what was lost.

    Raises
    ------
    BagError
        ``src`` cannot be read at all, or ``dst`` is a source file or shares a
        directory with one (see ``dst``).
    """
    src = Path(src)
    with open_bag(src) as reader:
        if dst is None:
            name = src.name if src.is_dir() else src.stem
            dst = src.parent / f"{name}.recovered" / f"{name}.recovered.mcap"
        dst = Path(dst)
        sources = {f.resolve() for f in reader.files}
        if dst.resolve() in sources:
            raise BagError(f"recovery target {dst} is one of the source files; choose another")
        if write_metadata_yaml and dst.resolve().parent in {f.parent for f in sources}:
            raise BagError(f"recovery target {dst} is in the directory of the source bag, whose "
                           "metadata.yaml it would overwrite; choose a directory of its own "
                           "(or write_metadata_yaml=False)")
        sink = McapSink(dst, compression=compression, write_metadata_yaml=write_metadata_yaml)
        for name, data in reader.metadata.items():
            if name != ROSBAG2_RECORD:
                sink.add_metadata(name, data)
        for topic, type_name in reader.topics().items():
            schema, channel = reader.schema(topic), reader.channel(topic)
            schema_id = sink.add_schema(type_name, schema.encoding, schema.data) if schema else 0
            sink.add_channel(topic, type_name, schema_id,
                             _as_version_9(topic, channel.metadata, reader.warnings),
                             encoding=channel.message_encoding)
        for topic, _type, data, log_ns, pub_ns, seq in reader.records():
            sink.write(topic, data, log_ns, pub_ns, seq)
        sink.close(custom_data=rosbag2_custom_data(reader.metadata.get(CRANE_TWIN_RECORD)))
        return list(reader.warnings)


def _as_version_9(topic: str, metadata, warnings: list[str]) -> dict[str, str]:
    """Channel metadata with its QoS in the form our ``rosbag2`` record (version 9) promises.

    A Humble/Iron bag (metadata version <= 8) stores enums as integers; left
    so under a version-9 record, rosbag2 Jazzy would read them as unknown
    policies. Everything else is copied unchanged.
    """
    out = dict(metadata)
    text = out.get("offered_qos_profiles", "")
    profiles = parse_qos_yaml(text)
    if profiles and not all(isinstance(p, Mapping) for p in profiles):
        warnings.append(f"{topic}: offered_qos_profiles copied unchanged, not a list of QoS profiles")
    elif profiles:
        try:
            out["offered_qos_profiles"] = qos_profiles_yaml(profiles)
        except (ValueError, TypeError, KeyError) as err:
            warnings.append(f"{topic}: offered_qos_profiles copied unchanged, not understood "
                            f"({err})")
    return out
