"""simulate, analyze, study write through staged folders: a failed or interrupted command
leaves the old --out byte-identical; an unwritable --out is one line, exit 2 (issue 11)."""
import json
import os
import resource
import signal
import subprocess
import sys

import pytest

from crane_twin.cli import main
from crane_twin.outputs import manifest_name

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"


def _snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def old_out(tmp_path, request):
    """An earlier output of the command the test is about (its name says which)."""
    out = tmp_path / "out"
    (out / "logs").mkdir(parents=True)
    (out / "summary.json").write_text('{"old": true}\n')
    (out / "report.json").write_text('{"sv_rms": 0.15}\n')
    (out / "logs" / "a.log").write_bytes(b"\x00old")
    files = ["summary.json", "report.json", "logs/a.log"]
    command = next((c for c in ("analyze", "study") if f"test_{c}_" in request.node.name), "simulate")
    (out / manifest_name(command)).write_text(json.dumps({"command": command, "files": files}))
    return out


def _cli(*args, timeout=300, preexec_fn=None):
    return subprocess.Popen([sys.executable, "-c", CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=preexec_fn, env=dict(os.environ))


def _error_line(err):
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert "Traceback" not in err, err
    assert len(lines) == 1, err
    return lines[0]


def test_simulate_failing_on_its_config_keeps_the_old_out(old_out, tmp_path, capsys):
    before = _snapshot(old_out)
    bad = tmp_path / "bad.yaml"
    bad.write_text("gravity: 1\ngravity: 2\n")
    assert main(["simulate", "--out", str(old_out), "--config", str(bad), "--duration", "0.01", "--quiet"]) == 2
    assert "duplicate key 'gravity' at lines 1 and 2" in _error_line(capsys.readouterr().err)
    assert _snapshot(old_out) == before


def _no_big_files():
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # a write past the limit fails with EFBIG instead
    resource.setrlimit(resource.RLIMIT_FSIZE, (600, 600))


def test_simulate_whose_write_fails_keeps_the_old_out_and_says_so(old_out):
    """A full disk, as RLIMIT_FSIZE makes one: OSError at the write -> one line naming --out."""
    before = _snapshot(old_out)
    proc = _cli("simulate", "--out", str(old_out), "--duration", "0.02", "--quiet", preexec_fn=_no_big_files)
    _out, err = proc.communicate(timeout=300)
    assert proc.returncode == 2, err
    line = _error_line(err)
    assert f"cannot write the results for {old_out}" in line and "unchanged" in line
    assert _snapshot(old_out) == before
    assert sorted(p.name for p in old_out.parent.iterdir()) == ["out"]  # no staging folder left


def test_simulate_interrupted_keeps_the_old_out_then_a_full_one_replaces_it(old_out):
    before = _snapshot(old_out)
    proc = _cli("simulate", "--out", str(old_out), "--duration", "5")
    for line in proc.stderr:          # the banner: the simulation is under way
        if "at 10 kHz" in line:
            break
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert _snapshot(old_out) == before
    assert main(["simulate", "--out", str(old_out), "--duration", "0.02", "--quiet"]) == 0
    # replaced whole: the old report.json and logs/ are gone (0.02 s is too short for a report)
    assert sorted(p.name for p in old_out.iterdir()) == [manifest_name("simulate"), "summary.json", "timeseries.npz"]


def test_out_under_a_file_is_one_line(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert main(["simulate", "--out", str(tmp_path / "file" / "out"), "--duration", "0.01", "--quiet"]) == 2
    assert "is a file, not a folder" in _error_line(capsys.readouterr().err)


def _chattr(flag, path):
    try:
        return subprocess.run(["chattr", flag, str(path)], capture_output=True).returncode == 0
    except FileNotFoundError:
        return False


@pytest.mark.parametrize("where", ["out", "parent"])
def test_immutable_out_or_parent_holding_an_old_report_is_one_line(old_out, capsys, where):
    """Root ignores permission bits, so the unwritable folder is made immutable (chattr +i)."""
    folder = old_out if where == "out" else old_out.parent
    if not _chattr("+i", folder):
        pytest.skip("chattr +i not available here (needs CAP_LINUX_IMMUTABLE and ext4/xfs/btrfs)")
    try:
        before = _snapshot(old_out)
        code = main(["simulate", "--out", str(old_out), "--duration", "0.01", "--quiet"])
        err = capsys.readouterr().err
    finally:
        _chattr("-i", folder)
    assert code == 2
    assert str(old_out.parent) in _error_line(err) or str(old_out) in _error_line(err)
    assert _snapshot(old_out) == before


def test_analyze_failing_keeps_the_old_out(old_out, tmp_path, capsys):
    before = _snapshot(old_out)
    assert main(["analyze", str(tmp_path / "missing.mcap"), "--out", str(old_out)]) == 2
    assert "does not exist" in _error_line(capsys.readouterr().err)
    assert main(["analyze", str(tmp_path / "a.mcap"), str(tmp_path / "b.mcap"), "--out", str(old_out)]) == 2
    assert "none of the 2 bags" in capsys.readouterr().err
    assert _snapshot(old_out) == before


def test_analyze_refuses_an_out_that_holds_its_bag(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "run.mcap").write_bytes(b"x")
    assert main(["analyze", str(tmp_path / "run" / "run.mcap"), "--out", str(tmp_path / "run")]) == 2
    assert "holds the bag" in _error_line(capsys.readouterr().err)
    assert (tmp_path / "run" / "run.mcap").read_bytes() == b"x"


def test_study_whose_every_case_fails_keeps_earlier_results(old_out):
    before = _snapshot(old_out)
    proc = _cli("study", "--out", str(old_out), "--domain-base", "2", "--cases", "D1-F1-d0-E",
                "--run-arg=--no-such-option", "--no-plots")
    _out, err = proc.communicate(timeout=300)
    assert proc.returncode == 2, err
    assert "every case failed" in err and "unchanged" in err and "Traceback" not in err
    assert _snapshot(old_out) == before
    assert sorted(p.name for p in old_out.parent.iterdir()) == ["out"]


def test_read_only_out_is_refused_for_a_user_without_override(old_out, capsys):
    old_out.chmod(0o555)
    try:
        if os.access(old_out, os.W_OK):
            pytest.skip("running with CAP_DAC_OVERRIDE (root): see the chattr test above")
        before = _snapshot(old_out)
        assert main(["simulate", "--out", str(old_out), "--duration", "0.01", "--quiet"]) == 2
        assert "is read-only" in _error_line(capsys.readouterr().err)
        assert _snapshot(old_out) == before
    finally:
        old_out.chmod(0o755)
