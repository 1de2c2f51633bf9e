"""Benchmark of ``crane-twin run`` against ``crane-twin simulate``: CPU, wall time, start-up, real time.

    .venv/bin/python benchmarks/bench_run.py [--duration 14] [--real-time-duration 14] [--case D1-F2-d20-F]
                                             [--repeat 2] [--real-time-repeat 1] [--baseline /path/to/other/checkout]

One invocation prints, for this checkout (and, with ``--baseline``, for
another checkout run through ``PYTHONPATH`` in the same session, rounds
alternating, with the ratios):

- CPU per simulated second [CPU-s/s] of ``crane-twin simulate`` (the whole
  command, start-up included) and of ``crane-twin run`` (the whole command:
  the CLI and its four node processes, from the kernel's rusage of the
  waited-for children), and of each node (its own exit line in
  ``DIR/logs/nodes.log``: the one process of the nodes; a checkout before
  it, one per node), with the run's CPU as a multiple of simulate's.
  CPU-seconds, unlike wall time, hardly change when other work shares the
  cores, so they compare under load;
- the wall time of the whole ``crane-twin run`` and the start-up to the
  first integrated block (from the command's start to the simulator's
  "integrating" log line);
- ``--real-time`` runs, idle and beside a busy core (a ``while True: pass``
  child, pinned to the last CPU, or ``--busy-cpu N``, unless ``--busy-unpinned``), each with a
  foreign rclpy controller (an ordinary node, callbacks in ``rclpy.spin``,
  reliable depth 10) subscribing to ``/crane/seat/imu`` and
  ``/crane/joint_states``: the run's own lag report (|sim - wall| p50 / p99
  / max) and what the controller received, as a share of the published
  rates (1 kHz, 100 Hz) per whole wall second of the integration phase
  (worst second and median), and its CPU; with several rounds, how many met
  every threshold of issue 15's item 2, in all and among the calm ones
  (steal <= 0.2 %, :data:`CALM_STEAL`). A checkout with ``--wait-for``
  is run with ``--wait-for bench_controller``, so the run starts once the
  controller's subscriptions are matched.
"""
import argparse
import json
import os
import platform
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"
EXIT_LINE = re.compile(r"\[([\w+]+)\] exit (-?\d+): ([\d.]+) s wall, ([\d.]+) s user \+ ([\d.]+) s system")
#: A round's steal share up to which the host counts as calm: at 1-2 % the lag's p99 already
#: passes 2 ms in most rounds, whatever the code.
CALM_STEAL = 0.002
LOG_TIME = re.compile(r"\[(\d+\.\d+)\] \[simulator\]: consumers matched, integrating")

CONTROLLER = r'''
import json, resource, signal, sys, time
import rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import Imu, JointState
out = sys.argv[1]
rclpy.init()
node = rclpy.create_node("bench_controller")
stamps = {"imu": [], "joint_states": []}
def counter(key):
    arrivals = stamps[key]
    def callback(msg):
        arrivals.append(time.time())
    return callback
node.create_subscription(Imu, "/crane/seat/imu", counter("imu"), 10)
node.create_subscription(JointState, "/crane/joint_states", counter("joint_states"), 10)
print("ready", flush=True)
# What most rclpy nodes do: rclpy.spin. The timer ends every wait within 0.2 s, so a stop
# signal that lands just after the executor looked at the context is seen (the example
# controller's way; a spin_once loop with a timeout took 2-4 % more CPU per message).
node.create_timer(0.2, lambda: None)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
except Exception:
    if rclpy.ok():
        raise
finally:
    r = resource.getrusage(resource.RUSAGE_SELF)
    with open(out, "w") as f:
        json.dump(dict(stamps, cpu_s=r.ru_utime + r.ru_stime), f)
    node.destroy_node()
    rclpy.try_shutdown()
'''


def env_for(tree, domain=None):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONPATH=str(tree))
    if domain is not None:
        env["ROS_DOMAIN_ID"] = str(domain)
    return env


