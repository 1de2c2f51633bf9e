"""Benchmark of lock-step: how fast ``crane-twin run --without trajectory --lockstep``
runs with a controller answering every 100 Hz tick, beside the same run without
lock-step (no controller, the crane holding its start) measured in the same run.

    .venv/bin/python benchmarks/bench_lockstep.py [--duration 6] [--case D1-F2-d20-F] [--repeat 1]

Figures per run:
- whole command wall time, and the simulator's integration phase (first to
  last block, every message published, recorded, evaluated, and in
  lock-step every answer waited for) as a multiple of real time; the
  start-up etc. is the difference (the target: the integration phase within
  1.5x real time);
- lock-step only: the wait for an answer per tick (from the tick's
  publication to the answer applied) p50 / p99 / max and in all, and the
  example controller's CPU time;
- lock-step with Fast DDS's publication mode as ``crane-twin run`` chooses
  it for the nodes (asynchronous) and the controller's left to rmw_fastrtps,
  then all synchronous (``RMW_FASTRTPS_PUBLICATION_MODE=SYNCHRONOUS`` for the
  run and the controller).
"""
import argparse
import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from crane_twin.study.domains import lease_domain

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"


def run_twin(out, case, duration, lockstep, mode=None):
    """One run; (whole wall [s], simulator statistics, controller CPU [s] or None)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    if mode:
        env["RMW_FASTRTPS_PUBLICATION_MODE"] = mode
    controller = None
    if lockstep:
        controller = subprocess.Popen([sys.executable, "-m", "crane_twin.examples.controller"], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    args = [sys.executable, "-c", CLI, "run", "--case", case, "--out", str(out), "--duration", str(duration),
            "--quiet", "--without", "trajectory"] + (["--lockstep"] if lockstep else [])
    t0 = time.perf_counter()
    result = subprocess.run(args, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    cpu = None
    if controller is not None:
        controller.send_signal(signal.SIGINT)
        _, status, use = os.wait4(controller.pid, 0)
        controller.returncode = os.waitstatus_to_exitcode(status)
        cpu = use.ru_utime + use.ru_stime
    if result.returncode != 0:
        sys.exit(f"crane-twin run failed ({result.returncode}):\n{result.stderr[-3000:]}")
    stats = json.loads((Path(out) / "logs" / "simulator_stats.json").read_text())
    return wall, stats, cpu


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="D1-F2-d20-F")
    parser.add_argument("--duration", type=float, default=6.0, help="simulated time [s]")
    parser.add_argument("--repeat", type=int, default=1, help="rounds of the three runs")
    args = parser.parse_args()
    configs = [("without lock-step, no controller", False, None),
               ("lock-step, example controller", True, None),
               ("lock-step, all synchronous", True, "SYNCHRONOUS")]
    rows = []
    # The controller must be on the run's domain: ROS_DOMAIN_ID if set, else one leased (as crane-twin run would).
    with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
        if not os.environ.get("ROS_DOMAIN_ID"):
            os.environ["ROS_DOMAIN_ID"] = str(stack.enter_context(lease_domain()))
        for r in range(args.repeat):
            for i, (label, lockstep, mode) in enumerate(configs):
                rows.append((label, *run_twin(Path(tmp) / f"{r}-{i}", args.case, args.duration, lockstep, mode)))
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end; case {args.case}, "
          f"{args.duration:g} s simulated, ticks at 100 Hz")
    print(f"{'':46s} {'whole [s]':>9s} {'integr. [s]':>11s} {'x real time':>11s} {'rest [s]':>8s}  lock-step waits")
    for label, wall, stats, cpu in rows:
        line = (f"{label:46s} {wall:9.2f} {stats['wall_s']:11.2f} {stats['wall_s'] / args.duration:11.2f} "
                f"{wall - stats['wall_s']:8.2f}")
        ls = stats.get("lockstep")
        if ls and ls["wait_ms"]:
            w = ls["wait_ms"]
            line += (f"  {ls['ticks']} ticks, p50 {w['p50']:.2f} ms, p99 {w['p99']:.2f} ms, max {w['max']:.2f} ms, "
                     f"{w['total_s']:.2f} s in all; controller CPU {cpu:.2f} s")
        print(line)


if __name__ == "__main__":
    main()
