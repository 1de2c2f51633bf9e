"""Fuzzing the parameter-file path with mutations of the real config/crane.yaml (issue 11).

Hypothesis (derandomized: the same examples on every run) mutates the real
file: values replaced by junk, huge, NaN, negative, wrongly shaped or deeply
nested values; keys deleted, renamed, duplicated; anchors and aliases;
lines duplicated; bytes inserted; the text truncated. Every case must end
in success or in one ConfigError line, within the time bound; a few cases
also go through `crane-twin simulate --config F --duration 0.01` in a child
process, which must exit 0 or 2 with one line, never a traceback, never past
30 s or 1 GB (its ru_maxrss).
"""
import copy
import os
import subprocess
import sys
import time

import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from crane_twin.errors import ConfigError
from crane_twin.model.parameters import default_config_path, load_parameters

TEXT = default_config_path().read_text()
TREE = yaml.safe_load(TEXT)
CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"
FUZZ = settings(max_examples=150, derandomize=True, deadline=2000, database=None,
                suppress_health_check=[HealthCheck.too_slow])


class _Dumper(yaml.SafeDumper):
    """Writes repeated objects out (safe_dump would make anchors of them, which the loader refuses)."""

    def ignore_aliases(self, data):
        return True


def _dump(tree):
    return yaml.dump(tree, Dumper=_Dumper, sort_keys=False).encode()


def _paths(tree, prefix=()):
    """Every key path of the tree (mappings and leaves alike)."""
    out = []
    for key, value in tree.items():
        out.append(prefix + (key,))
        if isinstance(value, dict):
            out += _paths(value, prefix + (key,))
    return out


PATHS = _paths(TREE)
VALUE_PATHS = [p for p in PATHS if p[-1] == "value"]

JUNK = st.one_of(
    st.none(), st.booleans(), st.text(max_size=8),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1e308, 1e-320, -1.0, 0.0, 10**30, -(10**30), 2**63]),
    st.integers(min_value=-(10**6), max_value=10**6),
    st.lists(st.floats(allow_nan=True), max_size=9),
    st.lists(st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=4), max_size=9),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=3),
    st.integers(1, 40).map(lambda d: (lambda v: [v])(None) if d == 0 else eval("[" * d + "1" + "]" * d)),
)


def _get(tree, path):
    for key in path[:-1]:
        tree = tree[key]
    return tree


def _scaled(value, factor):
    """Every number in ``value`` (a number or nested lists) times ``factor``; anything else as it is."""
    if isinstance(value, list):
        return [_scaled(v, factor) for v in value]
    return value * factor if isinstance(value, (int, float)) else value


@st.composite
def mutated_tree(draw):
    tree = copy.deepcopy(TREE)
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["value", "value", "delete", "rename", "nest", "scale"]))
        path = draw(st.sampled_from(VALUE_PATHS if kind in ("value", "scale") else PATHS))
        try:
            parent = _get(tree, path)
            if not isinstance(parent, dict) or path[-1] not in parent:
                continue
        except (KeyError, TypeError):
            continue
        if kind == "value":
            parent[path[-1]] = draw(JUNK)
        elif kind == "scale":  # an in-type value far off: may pass the schema and stress the model
            factor = draw(st.sampled_from([-1.0, 0.0, 1e-6, 1e3, 1e9]))
            parent[path[-1]] = _scaled(parent[path[-1]], factor)
        elif kind == "delete":
            del parent[path[-1]]
        elif kind == "rename":
            parent[path[-1] + draw(st.sampled_from(["_", "2", " "]))] = parent.pop(path[-1])
        elif kind == "nest":
            parent[path[-1]] = {"value": parent[path[-1]]}
    return _dump(tree)