def timed(args, env, cwd):
    """Run a command; (wall [s], CPU [s] of it and its waited-for descendants, stderr)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(args, env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(args[3:6])} failed ({proc.returncode}):\n{err[-3000:]}")
    return wall, usage.ru_utime + usage.ru_stime, err


def node_cpu(logs: Path) -> dict:
    """CPU [s] of each node from its exit line."""
    out = {}
    for log in sorted(logs.glob("*.log")):
        for m in EXIT_LINE.finditer(log.read_text(errors="replace")):
            out[m.group(1)] = float(m.group(4)) + float(m.group(5))
    return out


def logs_text(logs: Path) -> str:
    """Every log of a run: ``nodes.log`` (one process) or ``<node>.log`` each (a checkout before it)."""
    return "\n".join(log.read_text(errors="replace") for log in sorted(logs.glob("*.log")))


def first_block_unix(logs: Path):
    m = LOG_TIME.search(logs_text(logs))
    return float(m.group(1)) if m else None


def simulate_cpu(tree, case, duration, out):
    wall, cpu, _ = timed([sys.executable, "-c", CLI, "simulate", case, "--quiet", "--duration", str(duration),
                          "--out", str(out)], env_for(tree), cwd=tree)
    return {"wall_s": wall, "cpu_s": cpu}


def run_fast(tree, case, duration, out):
    t_start = time.time()
    wall, cpu, _ = timed([sys.executable, "-c", CLI, "run", "--case", case, "--out", str(out), "--duration",
                          str(duration), "--quiet"], env_for(tree), cwd=tree)
    first = first_block_unix(out / "logs")
    stats = json.loads((out / "logs" / "simulator_stats.json").read_text())
    return {"wall_s": wall, "cpu_s": cpu, "nodes": node_cpu(out / "logs"),
            "startup_s": None if first is None else first - t_start, "integration_s": stats["wall_s"]}


def busy_process(cpu):
    """``while True: pass`` in a child, on CPU ``cpu`` (False: unpinned)."""
    def pin():
        if cpu is not False:
            os.sched_setaffinity(0, {cpu})
    return subprocess.Popen([sys.executable, "-c", "while True: pass"], preexec_fn=pin)


def share_per_second(arrivals, rate_hz, t0, t1):
    """Received messages per whole wall second in [t0, t1) as a share of ``rate_hz``: (worst, median)."""
    n = int(t1 - t0)
    if n < 1:
        return None, None
    counts = [0] * n
    for t in arrivals:
        k = int(t - t0)
        if 0 <= k < n:
            counts[k] += 1
    shares = [c / rate_hz for c in counts]
    return min(shares), statistics.median(shares)


def run_real_time(tree, case, duration, out, domain, busy=None, params=()):
    """One --real-time run with the foreign controller, and a busy loop if ``busy`` is not None
    (on CPU ``busy``; False: unpinned); ``params``: parameter files for the run (``--params``)."""
    ctl_out = out.with_suffix(".controller.json")
    env = env_for(tree, domain)
    controller = subprocess.Popen([sys.executable, "-c", CONTROLLER, str(ctl_out)], env=env, cwd=tree,
                                  stdout=subprocess.PIPE, text=True)
    controller.stdout.readline()  # "ready"
    hog = busy_process(busy) if busy is not None else None
    cpu0 = cpu_times()
    try:
        # A tree that has --wait-for starts integrating once the controller is matched.
        wait = (["--wait-for", "bench_controller"] if "--wait-for" in (Path(tree) / "crane_twin" / "cli" / "run.py")
                .read_text() else [])
        wall, cpu, _ = timed([sys.executable, "-c", CLI, "run", "--case", case, "--out", str(out), "--duration",
                              str(duration), "--quiet", "--real-time", "--domain-id", str(domain), *wait,
                              *(a for p in params for a in ("--params", str(p)))], env,
                             cwd=tree)
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
        controller.send_signal(signal.SIGINT)
        controller.wait(timeout=30)
    stats = json.loads((out / "logs" / "simulator_stats.json").read_text())
    got = json.loads(ctl_out.read_text())
    first = first_block_unix(out / "logs")
    # The integration phase in wall time: from the first block to its end (the
    # stats' wall_s counts from the anchor after the first block).
    t0 = first if first is not None else min(got["imu"], default=0.0)
    t1 = t0 + stats["wall_s"]
    imu = share_per_second(got["imu"], 1000.0, t0 + 0.5, t1)
    js = share_per_second(got["joint_states"], 100.0, t0 + 0.5, t1)
    return {"wall_s": wall, "cpu_s": cpu, "lag": stats["lag"], "nodes": node_cpu(out / "logs"),
            "imu": imu, "joint_states": js, "received": {k: len(got[k]) for k in ("imu", "joint_states")},
            "controller_cpu_s": got["cpu_s"], "steal": steal_share(cpu0, cpu_times()),
            "published": stats["published"], "refused": "refused" in logs_text(out / "logs")}


def cpu_times():
    """(total, steal) jiffies of all CPUs from /proc/stat (Linux); None elsewhere."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except (OSError, ValueError):
        return None
    return sum(fields[:8]), fields[7]


def steal_share(before, after):
    """Share of the CPUs' time the hypervisor gave to others (steal) between two :func:`cpu_times`."""
    if before is None or after is None or after[0] == before[0]:
        return None
    return (after[1] - before[1]) / (after[0] - before[0])


