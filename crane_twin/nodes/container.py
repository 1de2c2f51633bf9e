"""Several of the twin's nodes in one process: what ``crane-twin run`` starts.

    python -m crane_twin.nodes.container simulator,recorder,comfort,trajectory \\
        [--receive-priority N] --ros-args --params-file config/nodes.yaml --params-file run_params.yaml

As rclcpp_components' ``component_container`` loads components by name into
one process, this module builds the named nodes (:data:`NODE_CLASSES`) in one
interpreter, one rclpy context and one executor
(:func:`crane_twin.nodes.runtime.run_nodes`). Each node keeps its name, its
topics, its parameters and its threads; the graph is the one the separate
``ros2 run crane_twin <node>`` processes make. Parameters come from
parameter files only (``--params-file``, sections per node name): a ``-p``
on this command line would apply to every node of the process.

Why: each interpreter costs ~1 CPU-s to start, and Fast DDS delivers
between the readers and writers of one process without sockets or a
receive thread (9 against 50 µs of CPU per message published and taken on
this project's 2-core host, docs/ros.md "One process"). The DDS traffic is
real: a controller or ``ros2 topic echo`` in another process gets the same
messages through the same publishers.

``--receive-priority N``: once the nodes are built, Fast DDS's shared-memory
receive threads (``dds.shm.*``) of the process run at ``SCHED_FIFO`` N; what
``crane-twin run --real-time`` gives its consumers' process, whose receive
thread holds its port's lock while the simulator's pacing thread may wait for
it (:mod:`crane_twin.nodes.rtsched`).

The process runs until every node with an end of its own (the simulator at
``duration_s``, the recorder at ``end_time_s``) has finished or a node
fails; its one-line error names the node (``<node>: error: ...``, exit 2).
"""
from __future__ import annotations

import importlib
import sys

from crane_twin.nodes.rtsched import RECEIVE_PRIORITY_OPTION
from crane_twin.nodes.runtime import EXIT_USER_ERROR, run_nodes

__all__ = ["NODE_CLASSES", "main", "parse_node_names", "parse_receive_priority"]

#: The nodes a container can hold: name -> "module:class".
NODE_CLASSES = {
    "simulator": "crane_twin.nodes.simulator:SimulatorNode",
    "recorder": "crane_twin.nodes.recorder:RecorderNode",
    "comfort": "crane_twin.nodes.comfort:ComfortNode",
    "trajectory": "crane_twin.nodes.trajectory:TrajectoryNode",
    "viewer": "crane_twin.nodes.viewer:ViewerNode",
}


def parse_node_names(text: str) -> list[str]:
    """``"simulator,recorder"`` -> the names, each one of :data:`NODE_CLASSES`, none twice.

    Raises
    ------
    ValueError
        With the allowed names.
    """
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in NODE_CLASSES]
    if not names or unknown or len(set(names)) != len(names):
        raise ValueError(f"nodes {text!r}: give distinct names from {', '.join(NODE_CLASSES)}, separated by commas")
    return names


def node_class(name: str):
    """The node class of ``name``, imported only when asked for (the viewer's server is not small)."""
    module, cls = NODE_CLASSES[name].split(":")
    return getattr(importlib.import_module(module), cls)


def parse_receive_priority(argv: list[str]) -> tuple[int, list[str]]:
    """``--receive-priority N`` (1-99) taken off the front of ``argv``: (N or 0, the rest).

    Raises
    ------
    ValueError
        N missing, not an integer or outside 1-99.
    """
    if not argv or argv[0] != RECEIVE_PRIORITY_OPTION:
        return 0, argv
    text = argv[1] if len(argv) > 1 else ""
    if not text.isdigit() or not 1 <= int(text) <= 99:
        raise ValueError(f"{RECEIVE_PRIORITY_OPTION} {text!r}: give a SCHED_FIFO priority, an integer 1-99")
    return int(text), argv[2:]


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        names = parse_node_names(argv[0] if argv and not argv[0].startswith("-") else "")
        receive_priority, rest = parse_receive_priority(argv[1:])
    except ValueError as error:
        print(f"container: error: {error}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_USER_ERROR) from None
    factories = {name: node_class(name) for name in names}
    raise SystemExit(run_nodes(factories, "+".join(names), [sys.argv[0], *rest], receive_priority=receive_priority))


if __name__ == "__main__":
    main()