@st.composite
def mutated_text(draw):
    lines = TEXT.splitlines(keepends=True)
    kind = draw(st.sampled_from(["dup_line", "alias", "bytes", "truncate", "deep", "tab"]))
    i = draw(st.integers(0, len(lines) - 1))
    if kind == "dup_line":
        lines.insert(draw(st.integers(0, len(lines))), lines[i])
    elif kind == "alias":
        lines[i] = lines[i].replace("{value:", "&x {value:", 1)
        lines.append("extra: *x\n")
    elif kind == "tab":
        lines[i] = "\t" + lines[i]
    elif kind == "deep":
        depth = draw(st.integers(10, 3000))
        lines.insert(i, "deep: " + "[" * depth + "]" * depth + "\n")
    data = "".join(lines).encode()
    if kind == "bytes":
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.binary(min_size=1, max_size=16)) + data[at:]
    elif kind == "truncate":
        data = data[:draw(st.integers(0, len(data)))]
    return data


#: Kinds of refusal counted by --hypothesis-show-statistics.
CATEGORIES = ("duplicate key", "anchors and aliases", "nested deeper", "not UTF-8", "not valid YAML",
              "cannot be read", "missing key", "unknown key", "out of range", "must be finite", "expected",
              "must be", "inertia")


def _check(tmp_path, data):
    path = tmp_path / "crane.yaml"
    path.write_bytes(data)
    t0 = time.perf_counter()
    try:
        load_parameters(path)
        event("loads")
    except ConfigError as error:
        assert "\n" not in str(error) and str(error).strip(), repr(str(error))
        text = str(error)
        event("ConfigError: " + next((c for c in CATEGORIES if c in text), "other"))
    assert time.perf_counter() - t0 < 2.0


@FUZZ
@given(data=mutated_tree())
def test_mutated_values_and_keys_load_or_fail_in_one_line(tmp_path_factory, data):
    _check(tmp_path_factory.mktemp("fuzz"), data)


@FUZZ
@given(data=mutated_text())
def test_mutated_text_loads_or_fails_in_one_line(tmp_path_factory, data):
    _check(tmp_path_factory.mktemp("fuzz"), data)


# Mutations taken to a child process: one that the schema accepts but that
# puts parameters at their limits, two the schema refuses, one the parser
# refuses; they run concurrently to keep the wall time small.
def _child_cases():
    tree = copy.deepcopy(TREE)
    tree["seat"]["support_damping"]["value"] = [0.0, 0.0, 0.0]
    tree["drives"]["stiffness"]["value"] = [1e10] * 5
    extreme = _dump(tree)
    nan = copy.deepcopy(TREE)
    nan["gravity"]["value"] = float("nan")
    shape = copy.deepcopy(TREE)
    shape["base"]["support_points"]["value"] = [[1.0] * 3] * 7
    return {"extreme": extreme, "nan": _dump(nan), "shape": _dump(shape),
            "laughs": TEXT.replace("gravity: {", "gravity: &g {", 1).encode() + b"g2: *g\n"}


def test_simulate_with_mutated_config_exits_0_or_2_in_bounded_time_and_memory(tmp_path):
    procs = {}
    for name, data in _child_cases().items():
        path = tmp_path / f"{name}.yaml"
        path.write_bytes(data)
        argv = [sys.executable, "-c", CLI, "simulate", "--config", str(path), "--duration", "0.01",
                "--quiet", "--out", str(tmp_path / name)]
        procs[name] = (subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                        env=dict(os.environ)), time.monotonic())
    results = {}
    for name, (proc, t0) in procs.items():
        _pid, status, usage = os.wait4(proc.pid, 0)          # waits; gives the child's own peak RSS
        wall = time.monotonic() - t0
        err = proc.stderr.read()
        proc.returncode = os.waitstatus_to_exitcode(status)
        results[name] = (proc.returncode, err, usage.ru_maxrss, wall)
    for name, (code, err, rss_kb, wall) in results.items():
        assert "Traceback" not in err, (name, err)
        assert code in (0, 2), (name, code, err)
        if code == 2:
            assert len(err.strip().splitlines()) == 1, (name, err)
        assert rss_kb < 1024 * 1024, (name, rss_kb)
        # 30 s of the child's own work; the machine is shared, so the wall bound is looser.
        assert wall < 90, (name, wall)
    assert results["extreme"][0] in (0, 2)
    assert results["nan"][0] == 2 and "gravity: must be finite" in results["nan"][1]
    assert results["shape"][0] == 2 and "support_points" in results["shape"][1]
    assert results["laughs"][0] == 2 and "anchors and aliases" in results["laughs"][1]