def fmt(x, spec=".2f"):
    return "-" if x is None else format(x, spec)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="D1-F2-d20-F")
    parser.add_argument("--duration", type=float, default=14.0, help="simulated time [s] (crane-twin run's default)")
    parser.add_argument("--real-time-duration", type=float, default=14.0,
                        help="simulated time of each --real-time run [s]; 0 skips them")
    parser.add_argument("--repeat", type=int, default=2, help="rounds of the CPU measurement (0: none)")
    parser.add_argument("--real-time-repeat", type=int, default=1,
                        help="rounds of the --real-time runs (idle, busy core), trees alternating")
    parser.add_argument("--baseline", type=Path, help="another checkout of crane_twin to measure beside this one")
    parser.add_argument("--busy-unpinned", action="store_true", help="do not pin the busy loop to one CPU")
    parser.add_argument("--busy-cpu", type=int, default=None, help="the CPU the busy loop is pinned to (default the last)")
    parser.add_argument("--real-time-params", type=Path, action="append", default=[],
                        help="a ROS parameter file for this tree's --real-time runs (not the baseline's), e.g. "
                             "simulator cpu_affinity; may be repeated")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS domain of the --real-time runs (shared with the controller); "
                             "default 20 + pid %% 80")
    args = parser.parse_args()
    here = Path(__file__).resolve().parents[1]
    trees = {"this": here}
    if args.baseline:
        trees["baseline"] = args.baseline.resolve()
    domain = args.domain_id if args.domain_id is not None else 20 + os.getpid() % 80
    busy_cpu = args.busy_cpu if args.busy_cpu is not None else max(os.sched_getaffinity(0))
    started = datetime.now(UTC)
    load0 = os.getloadavg()
    cpu0 = cpu_times()

    results = {name: {"simulate": [], "run": [], "rt": {}} for name in trees}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for r in range(args.repeat):
            for name, tree in trees.items():
                results[name]["simulate"].append(simulate_cpu(tree, args.case, args.duration, tmp / f"{name}-sim{r}"))
                results[name]["run"].append(run_fast(tree, args.case, args.duration, tmp / f"{name}-run{r}"))
        if args.real_time_duration > 0:
            for k in range(args.real_time_repeat):
                for label, busy in (("idle", None), ("busy core", False if args.busy_unpinned else busy_cpu)):
                    if args.real_time_repeat > 1:
                        label = f"{label} {k + 1}"
                    for name, tree in trees.items():
                        results[name]["rt"][label] = run_real_time(
                            tree, args.case, args.real_time_duration, tmp / f"{name}-rt-{label.replace(' ', '')}",
                            domain, busy, args.real_time_params if name == "this" else ())

    d = args.duration
    print(f"machine: {platform.machine()} {platform.processor() or ''}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}; {started:%Y-%m-%d %H:%M} UTC; load average {load0[0]:.2f} at the "
          f"start, {os.getloadavg()[0]:.2f} at the end; case {args.case}, {d:g} s simulated, {args.repeat} rounds")
    if args.repeat > 0:
        print_cpu_table(results, list(trees), d)
    if args.real_time_duration > 0:
        print_real_time(results, list(trees), args)
    steal = steal_share(cpu0, cpu_times())
    # A virtual machine's host may run others on its cores: real time then spreads widely.
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end; steal (CPU time the host gave to others) "
          f"{fmt(steal and 100 * steal, '.1f')} % over the benchmark")


def print_cpu_table(results, cols, d):
    print("\nCPU per simulated second [CPU-s/s] (median of the rounds; every node's own exit line)")
    header = f"{'':34s}" + "".join(f"{c:>12s}" for c in cols) + ("   this/baseline" if len(cols) == 2 else "")
    print(header)
    med = _median
    rows = []
    rows.append(("simulate (whole command)", {c: med([s["cpu_s"] for s in results[c]["simulate"]]) / d for c in cols}))
    rows.append(("run (whole command, all processes)", {c: med([s["cpu_s"] for s in results[c]["run"]]) / d for c in cols}))
    processes = sorted({p for c in cols for s in results[c]["run"] for p in s["nodes"]}, key=lambda p: -len(p))
    for node in processes:
        rows.append((f"  {node}", {c: (lambda v: None if v is None else v / d)(
            med([s["nodes"].get(node) for s in results[c]["run"]])) for c in cols}))
    rows.append(("run / simulate [x]", {c: rows[1][1][c] / rows[0][1][c] for c in cols}))
    rows.append(("run wall time [s]", {c: med([s["wall_s"] for s in results[c]["run"]]) for c in cols}))
    rows.append(("start-up to first block [s]", {c: med([s["startup_s"] for s in results[c]["run"]]) for c in cols}))
    rows.append(("integration phase [s]", {c: med([s["integration_s"] for s in results[c]["run"]]) for c in cols}))
    for label, values in rows:
        line = f"{label:34s}" + "".join(f"{fmt(values[c], '.3f'):>12s}" for c in cols)
        if len(cols) == 2 and values["this"] is not None and values["baseline"]:
            line += f"   {values['this'] / values['baseline']:.2f}x"
        print(line)
    for c in cols:
        print(f"  rounds ({c}): run CPU " + ", ".join(f"{s['cpu_s'] / d:.3f}" for s in results[c]["run"])
              + "; wall " + ", ".join(f"{s['wall_s']:.2f}" for s in results[c]["run"]))


