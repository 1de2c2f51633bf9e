"""Wall time of the paper's 24-case study: ``study --in-process`` beside ``study`` through ROS, in one run.

Both with ``--jobs N`` (default: the cores) and ``--no-plots``, each case
``crane-twin run``'s default 14 s (indices at 13 s). Afterwards every
report.json index of the two studies is compared (they must agree to 1e-12).

    python benchmarks/bench_study.py                 # both (the ROS study takes minutes)
    python benchmarks/bench_study.py --in-process-only
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from crane_twin.study.inprocess import report_figures

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"


def _study(out, jobs, extra):
    """(wall of the study, sum of its cases' wall times) [s]."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", CLI, "study", "--out", str(out), "--no-plots",
                           "--jobs", str(jobs), *extra], env=env, capture_output=True, text=True)
    wall = time.monotonic() - start
    if proc.returncode != 0:
        raise SystemExit(f"study {extra} exited {proc.returncode}:\n{proc.stderr[-3000:]}")
    cases = json.loads((Path(out) / "study.json").read_text())["cases"]
    return wall, sum(row["elapsed_s"] for row in cases.values())


def _worst_difference(a_dir, b_dir):
    worst = (0.0, None)
    for report in sorted(Path(a_dir).glob("*/report.json")):
        other = Path(b_dir) / report.parent.name / "report.json"
        a = dict(report_figures(json.loads(report.read_text())))
        b = dict(report_figures(json.loads(other.read_text())))
        for key in a.keys() & b.keys():
            rel = abs(a[key] - b[key]) / max(abs(a[key]), 1e-300)
            if rel > worst[0]:
                worst = (rel, f"{report.parent.name}{key}")
    return worst


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--in-process-only", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fast, fast_cases = _study(Path(tmp) / "in_process", args.jobs, ["--in-process"])
        print(f"study --in-process, 24 cases, --jobs {args.jobs}: {fast:.1f} s wall "
              f"(cases {fast_cases:.1f} s together, {fast_cases / 24:.2f} s each)", flush=True)
        if args.in_process_only:
            return
        ros, ros_cases = _study(Path(tmp) / "ros", args.jobs, [])
        print(f"study through ROS,   24 cases, --jobs {args.jobs}: {ros:.1f} s wall "
              f"(cases {ros_cases:.1f} s together, {ros_cases / 24:.2f} s each; {ros / fast:.1f} x the "
              f"in-process study's wall)")
        rel, where = _worst_difference(Path(tmp) / "ros", Path(tmp) / "in_process")
        print(f"largest relative difference of any report.json number: {rel:.2g} ({where})")


if __name__ == "__main__":
    main()
