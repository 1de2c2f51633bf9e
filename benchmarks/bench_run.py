"""Benchmark of ``crane-twin run``: wall time and real-time factor of the ROS
twin (all four nodes, DDS, recording) beside the in-process ``simulate``
measured in the same run, and the ``--real-time`` lag p50/p99.

    .venv/bin/python benchmarks/bench_run.py [--duration 13] [--real-time-duration 13] [--case D1-F2-d20-F]

Figures:
- ``simulate``: wall time of the in-process run (model set-up excluded, as
  ``simulate`` reports it) and its real-time factor;
- ``run``: wall time of the whole ``crane-twin run`` command (interpreter
  and node start-up, discovery, the cycle, shutdown, report) and the
  simulator node's own integration phase (first to last block, i.e. with
  every message published, recorded and evaluated), each with its real-time
  factor (simulated seconds per wall second);
- ``--real-time``, once as by default (the pacing thread at SCHED_FIFO 50)
  and once with normal scheduling (as on a machine that refuses it):
  |simulation - wall time| at its two extremes in each 4 ms block (just
  before a publication, behind; just after it, ahead), p50 / p99 / max [ms].
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"


def run_twin(out, case, duration, real_time=False, priority=None):
    args = [sys.executable, "-c", CLI, "run", "--case", case, "--out", str(out), "--duration", str(duration), "--quiet"]
    if real_time:
        args.append("--real-time")
    if priority is not None:
        params = Path(out).with_suffix(".params.yaml")
        params.write_text(f"simulator:\n  ros__parameters:\n    real_time_priority: {priority}\n")
        args += ["--params", str(params)]
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", str(20 + os.getpid() % 80))
    t0 = time.perf_counter()
    result = subprocess.run(args, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if result.returncode != 0:
        sys.exit(f"crane-twin run failed ({result.returncode}):\n{result.stderr[-3000:]}")
    stats = json.loads((Path(out) / "logs" / "simulator_stats.json").read_text())
    return wall, stats


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="D1-F2-d20-F")
    parser.add_argument("--duration", type=float, default=13.0, help="simulated time [s] (the 13 s cycle)")
    parser.add_argument("--real-time-duration", type=float, default=13.0, help="simulated time of the --real-time run [s]; 0 skips it")
    args = parser.parse_args()

    from crane_twin.model.parameters import load_parameters
    from crane_twin.model.simulator import simulate
    params = load_parameters()
    simulate(params, args.case, duration_s=0.01)  # load the compiled kernel once
    t0 = time.perf_counter()
    ref = simulate(params, args.case, duration_s=args.duration)
    sim_wall_total = time.perf_counter() - t0
    sim_wall = ref.stats["wall_s"]

    with tempfile.TemporaryDirectory() as tmp:
        wall, stats = run_twin(Path(tmp) / "fast", args.case, args.duration)
        counts = stats["published"]
        rt = []
        if args.real_time_duration > 0:
            # The default (the pacing thread at SCHED_FIFO 50, which needs
            # CAP_SYS_NICE) and normal scheduling, as without that right.
            for label, priority in (("SCHED_FIFO 50 (default)", None), ("normal scheduling", 0)):
                out = Path(tmp) / f"rt{len(rt)}"
                rt_wall, rt_stats = run_twin(out, args.case, args.real_time_duration, real_time=True,
                                             priority=priority)
                refused = "refused" in (out / "logs" / "simulator.log").read_text()
                rt.append((label + (" - refused here, ran normal" if refused else ""), rt_wall, rt_stats))

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end; "
          f"case {args.case}, {args.duration:g} s simulated")
    print(f"{'':44s} {'wall [s]':>9s} {'real-time factor':>17s}")
    print(f"{'simulate (in-process, integration)':44s} {sim_wall:9.2f} {args.duration / sim_wall:17.2f}")
    print(f"{'simulate (in-process, with set-up)':44s} {sim_wall_total:9.2f} {args.duration / sim_wall_total:17.2f}")
    print(f"{'crane-twin run (whole command)':44s} {wall:9.2f} {args.duration / wall:17.2f}")
    print(f"{'crane-twin run (simulator integration phase)':44s} {stats['wall_s']:9.2f} {stats['real_time_factor']:17.2f}")
    print(f"published by the simulator: {counts} (+ comfort: weighted 4 x {counts['imu']}, diagnostics)")
    for label, rt_wall, rt_stats in rt:
        lag = rt_stats["lag"]
        print(f"--real-time {args.real_time_duration:g} s, {label}: whole command {rt_wall:.2f} s wall, "
              f"integration {rt_stats['wall_s']:.2f} s; |sim - wall| p50 {lag['p50_ms']:.3f} ms, "
              f"p99 {lag['p99_ms']:.3f} ms, max {lag['max_ms']:.3f} ms over {lag['blocks']} blocks of "
              f"{lag['block_ms']:g} ms, {lag['blocks_over_5ms']} beyond 5 ms "
              f"(behind before a publication p99 {lag['behind']['p99_ms']:.3f} ms; "
              f"ahead after it max {lag['ahead']['max_ms']:.3f} ms)")

if __name__ == "__main__":
    main()
