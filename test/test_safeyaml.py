"""Bounded, strict YAML for every file crane_twin reads (crane_twin.safeyaml), issue 11.

Each hostile file ends in one ConfigError / BagError line in bounded time
and memory: billion laughs, a 50 MB file, 100 000-deep nesting, non-UTF-8,
duplicate keys, a FIFO; and the same through load_parameters, a bag's
metadata.yaml and `crane-twin run --params`.
"""
import os
import resource
import subprocess
import sys
import time

import pytest

from crane_twin.errors import BagError, ConfigError
from crane_twin.model.parameters import default_config_path, load_parameters
from crane_twin.safeyaml import MAX_BYTES, MAX_DEPTH, load_yaml_file, load_yaml_text, loads_json

LAUGHS = ('a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
          + "".join(f"{chr(98 + i)}: &{chr(98 + i)} [" + ",".join(["*" + chr(97 + i)] * 9) + "]\n"
                    for i in range(8)))


def _one_line(error):
    text = str(error)
    assert "\n" not in text, text
    return text


def test_billion_laughs_is_refused_at_the_first_alias_in_bounded_time(tmp_path):
    path = tmp_path / "laughs.yaml"
    path.write_text(LAUGHS)
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="anchors and aliases") as info:
        load_parameters(path)
    assert time.perf_counter() - t0 < 1.0
    assert str(path) in _one_line(info.value) and "line 1" in str(info.value)


def test_fifty_megabyte_file_is_refused_from_its_size(tmp_path):
    path = tmp_path / "big.yaml"
    with open(path, "wb") as f:
        f.write(b"gravity: {value: 9.81, unit: m/s^2, origin: x}\n")
        f.write(b"# " + b"x" * (50 * 1024 * 1024) + b"\n")
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=f"more than the {MAX_BYTES} accepted"):
        load_parameters(path)
    assert time.perf_counter() - t0 < 1.0


def test_many_values_below_the_size_bound_are_refused_quickly():
    text = "x: [" + ",".join(["1.0"] * 1_000_000) + "]\n"   # 4 MB of numbers: 21 s to build unbounded
    assert len(text) <= MAX_BYTES
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="more than 50000 values"):
        load_yaml_text(text, "numbers.yaml")
    assert time.perf_counter() - t0 < 2.0


@pytest.mark.parametrize("text", ["a:\n" + "".join("  " * (i + 1) + f"k{i}:\n" for i in range(MAX_DEPTH + 5)),
                                  "[" * 100_000 + "]" * 100_000,
                                  "x: " + "{a: " * 100_000 + "1" + "}" * 100_000])
def test_deep_nesting_is_one_line_not_recursion_error(text):
    with pytest.raises(ConfigError) as info:
        load_yaml_text(text, "deep.yaml")
    assert "nest" in _one_line(info.value)


def test_nesting_up_to_the_bound_is_accepted():
    assert load_yaml_text("[" * MAX_DEPTH + "]" * MAX_DEPTH) is not None


def test_non_utf8_names_the_byte_and_offset(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("gravity: {value: 9.81, unit: m/s^2, origin: \"Müller\"}\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"not UTF-8 text \(byte 0xfc at offset 46\)") as info:
        load_parameters(path)
    _one_line(info.value)


def test_duplicate_key_names_the_key_and_both_lines(tmp_path):
    text = default_config_path().read_text()
    path = tmp_path / "dup.yaml"
    path.write_text(text + "gravity: {value: 0.0, unit: m/s^2, origin: \"second\"}\n")
    first = next(i for i, line in enumerate(text.splitlines(), 1) if line.startswith("gravity:"))
    last = len(text.splitlines()) + 1
    with pytest.raises(ConfigError, match=f"duplicate key 'gravity' at lines {first} and {last}"):
        load_parameters(path)
    with pytest.raises(ConfigError, match="duplicate key 'mass' at lines 2 and 3"):
        load_yaml_text("seat:\n  mass: 1\n  mass: 2\n")


@pytest.mark.parametrize("text, words", [
    ("a: [1, 2\n", "line 2"),
    ("a: 1" + "9" * 5000 + "\n", "4300 digits"),
    ("d: 2001-13-45\n", "month"),
    ("? [1]\n: 2\n", "plain value"),
    ("a: \x00\n", "control characters"),
    ("a: !!python/object:os.system x\n", "constructor"),
])
def test_every_parser_error_is_one_line(text, words):
    with pytest.raises(ConfigError, match=words) as info:
        load_yaml_text(text, "f.yaml")
    assert _one_line(info.value).startswith("f.yaml: ")


def test_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="not a regular file"):
        load_yaml_file(fifo)


def test_bag_error_class_for_bag_metadata():
    with pytest.raises(BagError, match="anchors"):
        load_yaml_text("a: &x 1\nb: *x\n", "metadata.yaml", error=BagError)


def test_json_depth_and_size_are_bounded():
    assert loads_json('{"a": ["[[[[", {"b": 1}]}') == {"a": ["[[[[", {"b": 1}]}
    with pytest.raises(ConfigError, match="deeper than 64"):
        loads_json("[" * 100_000 + "]" * 100_000, "record")
    with pytest.raises(ConfigError, match="not valid JSON"):
        loads_json("{", "record")


def test_metadata_yaml_with_aliases_is_a_warning_and_the_mcap_is_read(tmp_path):
    from crane_twin.bag import BagWriter, open_bag

    bag = tmp_path / "bag"
    with BagWriter(bag / "bag_0.mcap") as writer:
        writer.add_topic("/x", "std_msgs/msg/String")
    (bag / "metadata.yaml").write_text(LAUGHS)
    with open_bag(bag) as reader:
        assert any("anchors and aliases" in w for w in reader.warnings)
        assert "/x" in reader.topics()


def test_run_checks_params_files_before_starting_any_node(tmp_path, capsys):
    from crane_twin.cli import main

    bad = tmp_path / "p.yaml"
    bad.write_text("comfort:\n  ros__parameters:\n    tau_s: 1.0\n    tau_s: 2.0\n")
    assert main(["run", "--out", str(tmp_path / "out"), "--params", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "duplicate key 'tau_s' at lines 3 and 4" in err and "\n" not in err
    assert not (tmp_path / "out" / "logs" / "simulator.log").exists()
    bad.write_text("comfort: [1, 2]\n")
    assert main(["run", "--out", str(tmp_path / "out"), "--params", str(bad)]) == 2
    assert "ros__parameters" in capsys.readouterr().err


def test_billion_laughs_in_a_child_stays_small(tmp_path):
    """The memory bound measured: the child's peak RSS stays far below 1 GB."""
    path = tmp_path / "laughs.yaml"
    path.write_text(LAUGHS)
    code = ("import sys\nfrom crane_twin.model.parameters import load_parameters\n"
            "try:\n    load_parameters(sys.argv[1])\nexcept Exception as e:\n    print(type(e).__name__)\n")
    result = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=30)
    assert result.stdout.strip() == "ConfigError", result.stderr
    assert resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss < 1024 * 1024  # [kB]
