"""crane_twin: a forest crane digital twin and operator vibration comfort.

Layers (numerics never import rclpy):

``crane_twin.model``    19-DOF multibody model, LuGre friction, RK4 stepper
``crane_twin.cycle``    the paper's operating cycle as drive setpoints
``crane_twin.comfort``  ISO 2631-1 / BS 6841 weightings and indices
``crane_twin.bag``      MCAP in rosbag2's layout: write, read, recover
``crane_twin.nodes``    thin rclpy nodes
``crane_twin.cli``      the ``crane-twin`` command
"""


def __getattr__(name):
    # Looked up on first use: importlib.metadata costs ~40 ms, an eighth of a
    # ``crane-twin simulate`` process's start-up, which seldom needs it.
    if name != "__version__":
        raise AttributeError(f"module 'crane_twin' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version("crane_twin")
    except PackageNotFoundError:  # running from a source tree that is not installed
        value = "0.0.0+unknown"
    globals()["__version__"] = value
    return value
