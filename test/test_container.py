"""The nodes' container: which nodes, and when a process of several nodes ends."""
import os
import subprocess
import sys
from types import SimpleNamespace

import pytest


def test_node_names_are_checked_against_the_registry():
    from crane_twin.nodes.container import NODE_CLASSES, parse_node_names
    assert parse_node_names("simulator, recorder") == ["simulator", "recorder"]
    for bad in ("", "simulator,bogus", "simulator,simulator", ","):
        with pytest.raises(ValueError, match="give distinct names from simulator, recorder"):
            parse_node_names(bad)
    assert set(NODE_CLASSES) == {"simulator", "recorder", "comfort", "trajectory", "viewer"}


def test_an_unknown_node_is_one_line_and_exit_2():
    result = subprocess.run([sys.executable, "-m", "crane_twin.nodes.container", "simulator,nope", "--ros-args"],
                            capture_output=True, text=True, timeout=60,
                            env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST"))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("container: error: nodes 'simulator,nope'"), result.stderr


def _node(has_end=False, finished=False, exit_code=0):
    return SimpleNamespace(has_end=has_end, finished=finished, exit_code=exit_code)


def test_a_process_runs_until_its_nodes_with_an_end_finished_or_one_failed():
    from crane_twin.nodes.runtime import _running
    # the run's four: the simulator and the recorder have an end; comfort and trajectory do not
    sim, rec, comfort, traj = _node(True), _node(True), _node(), _node()
    assert _running([sim, rec, comfort, traj])
    sim.finished = True
    assert _running([sim, rec, comfort, traj])        # the recorder is still recording
    rec.finished = True
    assert not _running([sim, rec, comfort, traj])    # both ends came: the others are shut down
    # a node that fails ends the process at once
    assert not _running([_node(True), _node(finished=True, exit_code=2)])
    # nodes without an end (ros2 run comfort): until one finishes (only on failure) or a signal
    assert _running([_node(), _node()])
    assert not _running([_node(finished=True)])


#: A process of one node whose timer callback works for 0.6 s; SIGINT comes in the middle of it.
_LONG_CALLBACK = r"""
import sys, time
from rclpy.node import Node
from crane_twin.nodes.runtime import run_node

class Busy(Node):
    def __init__(self):
        super().__init__("busy_callback_test")
        self.create_timer(0.05, self.work)

    def work(self):
        print("callback started", flush=True)
        t = time.monotonic()
        while time.monotonic() - t < 0.6:  # Python bytecode all along: where KeyboardInterrupt would land
            pass
        print("callback finished", flush=True)

    def shutdown(self):
        print("shutdown ran", flush=True)

raise SystemExit(run_node(Busy, "busy"))
"""


def test_sigint_ends_the_spin_after_the_callback_in_progress_not_inside_it():
    """A SIGINT raised as KeyboardInterrupt inside a callback once cut the recorder's bag flush
    between writing a chunk and counting its bytes (a footer pointing at the wrong summary)."""
    import signal
    import time
    proc = subprocess.Popen([sys.executable, "-c", _LONG_CALLBACK], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST"))
    try:
        assert proc.stdout.readline().strip() == "callback started"
        time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert out.splitlines() == ["callback finished", "shutdown ran"], (out, err)
    assert "Traceback" not in err, err


def test_receive_priority_is_taken_off_the_front_of_the_arguments():
    from crane_twin.nodes.container import parse_receive_priority
    assert parse_receive_priority(["--ros-args", "-p", "x:=1"]) == (0, ["--ros-args", "-p", "x:=1"])
    assert parse_receive_priority(["--receive-priority", "45", "--ros-args"]) == (45, ["--ros-args"])
    for bad in (["--receive-priority"], ["--receive-priority", "0"], ["--receive-priority", "100"],
                ["--receive-priority", "x"]):
        with pytest.raises(ValueError, match="integer 1-99"):
            parse_receive_priority(bad)


def test_receive_threads_that_cannot_be_raised_are_named_with_the_remedy(monkeypatch, capsys):
    from crane_twin.nodes import runtime
    monkeypatch.setattr(runtime, "raise_threads", lambda priority, prefixes: (
        ["dds.shm.7001"], [f"dds.shm.27163 ({priority}: Operation not permitted)"]))
    runtime.raise_receive_threads(45, "comfort+recorder")
    line = capsys.readouterr().err.strip()
    assert line == ("[comfort+recorder] Fast DDS receive threads at SCHED_FIFO 45: dds.shm.7001; refused: "
                    "dds.shm.27163 (45: Operation not permitted) (grant CAP_SYS_NICE or an rtprio limit, docs/ros.md)")
