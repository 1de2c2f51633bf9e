"""ROS 2 message classes from type names, imported only when the name is a real interface type.

One lookup for every node that subscribes or publishes by name (the recorder's
discovered topics, replay's bag topics, the viewer's forwarded ones): a name
from a bag or the graph imports nothing unless it is an installed rosidl
interface package's generated message type.
"""
from __future__ import annotations

import importlib
import re

from crane_twin.bag.msgdefs import share_directories
from crane_twin.errors import BagError

__all__ = ["message_class", "valid_type_name"]

#: A ROS 2 message type name as rosidl allows it (REP 144 package names,
#: CamelCase type names): the only form whose module is ever imported.
_INTERFACE_NAME = re.compile(r"([a-z][a-z0-9_]*)/msg/([A-Z][A-Za-z0-9]*)")
_SHORT_NAME = re.compile(r"([a-z][a-z0-9_]*)/([A-Z][A-Za-z0-9]*)")


def _installed_interface_package(package):
    """Whether ``package`` is registered in the ament index as a rosidl interface package."""
    return any((share / "ament_index" / "resource_index" / "rosidl_interfaces" / package).is_file()
               for share in share_directories())


def valid_type_name(type_name):
    """Whether ``type_name`` is a ROS 2 message type name (``pkg/msg/Type`` or ``pkg/Type``)."""
    return isinstance(type_name, str) and bool(_INTERFACE_NAME.fullmatch(type_name)
                                               or _SHORT_NAME.fullmatch(type_name))


def message_class(type_name, error=BagError, action="replay"):
    """The Python class of ``pkg/msg/Type`` (needed to create a publisher).

    The name comes from the bag, so nothing is imported unless it is a valid
    ROS name of the ``pkg/msg/Type`` form whose package is an installed
    interface package (in the ament index) and the class is a generated
    message type.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` (or ``pkg/Type``), from a bag or the ROS graph.
    error : type
        The :class:`CraneTwinError` raised (:class:`BagError` for a bag's
        names, :class:`ConfigError` for a parameter's).
    action : str
        What the type is for, in the message ("replay", "record", "view").

    Raises
    ------
    error
        The name is not of that form, or the package or type is not installed.
    """
    match = None
    if isinstance(type_name, str):
        match = _INTERFACE_NAME.fullmatch(type_name) or _SHORT_NAME.fullmatch(type_name)  # pkg/Type too
    if match is None:
        raise error(f"cannot {action} type {type_name!r}: not a ROS 2 message type name of the form "
                       "pkg/msg/Type (lower-case package, CamelCase type)")
    package, name = match.groups()
    if not _installed_interface_package(package):
        raise error(f"cannot {action} type {type_name}: {package} is not an installed ROS interface "
                       "package (install it)")
    try:
        cls = getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise error(f"cannot {action} type {type_name}: its Python interface {package}.msg.{name} "
                       "is not installed (install the ROS interface package)") from None
    if not isinstance(cls, type) or not hasattr(cls, "_TYPE_SUPPORT"):
        raise error(f"cannot {action} type {type_name}: {package}.msg.{name} is not a generated "
                       "message type")
    return cls
