"""--out of every command: a folder holding anything the command did not write (a user's
notes, another command's report, --out . from a working folder) is refused in one line naming
it and --overwrite; --overwrite replaces only the command's own files; the command's own
earlier output is replaced whole (issue 18)."""
import json

import pytest

from crane_twin.cli import main
from crane_twin.outputs import manifest_name

CASE = "D1-F2-d20-F"
# Each command's arguments before --out; none of them gets as far as running when refused.
COMMANDS = {
    "simulate": ["simulate", CASE, "--duration", "1.2", "--quiet"],
    "run": ["run", "--case", CASE, "--duration", "1.5", "--quiet"],
    "analyze": ["analyze", "BAG"],
    "fatigue": ["fatigue", "BAG"],
    "study": ["study", "--in-process", "--cases", CASE, "--duration", "1.5", "--jobs", "1", "--no-plots"],
    "sweep": ["sweep", "--vary", "case.friction=1,2", "--cases", CASE, "--duration", "2", "--jobs", "1",
              "--quiet", "--no-plots"],
    "optimize": ["optimize", "--vary", "seat.support_damping[2]=60:240", "--objective", "sv_rms", "--cases", CASE,
                 "--budget", "2", "--batch", "2", "--duration", "2", "--jobs", "1", "--quiet", "--no-plots"],
}


def _snapshot(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _user_folder(folder):
    (folder / "sub").mkdir(parents=True)
    (folder / "thesis.txt").write_text("chapter 1\n")
    (folder / "sub" / "data.csv").write_text("1,2\n")
    return _snapshot(folder)


def _argv(command, out, tmp_path):
    bag = tmp_path / "in" / "x.mcap"  # analyze: checked for the output before the bag is read
    return [str(bag) if a == "BAG" else a for a in COMMANDS[command]] + ["--out", str(out)]


def _one_line(err):
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_folder_of_user_files_is_refused_and_left_as_it_was(command, tmp_path, capsys):
    if command == "optimize":
        pytest.importorskip("optuna")
    out = tmp_path / "mynotes"
    before = _user_folder(out)
    assert main(_argv(command, out, tmp_path)) == 2
    line = _one_line(capsys.readouterr().err)
    assert str(out) in line and "--overwrite" in line and "thesis.txt" in line, line
    assert _snapshot(out) == before


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_out_dot_in_a_working_folder_is_refused(command, tmp_path, capsys, monkeypatch):
    if command == "optimize":
        pytest.importorskip("optuna")
    work = tmp_path / "work"
    before = _user_folder(work)
    monkeypatch.chdir(work)
    argv = _argv(command, ".", tmp_path)
    assert main(argv) == 2
    line = _one_line(capsys.readouterr().err)
    assert str(work) in line and "--overwrite" in line, line
    assert _snapshot(work) == before


@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_overwrite_writes_beside_the_users_files(command, tmp_path, capsys):
    out = tmp_path / "mynotes"
    before = _user_folder(out)
    assert main(_argv(command, out, tmp_path) + ["--overwrite"]) == 0
    after = _snapshot(out)
    assert {k: v for k, v in after.items() if k in before} == before
    own = {"simulate": {"summary.json", "timeseries.npz", "report.json"},
           "sweep": {"results.json", "results.csv", "sweep.md", "sweep.html"}}[command]
    assert own <= set(after)
    # again, without --overwrite: still refused (the user's files are still there)
    assert main(_argv(command, out, tmp_path)) == 2
    assert "--overwrite" in _one_line(capsys.readouterr().err)


def test_own_earlier_output_and_out_dot_of_it_are_replaced(tmp_path, monkeypatch):
    out = tmp_path / "sim"
    assert main(_argv("simulate", out, tmp_path)) == 0
    first = json.loads((out / manifest_name("simulate")).read_text())
    assert set(first["files"]) == {"summary.json", "timeseries.npz", "report.json"}
    assert main(_argv("simulate", out, tmp_path)) == 0  # its own output: replaced, no --overwrite needed
    monkeypatch.chdir(out)
    inode = out.stat().st_ino
    assert main(_argv("simulate", ".", tmp_path)) == 0
    assert out.stat().st_ino == inode  # the working folder itself was not renamed away
    assert sorted(p.name for p in out.iterdir()) == sorted([manifest_name("simulate"), *first["files"]])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sim"]


def test_another_commands_output_is_not_taken_as_own(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(_argv("simulate", out, tmp_path)) == 0
    assert main(_argv("sweep", out, tmp_path)) == 2
    line = _one_line(capsys.readouterr().err)
    assert "summary.json" in line and "--overwrite" in line


def test_run_with_overwrite_keeps_the_users_files_and_its_own_rerun_replaces_only_its_own(tmp_path):
    """The one ROS run of this file: crane-twin run into a folder of user files with --overwrite."""
    out = tmp_path / "mynotes"
    before = _user_folder(out)
    argv = _argv("run", out, tmp_path) + ["--overwrite"]
    assert main(argv) == 0
    after = _snapshot(out)
    assert {k: v for k, v in after.items() if k in before} == before
    assert {"run.mcap", "metadata.yaml", "report.json", "logs/nodes.log"} <= set(after)
    assert not list(tmp_path.glob(".*"))  # no staging or backup folder left beside it
