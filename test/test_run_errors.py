"""User errors at the CLI's edges: one message naming the problem and what is allowed, exit 2,
no traceback, and what the output directory already held stays as it was."""
import pytest

from crane_twin.cases import CASE_NAMES
from crane_twin.cli import main as cli_main


@pytest.fixture
def out(tmp_path):
    """An output directory holding a previous run's files."""
    d = tmp_path / "X"
    d.mkdir()
    for name in ("report.json", "run.mcap", "keep.txt"):
        (d / name).write_text(f"previous {name}\n")
    return d


def _one_error_line(capsys, command):
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"crane-twin {command}: error: "), err
    assert "Traceback" not in err
    return lines[0]


def _untouched(out):
    for name in ("report.json", "run.mcap", "keep.txt"):
        assert (out / name).read_text() == f"previous {name}\n", name


@pytest.mark.parametrize("argv, words", [
    (["run", "--case", "D9-F1-d0-F"], ["'D9-F1-d0-F'", *CASE_NAMES]),
    (["run", "--config", "/nonexistent.yaml"], ["--config /nonexistent.yaml", "no such file", "crane.yaml"]),
    # --overwrite: X holds files analyze did not write, which alone would be refused first
    (["analyze", "/etc/hostname", "--overwrite"], ["/etc/hostname", "not an MCAP file", ".mcap file or a rosbag2 directory"]),
    (["analyze", "missing.mcap", "--overwrite"], ["missing.mcap", "does not exist", ".mcap file or a rosbag2 directory"]),
    (["study", "--case", "NOPE"], ["'NOPE'", *CASE_NAMES]),
    (["run", "--lockstep"], ["--lockstep", "add --without trajectory"]),
    (["run", "--lockstep", "--without", "trajectory", "--real-time"], ["--lockstep and --real-time"]),
])
def test_a_user_error_is_one_clear_line_and_leaves_the_output_alone(argv, words, out, capsys):
    code = cli_main([*argv, "--out", str(out)])
    assert code == 2
    line = _one_error_line(capsys, argv[0])
    for word in words:
        assert word in line
    _untouched(out)
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt", "report.json", "run.mcap"]


def test_replay_of_a_missing_bag(capsys):
    assert cli_main(["replay", "missing.mcap"]) == 2
    line = _one_error_line(capsys, "replay")
    assert "missing.mcap" in line and "does not exist" in line and ".mcap file or a rosbag2 directory" in line
