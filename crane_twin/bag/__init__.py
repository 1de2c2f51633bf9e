"""MCAP bags in rosbag2's layout: write, read any bag, recover a damaged one.

No rclpy here: ``crane-twin analyze`` reads bags without a ROS graph.

- :class:`BagWriter` records serialized messages as rosbag2 (Jazzy) does.
- :func:`open_bag` reads a bare ``.mcap`` file or a rosbag2 directory,
  damaged ones as far as they go (see ``reader.warnings``).
- :func:`read_vectors` decodes Imu / AccelStamped / Vector3Stamped topics
  into numpy arrays at once.
- :func:`recover_bag` rewrites a damaged file as a valid, indexed MCAP.

The names below are loaded on first use (PEP 562): the nodes that only
serialize messages (:mod:`crane_twin.bag.encode`) then start without the
mcap reader and writer, ~0.15 CPU-s of every such process here.
"""
import importlib

_WHERE = {
    "SUPPORTED_TYPES": "cdr", "Vectors": "cdr", "read_vectors": "cdr",
    "message_definition": "msgdefs", "normalize_type_name": "msgdefs", "type_hash": "msgdefs",
    "BagReader": "reader", "open_bag": "reader",
    "recover_bag": "recover",
    "qos_profile_dict": "rosbag2_meta", "qos_profiles_yaml": "rosbag2_meta",
    "CRANE_TWIN_RECORD": "writer", "ROSBAG2_RECORD": "writer", "BagWriter": "writer",
}

__all__ = sorted(_WHERE)


def __getattr__(name):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
