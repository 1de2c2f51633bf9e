"""ament_python package that is also pip-installable without a ROS install.

The model core (crane_twin/model/core/*.hpp, bound by pybind11) is compiled by setuptools' build_ext:
``pip install -e .`` (the Makefile's venv step), ``pip install .`` and colcon's ``setup.py`` build all
build it. Without a C++ compiler or pybind11 the build stops with one line naming what is missing.
"""
import hashlib
import os
import re
import shutil
import sys
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

try:
    from pybind11.setup_helpers import Pybind11Extension, build_ext
except ImportError:
    sys.exit("crane_twin: building the model core needs pybind11 (pip install 'pybind11>=2.12'; "
             "Debian/ROS: apt-get install pybind11-dev python3-pybind11)")

PACKAGE = "crane_twin"
HERE = Path(__file__).parent
# One version, read from package.xml, so setup.py never drifts from it.
VERSION = re.search(r"<version>([^<]+)</version>", (HERE / "package.xml").read_text()).group(1)

CORE = HERE / "crane_twin" / "model" / "core"
CORE_SOURCES = sorted(CORE.glob("*.[ch]pp"))
# No fused multiply-adds (the setpoints and the decimator's filter are bit for bit numpy's and scipy's
# arithmetic, and the dynamics keep one order of operations whatever the instruction set);
# -fno-math-errno only lets sqrt be one instruction, it changes no value. -march=native: the core is
# built where it runs (pip install, colcon), for that CPU's instructions, as numba's JIT did;
# CRANE_TWIN_PORTABLE=1 builds for any x86-64 / arm64 instead (a venv to be moved to another CPU).
CORE_FLAGS = ["-O3", "-ffp-contract=off", "-fno-math-errno"]
if not os.environ.get("CRANE_TWIN_PORTABLE"):
    CORE_FLAGS.append("-march=native")
# What the compiled core is built from, for cache keys of its results (the static equilibrium):
# the sources' hash, then the flags'.
SOURCES_HASH = hashlib.sha256(b"\0".join(p.read_bytes() for p in CORE_SOURCES)).hexdigest()[:16]
BUILD_ID = f"{SOURCES_HASH}-{hashlib.sha256(' '.join(CORE_FLAGS).encode()).hexdigest()[:8]}"
CORE_EXTENSION = Pybind11Extension(
    "crane_twin._core",
    [str((CORE / "bindings.cpp").relative_to(HERE))],
    include_dirs=[str(CORE.relative_to(HERE))],
    depends=[str(p.relative_to(HERE)) for p in CORE_SOURCES],
    cxx_std=17,
    extra_compile_args=CORE_FLAGS,
    define_macros=[("CRANE_CORE_BUILD_ID", f'"{BUILD_ID}"')],
)


class BuildCore(build_ext):
    """build_ext that names a missing compiler in one line instead of a compiler traceback."""

    def build_extensions(self):
        compiler = getattr(self.compiler, "compiler_cxx", None) or ["c++"]
        if shutil.which(compiler[0]) is None:
            sys.exit(f"crane_twin: no C++17 compiler ({compiler[0]!r} not found) to build the model core; "
                     "install one (Debian: apt-get install g++)")
        super().build_extensions()


NODES = {
    "simulator": "crane_twin.nodes.simulator:main",
    "trajectory": "crane_twin.nodes.trajectory:main",
    "comfort": "crane_twin.nodes.comfort:main",
    "recorder": "crane_twin.nodes.recorder:main",
    "replay": "crane_twin.cli.replay:node_main",
    "viewer": "crane_twin.nodes.viewer:main",
}

setup(
    name=PACKAGE,
    version=VERSION,
    packages=find_packages(exclude=["test", "test.*"]),
    ext_modules=[CORE_EXTENSION],
    cmdclass={"build_ext": BuildCore},
    package_data={PACKAGE: ["py.typed", "model/antialias_designs.json", "comfort/weighting_designs.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")),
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
        # websockets + foxglove-sdk: the Foxglove WebSocket client test (test/test_viz.py);
        # cmeel-eigen: Eigen's headers, for the Pinocchio C++ comparison of benchmarks/bench_model.py
        "test": ["pytest>=8", "rosbags>=0.10", "mcap-ros2-support>=0.5", "pin>=3", "yourdfpy>=0.0.56",
                 "websockets>=12", "foxglove-sdk>=0.30", "hypothesis>=6.100", "cmeel-eigen>=3.4",
                 "rainflow>=3.3",  # a second rainflow implementation the tests check fatpack's count against
                 # make test-fast: both cores (xdist), the linter (configured in pyproject.toml) and the
                 # layer contracts (grimp, test/test_layers.py)
                 "pytest-xdist>=3.5", "ruff>=0.6", "grimp>=3.4"],
        "dask": ["dask>=2024.1", "distributed>=2024.1"],
        "optimize": ["optuna>=5.0"],  # crane-twin optimize (TPE with Trial.set_constraint, new in 5.0)
    },
    zip_safe=False,
    maintainer="crane_twin developers",
    description="Forest crane digital twin and ISO 2631-1 / BS 6841 comfort evaluation",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [f"{name}={target}" for name, target in NODES.items()]
        + [f"crane-twin-{name}={target}" for name, target in NODES.items()]
        + ["crane-twin=crane_twin.cli:main",
           # the example controller (docs/ros.md, "Lock-step"): `ros2 run crane_twin example_controller`
           "example_controller=crane_twin.examples.controller:main",
           "crane-twin-example-controller=crane_twin.examples.controller:main"],
    },
)
