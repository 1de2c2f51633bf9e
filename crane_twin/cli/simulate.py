"""Simulate one load case in-process (no ROS) and write its time histories."""
import json
import sys
import time
from pathlib import Path

import numpy as np

from crane_twin.cycle import CYCLE_END_S, RUN_DURATION_S
from crane_twin.cases import DEFAULT_CASE, parse_case
from crane_twin.errors import CraneTwinError


def add_arguments(parser):
    parser.add_argument("case", nargs="?", default=DEFAULT_CASE, help=f"load case, e.g. {DEFAULT_CASE} (see `crane-twin cases`)")
    parser.add_argument("--out", required=True, type=Path, help="output directory (created)")
    parser.add_argument("--config", type=Path, default=None, help="parameter file in config/crane.yaml's format")
    parser.add_argument("--duration", type=float, default=RUN_DURATION_S,
                        help=f"simulated time [s] (default {RUN_DURATION_S:g}; the paper's indices use {CYCLE_END_S:g})")
    parser.add_argument("--accel-decimation", type=int, default=10, help="10 kHz / N for the acceleration streams (default 10 -> 1 kHz)")
    parser.add_argument("--joint-decimation", type=int, default=100, help="10 kHz / N for the joint streams (default 100 -> 100 Hz)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    parser.add_argument("--check-convergence", action="store_true",
                        help="repeat the run at half the RK4 step and report the largest relative change of "
                             "SV_RMS and every PV_RMS/PV_VDV in summary.json (converged: false above 2 %%)")


class _Progress:
    """One-line progress display on stderr: simulated time, percentage, real-time factor."""

    def __init__(self, stream=sys.stderr):
        self.stream = stream
        self.start = time.perf_counter()
        self.tty = stream.isatty()
        self.last = -1

    def __call__(self, t_s, total_s):
        pct = int(100 * t_s / total_s)
        if not self.tty and pct // 10 == self.last // 10 and t_s < total_s:
            return
        self.last = pct
        wall = time.perf_counter() - self.start
        rtf = t_s / wall if wall > 0 else float("inf")
        bar = "#" * (pct // 4) + "." * (25 - pct // 4)
        end = "\r" if self.tty and t_s < total_s else "\n"
        self.stream.write(f"  [{bar}] {pct:3d}%  t = {t_s:6.2f} / {total_s:.2f} s  RTF {rtf:5.1f}{end}")
        self.stream.flush()


def run(args) -> int:
    from crane_twin.model.parameters import load_parameters
    from crane_twin.model.simulator import simulate

    case = parse_case(args.case)
    if args.duration <= 0 or not np.isfinite(args.duration):
        raise CraneTwinError(f"--duration must be a positive number of seconds, got {args.duration}")
    for name in ("accel_decimation", "joint_decimation"):
        if getattr(args, name) < 1:
            raise CraneTwinError(f"--{name.replace('_', '-')} must be an integer >= 1, got {getattr(args, name)}")
    if args.check_convergence and args.duration < 1.0:
        raise CraneTwinError(f"--check-convergence compares comfort indices, which need --duration >= 1 s "
                             f"(their 1 s running-RMS window), got {args.duration:g}")
    params = load_parameters(args.config)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CraneTwinError(f"cannot create output directory {args.out}: {exc.strerror}") from exc
    if not args.quiet:
        print(f"crane-twin simulate: {case.name}, {args.duration:g} s at 10 kHz (parameters {params.source})", file=sys.stderr)
    result = simulate(params, case, duration_s=args.duration, accel_decimation=args.accel_decimation,
                      joint_decimation=args.joint_decimation, progress=None if args.quiet else _Progress())
    npz = args.out / "timeseries.npz"
    np.savez_compressed(npz, **result.arrays())
    summary = result.summary()
    summary["parameters"] = params.to_dict()
    summary["parameter_file"] = params.source
    if args.check_convergence:
        summary.update(_convergence(params, case, args.duration, result, args.quiet))
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if not args.quiet:
        print(f"wrote {npz} and {args.out / 'summary.json'} (real-time factor {summary['real_time_factor']:.1f})", file=sys.stderr)
    return 0


def _convergence(params, case, duration_s, result, quiet):
    """summary.json's "convergence" and "converged"; a warning line on stderr when not converged."""
    from crane_twin.cycle import CYCLE_END_S
    from crane_twin.design.convergence import check_convergence
    from crane_twin.study.inprocess import node_report

    if not quiet:
        print("crane-twin simulate: convergence check, the run again at half the step", file=sys.stderr)
    baseline = None
    if result.accel_rate_hz == 1000.0:  # the comfort node's rate: this run's streams are the baseline
        baseline = node_report(result.acceleration, result.accel_time_ns, min(CYCLE_END_S, duration_s))
    check = check_convergence(params, case, duration_s, baseline=baseline)
    if not check.converged:
        print(f"crane-twin simulate: warning: {check.warning()}", file=sys.stderr)
    elif not quiet:
        print(f"crane-twin simulate: converged: largest change {100 * check.max_change:.3g} % ({check.index})",
              file=sys.stderr)
    return {"convergence": check.as_dict(), "converged": check.converged}

