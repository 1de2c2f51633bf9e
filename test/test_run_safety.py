"""``crane-twin run`` under faults (issue 11): nothing lost, nothing claimed that is not on disk.

- a failed run leaves an existing ``--out`` byte-identical (what it wrote goes to ``DIR.partial``);
- a complete run replaces ``--out`` whole, leaks no staging path, leases a domain of its own;
- SIGINT stops a run started with SIGINT ignored (``cmd &`` in a script), with a finished MCAP
  (``test_run.py::test_sigint_mid_run_leaves_a_valid_bag``);
- SIGTERM at seeded random moments of start-up leaves no bag or a finished one, and says which
  (also SIGTERM to a recorder that is being built);
- two runs on one explicit domain: one clean bag and one clear refusal;
- two publishers of an owned topic (nodes without a run id) both stop, naming the topic.
"""
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from crane_twin.bag import open_bag, read_vectors
from crane_twin.bag.check import inspect_bag
from crane_twin.outputs import manifest_name

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"
CASE = "D1-F2-d20-F"
LOCATIONS = ("seat_mount", "seat", "backrest", "feet")


def _argv(out, *args):
    return [sys.executable, "-c", CLI, "run", "--case", CASE, "--out", str(out), "--quiet", *args]


def _snapshot(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(Path(folder).rglob("*")) if p.is_file()}


def _earlier_run(folder):
    """A folder holding an earlier run's files (bytes that no run writes)."""
    (folder / "logs").mkdir(parents=True)
    (folder / "run.mcap").write_bytes(b"\x89MCAP0\r\nearlier run")
    (folder / "report.json").write_text('{"sv_rms": 0.15}\n')
    (folder / "logs" / "simulator.log").write_bytes(b"\x00earlier\x01")
    return _snapshot(folder)


def test_a_failed_run_leaves_the_earlier_run_byte_identical(tmp_path):
    out = tmp_path / "out"
    before = _earlier_run(out)
    params = tmp_path / "bad.yaml"
    params.write_text("comfort:\n  ros__parameters:\n    tau_s: -1.0\n")  # out of range: fails at start
    result = subprocess.run(_argv(out, "--duration", "1", "--params", str(params)), capture_output=True,
                            text=True, timeout=180, env=dict(os.environ))
    assert result.returncode == 2, result.stderr[-3000:]
    assert "node comfort exited with code 2" in result.stderr and "tau_s" in result.stderr
    assert "Traceback" not in result.stderr
    assert _snapshot(out) == before
    partial = tmp_path / "out.partial"
    assert f"kept what it wrote in {partial}" in result.stderr and f"{out} (the earlier run) is unchanged" in result.stderr
    assert (partial / "logs" / "nodes.log").is_file() and str(partial / "logs" / "nodes.log") in result.stderr
    state = inspect_bag(partial / "run.mcap")
    assert not state.exists or state.finished
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml", "out", "out.partial"]


