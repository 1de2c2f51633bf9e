"""Check a ROS 2 parameter file (``node_name: ros__parameters: {...}``) before a run.

rcl parses ``--params-file`` itself, in every node, after the node's
process has started; a hostile or damaged file there would cost each node
its own time and memory and end in rcl's multi-line message. ``crane-twin
run`` reads ``config/nodes.yaml`` and every ``--params`` file through
:func:`crane_twin.safeyaml.load_yaml_file` first (bounded size, depth and
node count; no aliases; UTF-8; no duplicate keys) and checks the layout
rcl expects, so that a bad file is one line and exit 2 before anything
starts. No rclpy import: the CLI uses it.
"""
from __future__ import annotations

from crane_twin.errors import ConfigError
from crane_twin.safeyaml import load_yaml_file

__all__ = ["load_ros_parameter_file", "node_parameter"]

#: Node keys of a parameter file that match every node: rclpy applies ``/**`` (rcl may keep it as ``**``).
_WILDCARDS = ("/**", "**")


def load_ros_parameter_file(path) -> dict:
    """The content of a ROS 2 parameter file, checked for rcl's layout.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    dict
        ``{node name or pattern: {"ros__parameters": {name: value}}}``.

    Raises
    ------
    ConfigError
        Unreadable, not bounded strict YAML (:mod:`crane_twin.safeyaml`),
        or not ``node_name: ros__parameters: {name: value}`` mappings.
    """
    tree = load_yaml_file(path, error=ConfigError, what="ROS parameter file")
    layout = "expected `node_name: {ros__parameters: {name: value, ...}}` per node"
    if not isinstance(tree, dict) or not tree:
        raise ConfigError(f"{path}: {layout}, got {type(tree).__name__}")
    for node, body in tree.items():
        if not isinstance(node, str):
            raise ConfigError(f"{path}: node name {node!r} is not a string; {layout}")
        # A namespace level (/ns: node: ros__parameters) nests one mapping more.
        params = body.get("ros__parameters") if isinstance(body, dict) else None
        if params is None and isinstance(body, dict) and body and all(isinstance(v, dict) for v in body.values()):
            continue
        if not isinstance(params, dict):
            raise ConfigError(f"{path}: node {node!r}: {layout}")
    return tree


def _sections(tree: dict, node: str):
    """(wildcard sections, the node's own sections) of one parameter file's tree: ``ros__parameters`` dicts."""
    def params(body):
        p = body.get("ros__parameters") if isinstance(body, dict) else None
        return p if isinstance(p, dict) else None
    wild = [params(tree.get(k)) for k in _WILDCARDS]
    own = [params(tree.get(k)) for k in (node, "/" + node)]
    root = tree.get("/")  # the namespace level: /: {node: {ros__parameters: ...}}
    if isinstance(root, dict):
        wild.append(params(root.get("**")))
        own.append(params(root.get(node)))
    return [w for w in wild if w is not None], [o for o in own if o is not None]


def node_parameter(trees, node: str, name: str, default):
    """The value rclpy gives parameter ``name`` of the root-namespace node ``node`` from parameter files.

    rcl merges the files in order (a later one overrides an earlier one);
    rclpy then takes the wildcard (``/**``) values and puts the node's own on
    top, so the node's own section in any file beats a wildcard in any file.

    Parameters
    ----------
    trees : sequence of dict
        :func:`load_ros_parameter_file` results, in the order given to rcl.
    node, name : str
    default
        Returned if no file sets it.
    """
    wild, own = [], []
    for tree in trees:
        w, o = _sections(tree, node)
        wild += w
        own += o
    value = default
    for params in (*wild, *own):
        if name in params:
            value = params[name]
    return value
