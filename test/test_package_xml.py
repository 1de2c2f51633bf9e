"""package.xml's rosdep keys exist, and every third-party import has a key or is a declared pip-only package.

The list of existing keys (test/data/rosdep_keys.txt) was taken from the
rosdistro database at the commit its header names; a key missing there makes
``rosdep install --from-paths .`` fail on a ROS machine.
"""
import ast
import functools
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEPEND_TAGS = ("depend", "exec_depend", "test_depend", "build_depend", "buildtool_depend", "build_export_depend")

#: top-level import -> rosdep key, for code that ships (crane_twin/)
RUNTIME = {
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib", "numba": "python3-numba", "tqdm": "python3-tqdm",
    "psutil": "python3-psutil", "PIL": "python3-pil", "pandas": "python3-pandas",
    **{name: name for name in ("rclpy", "builtin_interfaces", "rosgraph_msgs", "std_msgs", "sensor_msgs",
                               "geometry_msgs", "trajectory_msgs", "diagnostic_msgs", "rcl_interfaces",
                               "tf2_msgs", "visualization_msgs", "ament_index_python")},
}
#: top-level import -> rosdep key, for the tests only
TEST = {
    "pytest": "python3-pytest", "hypothesis": "python3-hypothesis", "rosbags": "python3-rosbags-pip",
    "mcap_ros2": "mcap-ros2-support", "pinocchio": "pinocchio", "yourdfpy": "python3-yourdfpy-pip",
    "websockets": "python3-websockets", "websocket": "python3-websocket",
}
#: top-level import -> PyPI name, for packages the rosdep database has no key for (README says: pip)
PIP_ONLY = {"mcap": "mcap", "zstandard": "zstandard", "lz4": "lz4", "dask": "dask", "distributed": "distributed",
            "optuna": "optuna", "foxglove": "foxglove-sdk", "fatpack": "fatpack", "rainflow": "rainflow", "grimp": "grimp"}


def package_keys():
    tree = ET.parse(ROOT / "package.xml")
    return {tag: [e.text.strip() for e in tree.getroot().iter(tag)] for tag in DEPEND_TAGS}


def known_keys():
    lines = (ROOT / "test" / "data" / "rosdep_keys.txt").read_text().splitlines()
    header = "\n".join(line for line in lines if line.startswith("#"))
    keys = {line.split()[0]: line.split()[1] for line in lines if line.strip() and not line.startswith("#")}
    return header, keys


@functools.cache
def third_party_imports(folder):
    """Top-level modules imported (or pytest.importorskip'ed) by the .py files under ``folder``."""
    local = {p.stem for p in (ROOT / "test").glob("*.py")} | {"crane_twin"}
    found = {}
    for path in sorted((ROOT / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            elif (isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "importorskip"
                  and node.args and isinstance(node.args[0], ast.Constant)):
                names = [node.args[0].value]
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top not in local:
                    found.setdefault(top, str(path.relative_to(ROOT)))
    return found


def test_every_key_exists_in_the_rosdep_database():
    header, keys = known_keys()
    assert re.search(r"github\.com/ros/rosdistro, commit [0-9a-f]{40}", header)
    assert "rosdep/python.yaml" in header and "rosdep/base.yaml" in header
    assert set(keys.values()) <= {"rosdep/python.yaml", "rosdep/base.yaml", "jazzy/distribution.yaml"}
    for tag, names in package_keys().items():
        for name in names:
            assert name in keys, f"package.xml <{tag}>{name}: not a rosdep key (see test/data/rosdep_keys.txt)"
    for bad in ("python3-mcap-pip", "python3-numba-pip", "python3-zstandard", "python3-lz4",
                "python3-mcap-ros2-support-pip", "python3-dask", "python3-distributed"):
        assert bad not in keys


def test_every_import_has_a_key_or_is_pip_only():
    deps = package_keys()
    exec_keys = set(deps["exec_depend"]) | set(deps["depend"])
    test_keys = exec_keys | set(deps["test_depend"])
    for module, where in third_party_imports("crane_twin").items():
        assert module in RUNTIME or module in PIP_ONLY, f"{where} imports {module}: add its rosdep key (or pip-only) here"
        if module in RUNTIME:
            assert RUNTIME[module] in exec_keys, f"{where} imports {module}: package.xml needs <exec_depend>{RUNTIME[module]}"
    for module, where in third_party_imports("test").items():
        key = RUNTIME.get(module) or TEST.get(module)
        assert key or module in PIP_ONLY, f"{where} imports {module}: add its rosdep key (or pip-only) here"
        if key:
            assert key in test_keys, f"{where} imports {module}: package.xml needs <test_depend>{key}"


def test_pip_only_packages_are_in_setup_and_readme():
    _, keys = known_keys()
    setup = (ROOT / "setup.py").read_text()
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Dependencies"):]
    section = section[:section.index("\n## ", 4)]
    for module, pypi in PIP_ONLY.items():
        assert f"python3-{pypi}" not in keys and f"python3-{pypi}-pip" not in keys  # else use the key
        if module in third_party_imports("crane_twin") or module in third_party_imports("test"):
            assert f'"{pypi}' in setup, f"setup.py must require {pypi}"
            assert pypi in section, f"README 'Dependencies' must say {pypi} comes from pip"