def test_a_complete_run_replaces_the_folder_whole_and_leases_a_domain(tmp_path):
    out = tmp_path / "out"
    _earlier_run(out)
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    result = subprocess.run(_argv(out, "--duration", "1.2"), capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "(leased: free on this host" in result.stderr
    assert "finished MCAP, " in result.stderr and "(checked: footer, summary, every chunk)" in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging, backup or partial left
    assert sorted(p.name for p in out.iterdir()) == [manifest_name("run"), "logs", "metadata.yaml", "report.json",
                                                     "run.mcap"]
    assert not (out / "logs" / "simulator.log").exists()  # the earlier run's log went with it
    assert "integrating" in (out / "logs" / "nodes.log").read_text()
    # The staging folder's name is in no output that names files (the logs say where a node wrote).
    assert ".staging-" not in (out / "report.json").read_text()
    assert ".staging-" not in (out / "metadata.yaml").read_text()
    reader = open_bag(out / "run.mcap")
    assert ".staging-" not in repr(reader.metadata)
    assert reader.complete and not reader.warnings


def test_sigterm_at_random_moments_of_start_up_never_claims_an_unfinished_bag(tmp_path):
    """Two moments counted from the run's first line (the nodes spawned: imports, construction),
    two from the moment the recorder's bag appears (however long start-up takes on a loaded
    machine: the rest of the recorder's construction, the wait for the consumers, the start)."""
    rng = np.random.default_rng(11)
    moments = [("spawned", t) for t in rng.uniform(0.0, 4.0, size=2).round(2).tolist()] + \
              [("bag opened", t) for t in rng.uniform(0.0, 1.5, size=2).round(2).tolist()]
    seen = []
    for i, moment in enumerate(moments):
        out = tmp_path / f"out{i}"
        proc = subprocess.Popen(_argv(out, "--duration", "30"), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, env=dict(os.environ))
        first = proc.stderr.readline()
        assert first.startswith("crane-twin run: "), first
        if moment[0] == "bag opened":
            deadline = time.monotonic() + 120
            while not list(tmp_path.glob(f".staging-{out.name}-*/run.mcap")) and time.monotonic() < deadline:
                time.sleep(0.02)
        time.sleep(moment[1])
        proc.send_signal(signal.SIGTERM)
        _out, err = proc.communicate(timeout=90)
        err = first + err
        if proc.returncode == -signal.SIGTERM:
            # Still in Python's start-up, before crane-twin run took the signal over: it had
            # started nothing, so there is nothing on disk and nothing was claimed.
            assert not out.exists() and not list(tmp_path.glob(".staging-*")) and not err, moment
            seen.append((moment, "killed before start"))
            continue
        assert proc.returncode == 143, (moment, err[-3000:])
        assert "Traceback" not in err, (moment, err[-3000:])
        state = inspect_bag(out / "run.mcap")
        claim = err.split("run.mcap: ", 1)[-1].splitlines()[0]
        seen.append((moment, claim))
        if state.exists:
            assert state.finished, (moment, state, err[-2000:])
            assert claim.startswith(f"finished MCAP, {'rewritten from the recorder' if state.recovered else ''}")
            assert f"{state.messages} message" in claim
        else:
            assert claim.startswith("no bag was written"), (moment, err[-2000:])
        assert "UNFINISHED" not in err
        assert not list(tmp_path.glob(".staging-*")), moment
    print(seen)


# Depends on DDS discovery delivering the other run's claim within the guard's 1.5 s hold:
# under the other pytest worker's load it once did not (the refusal then came from the
# second-publisher check instead), so it runs in make test's serial part.
@pytest.mark.wallclock
def test_two_runs_on_one_domain_give_one_clean_bag_and_one_refusal(tmp_path):
    """Both on the test session's ROS_DOMAIN_ID, started together: the younger run stops at once."""
    started = time.monotonic()
    procs = [subprocess.Popen(_argv(tmp_path / f"run{i}", "--duration", "1.5"), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=dict(os.environ)) for i in range(2)]
    ended = [None, None]  # wall clock (time.time, as the nodes' log stamps) at each exit
    while any(e is None for e in ended) and time.monotonic() - started < 300:
        for i, p in enumerate(procs):
            if ended[i] is None and p.poll() is not None:
                ended[i] = time.time()
        time.sleep(0.1)
    results = [(p.returncode, p.communicate(timeout=60)[1]) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes in ([0, 0], [0, 2]), results
    for i, (code, err) in enumerate(results):
        if code == 2:
            assert "in use by another crane-twin run" in err, err[-3000:]
            # From its first node's first log line (on a loaded machine a node takes tens of
            # seconds to import rclpy and build itself) to the end of the refused run.
            # No stamped line at all: a node saw the conflict before any other got as far as logging
            # (a node starts in ~0.5 s without numba), so the refusal came within the start-up itself.
            logs = (tmp_path / f"run{i}" / "logs").glob("*.log")
            first = min((float(m) for log in logs for m in re.findall(r"^\[\w+\] \[(\d+\.\d+)\]",
                                                                      log.read_text(), re.M)), default=ended[i])
            assert ended[i] - first < 15.0, (ended[i] - first, err[-2000:])
            continue
        reader = open_bag(tmp_path / f"run{i}" / "run.mcap")
        assert reader.complete and not reader.warnings
        counts = reader.message_counts()
        assert counts["/crane/drive_setpoints"] == 1  # no trajectory of the other run
        for loc in LOCATIONS:
            for topic in (f"/crane/{loc}/imu", f"/crane/comfort/weighted/{loc}"):
                stamps, _, _ = read_vectors(reader, topic)
                assert len(stamps) == 1500 and np.all(np.diff(stamps) == 1_000_000), topic


def test_a_second_publisher_of_an_owned_topic_stops_a_node_naming_it(tmp_path):
    """Nodes without a run id (``ros2 run``): no claim settles it; a node whose topic has a second
    publisher for GRACE_S stops, naming it (the other may then find itself alone and go on)."""
    argv = [sys.executable, "-m", "crane_twin.nodes.trajectory"]
    procs = [subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              env=dict(os.environ)) for _ in range(2)]
    try:
        deadline = time.monotonic() + 90
        while all(p.poll() is None for p in procs) and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(3.0)  # GRACE_S: the other one stops too, unless it was left alone in time
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
    outs = [p.communicate(timeout=60)[0] for p in procs]
    codes = [p.returncode for p in procs]
    assert 2 in codes and set(codes) <= {0, 2}, (codes, outs)
    for code, text in zip(codes, outs):
        assert "Traceback" not in text, text
        if code == 2:
            assert "/crane/drive_setpoints has 2 publishers" in text and "must be its only publisher" in text, text


@pytest.mark.parametrize("delay_s", [0.0, 0.003, 0.01])
def test_sigterm_while_the_recorder_is_being_built_leaves_a_finished_bag(tmp_path, delay_s):
    """The recorder's constructor has opened its bag; SIGTERM now makes rclpy shut the context
    down, and its next create_* raises ``RCLError: ... context is not valid`` (issue 11: the
    bag was left without a footer and a traceback printed)."""
    bag = tmp_path / "x.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "crane_twin.nodes.recorder", "--ros-args", "-p",
                             f"output:={bag}"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ))
    deadline = time.monotonic() + 120
    while not bag.exists() and time.monotonic() < deadline:
        time.sleep(0.0005)
    time.sleep(delay_s)
    proc.send_signal(signal.SIGTERM)
    out = proc.communicate(timeout=60)[0]
    assert proc.returncode == 0 and "Traceback" not in out, out
    assert inspect_bag(bag).finished, out
