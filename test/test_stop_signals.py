"""SIGTERM and SIGHUP stop every command that starts processes as SIGINT does (issue 18):
the finished rows or files are kept, one line says what, exit 128 + signal, and nothing the
command started survives it. Survivors are found by an environment marker that the command
and every process it starts inherit (/proc/<pid>/environ)."""
import json
import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"
CASE = "D1-F2-d20-F"


def _survivors(marker):
    found = []
    for environ in Path("/proc").glob("[0-9]*/environ"):
        try:
            if marker.encode() in environ.read_bytes():
                stat = (environ.parent / "stat").read_text()
                if stat[stat.rindex(")") + 2] != "Z":
                    found.append((environ.parent.name, (environ.parent / "cmdline").read_bytes()[:200]))
        except OSError:
            continue
    return found


def _start(args, marker):
    env = dict(os.environ, CRANE_TWIN_TEST_MARKER=marker)
    return subprocess.Popen([sys.executable, "-c", CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)


def _stop(proc, sig, marker, timeout=120):
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=timeout)
    deadline = time.monotonic() + 5.0  # a process in its last instructions after the command exited
    while _survivors(marker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _survivors(marker), (_survivors(marker), err[-3000:])
    assert "Traceback" not in err, err[-3000:]
    return out, err


def _wait_for(predicate, timeout=180):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, "the command did not get under way"
        time.sleep(0.1)


def _workers_started(marker, n):
    return lambda: len(_survivors(marker)) >= n


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sweep_on_two_workers_stops_on_sigterm_and_sighup_keeping_its_rows(tmp_path, sig):
    marker = uuid.uuid4().hex
    out = tmp_path / "sweep"
    proc = _start(["sweep", "--vary", "seat.support_stiffness[2]=4e3:16e3:6", "--cases", CASE, "--duration", "3",
                   "--jobs", "2", "--out", str(out), "--quiet", "--no-plots"], marker)
    # the command, the forkserver, the resource tracker and two workers
    _wait_for(_workers_started(marker, 5))
    time.sleep(1.0)
    _out, err = _stop(proc, sig, marker)
    assert proc.returncode == 128 + sig, err
    lines = [line for line in err.splitlines() if "interrupted" in line]
    assert len(lines) == 1 and signal.Signals(sig).name in lines[0] and "results.csv" in lines[0], err
    assert (out / "results.csv").is_file() and (out / "results.json").is_file()


def test_optimize_stops_on_sigterm_keeping_its_runs(tmp_path):
    pytest.importorskip("optuna")
    marker = uuid.uuid4().hex
    out = tmp_path / "opt"
    proc = _start(["optimize", "--vary", "seat.support_damping[2]=60:240", "--objective", "sv_rms",
                   "--cases", CASE, "--budget", "8", "--batch", "2", "--duration", "3", "--jobs", "2",
                   "--out", str(out), "--quiet", "--no-plots"], marker)
    _wait_for(_workers_started(marker, 5))
    time.sleep(1.0)
    _out, err = _stop(proc, signal.SIGTERM, marker)
    assert proc.returncode == 143, err
    lines = [line for line in err.splitlines() if "interrupted" in line]
    assert len(lines) == 1 and "SIGTERM" in lines[0] and "results.json" in lines[0], err
    assert (out / "results.json").is_file()


def test_run_stops_on_sigterm_with_no_node_left(tmp_path):
    marker = uuid.uuid4().hex
    out = tmp_path / "run"
    proc = _start(["run", "--case", CASE, "--duration", "30", "--out", str(out), "--quiet"], marker)
    _wait_for(lambda: list(tmp_path.glob(".staging-run-*/run.mcap")))
    time.sleep(1.0)
    _out, err = _stop(proc, signal.SIGTERM, marker)
    assert proc.returncode == 143, err[-3000:]
    lines = [line for line in err.splitlines() if "interrupted" in line]
    assert len(lines) == 1 and "SIGTERM" in lines[0] and "kept what it wrote" in lines[0], err[-3000:]
    assert (out / "run.mcap").is_file()


def test_study_stops_on_sigterm_keeping_what_its_cases_wrote(tmp_path):
    marker = uuid.uuid4().hex
    out = tmp_path / "study"
    proc = _start(["study", "--cases", CASE, "--duration", "30", "--jobs", "1", "--out", str(out), "--no-plots"],
                  marker)
    _wait_for(lambda: list(tmp_path.glob(f".staging-study-*/.staging-{CASE}-*/run.mcap")))
    time.sleep(1.0)
    _out, err = _stop(proc, signal.SIGTERM, marker)
    assert proc.returncode == 143, err[-3000:]
    lines = [line for line in err.splitlines() if "crane-twin study: interrupted" in line]
    assert len(lines) == 1 and "SIGTERM" in lines[0] and str(out) in lines[0], err[-3000:]
    assert (out / CASE / "run.mcap").is_file(), sorted(p.name for p in out.rglob("*"))
    assert not list(tmp_path.glob(".staging-*"))


def test_replay_stops_on_sigterm_while_playing(tmp_path):
    from crane_twin.cli import main

    bag = tmp_path / "sim"
    assert main(["run", "--case", CASE, "--duration", "1.5", "--out", str(bag), "--quiet"]) == 0
    # 1.5 s: the crane has not moved; online (the comfort node) and offline (analyze) say "at rest"
    assert main(["analyze", str(bag / "run.mcap"), "--out", str(tmp_path / "a"), "--no-plots"]) == 0
    online, offline = (json.loads((d / "report.json").read_text()) for d in (bag, tmp_path / "a"))
    for report in (online, offline):
        assert report["at_rest"] is True and report["sv_rms"] is None and report["comfort_class"] is None
        assert all(report["locations"][loc][ax]["crest_factor"] is None for loc in report["locations"] for ax in "xyz")
    with socket.socket() as probe:  # a free port for the viewer
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    marker = uuid.uuid4().hex
    proc = _start(["replay", str(bag / "run.mcap"), "--loop", "--rate", "0.2", "--view", "--view-port", str(port)],
                  marker)
    first = proc.stderr.readline()  # printed once the node is up, right before playing
    assert "Foxglove: open" in first, first
    time.sleep(1.0)
    out, err = _stop(proc, signal.SIGTERM, marker, timeout=60)
    assert proc.returncode == 143, err
    assert "interrupted by SIGTERM" in out, (out, err)
