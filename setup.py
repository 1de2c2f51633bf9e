"""ament_python package that is also pip-installable without a ROS install."""
import re
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "crane_twin"
HERE = Path(__file__).parent
# One version, read from package.xml, so setup.py never drifts from it.
VERSION = re.search(r"<version>([^<]+)</version>", (HERE / "package.xml").read_text()).group(1)

NODES = {
    "simulator": "crane_twin.nodes.simulator:main",
    "trajectory": "crane_twin.nodes.trajectory:main",
    "comfort": "crane_twin.nodes.comfort:main",
    "recorder": "crane_twin.nodes.recorder:main",
    "replay": "crane_twin.nodes.replay:main",
    "viewer": "crane_twin.nodes.viewer:main",
}

setup(
    name=PACKAGE,
    version=VERSION,
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={PACKAGE: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/foxglove", glob("foxglove/*.json")),
        (f"share/{PACKAGE}/urdf", ["urdf/crane.urdf"]),
    ],
    python_requires=">=3.11",
    install_requires=[
        "numpy>=1.26",
        "scipy>=1.11",
        "pyyaml>=6",
        "mcap>=1.6",
        "zstandard",  # MCAP chunk compression, imported by crane_twin.bag
        "lz4",
        "numba>=0.59",
        # numba.pycc links the ahead-of-time kernels through setuptools' distutils
        # (crane_twin.model.aot); Python >= 3.12 venvs no longer bring setuptools.
        "setuptools>=64",
        "matplotlib>=3.8",
        "tqdm>=4.60",  # crane-twin sweep's progress bar with the time left
        "fatpack>=0.7.8",  # rainflow counting (ASTM E1049-85) of crane-twin fatigue and the design rows' DELs
    ],
    extras_require={
        # PyPI wheels of ROS 2 Jazzy; a colcon user's apt ROS provides these instead.
        "ros": [
            "ros-jazzy-rclpy",
            "ros-jazzy-common-interfaces",
            "ros-jazzy-rmw-fastrtps-cpp",
        ],
        # crane-twin run/replay --view: the Foxglove WebSocket server.
        "view": ["foxglove-sdk>=0.30"],
        # pin (Pinocchio) and yourdfpy check the URDF and the dynamics independently (test/test_robot_*.py);
        # websockets + foxglove-sdk: the Foxglove WebSocket client test (test/test_viz.py)
        "test": ["pytest>=8", "rosbags>=0.10", "mcap-ros2-support>=0.5", "pin>=3", "yourdfpy>=0.0.56",
                 "websockets>=12", "foxglove-sdk>=0.30", "hypothesis>=6.100",
                 "rainflow>=3.3"],  # a second rainflow implementation the tests check fatpack's count against
        "dask": ["dask>=2024.1", "distributed>=2024.1"],
        "optimize": ["optuna>=5.0"],  # crane-twin optimize (TPE with Trial.set_constraint, new in 5.0)
    },
    zip_safe=True,
    maintainer="crane_twin developers",
    description="Forest crane digital twin and ISO 2631-1 / BS 6841 comfort evaluation",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [f"{name}={target}" for name, target in NODES.items()]
        + [f"crane-twin-{name}={target}" for name, target in NODES.items()]
        + ["crane-twin=crane_twin.cli:main"],
    },
)