def print_real_time(results, cols, args):
    where = ("unpinned" if args.busy_unpinned else "pinned to the last CPU" if args.busy_cpu is None
             else f"pinned to CPU {args.busy_cpu}")
    print(f"\n--real-time, {args.real_time_duration:g} s, with a foreign controller (reliable depth 10) on "
          f"/crane/seat/imu and /crane/joint_states; busy core: `while True: pass` {where}")
    for p in args.real_time_params:
        print(f"this tree's runs with --params {p}: " + " ".join(p.read_text().split()))
    print(f"{'':22s} {'p50 ms':>7s} {'p99 ms':>7s} {'max ms':>7s} {'>5ms':>5s} {'CPU-s/s':>8s}"
          f" {'Imu worst/median s':>19s} {'joints worst/median':>20s}")
    for label in results[cols[0]]["rt"]:
        for c in cols:
            r = results[c]["rt"][label]
            lag = r["lag"]
            print(f"{c + ', ' + label:22s} {lag['p50_ms']:7.3f} {lag['p99_ms']:7.3f} {lag['max_ms']:7.3f} "
                  f"{lag['blocks_over_5ms']:5d} {r['cpu_s'] / args.real_time_duration:8.3f} "
                  f"{fmt(r['imu'][0] and 100 * r['imu'][0], '.1f'):>9s}/{fmt(r['imu'][1] and 100 * r['imu'][1], '.1f'):<6s} % "
                  f"{fmt(r['joint_states'][0] and 100 * r['joint_states'][0], '.1f'):>9s}/"
                  f"{fmt(r['joint_states'][1] and 100 * r['joint_states'][1], '.1f'):<6s} %"
                  + ("  (SCHED_FIFO refused)" if r["refused"] else ""))
            print(f"{'':22s} received {r['received']} of published {r['published']}; nodes' CPU [s] "
                  + ", ".join(f"{k} {v:.2f}" for k, v in sorted(r["nodes"].items()))
                  + f"; the controller's CPU {r['controller_cpu_s']:.2f} s; steal "
                  + f"{fmt(r['steal'] and 100 * r['steal'], '.1f')} %")

    if args.real_time_repeat > 1:
        print(f"\nmedians over {args.real_time_repeat} rounds (range):")
        for c in cols:
            for cond in ("idle", "busy core"):
                runs = [r for label, r in results[c]["rt"].items() if label.startswith(cond)]
                def spread(values, spec=".2f"):
                    values = [v for v in values if v is not None]
                    return (f"{statistics.median(values):{spec}} ({min(values):{spec}}-{max(values):{spec}})"
                            if values else "-")
                print(f"  {c + ', ' + cond:18s} p99 {spread([r['lag']['p99_ms'] for r in runs])} ms, "
                      f"max {spread([r['lag']['max_ms'] for r in runs])} ms, Imu worst second "
                      f"{spread([r['imu'][0] and 100 * r['imu'][0] for r in runs], '.1f')} %, joints worst "
                      f"{spread([r['joint_states'][0] and 100 * r['joint_states'][0] for r in runs], '.1f')} %, "
                      f"the twin {spread([sum(r['nodes'].values()) / args.real_time_duration for r in runs], '.3f')} "
                      f"CPU-s/s, the controller {spread([r['controller_cpu_s'] / args.real_time_duration for r in runs], '.3f')}")
                calm = [r for r in runs if r["steal"] is not None and r["steal"] <= CALM_STEAL]
                print(f"  {'':18s} every threshold of issue 15's item 2 in {sum(map(meets_item_2, runs))} of "
                      f"{len(runs)} rounds; in {sum(map(meets_item_2, calm))} of the {len(calm)} with steal "
                      f"<= {100 * CALM_STEAL:g} %")


def meets_item_2(r) -> bool:
    """Issue 15's item 2 in one round: |sim - wall| p99 < 2 ms and max < 5 ms, and the controller
    got >= 95 % of the seat Imu and >= 98 % of the joint states in its worst whole wall second."""
    imu, joints = r["imu"][0], r["joint_states"][0]
    return (r["lag"]["p99_ms"] < 2.0 and r["lag"]["max_ms"] < 5.0 and imu is not None and imu >= 0.95
            and joints is not None and joints >= 0.98)


def _median(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


if __name__ == "__main__":
    main()
