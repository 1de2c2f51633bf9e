"""Simulate one load case in-process (no ROS) and write its time histories."""
import json
import sys
import time
from pathlib import Path

import numpy as np

from crane_twin.cycle import CYCLE_END_S, RUN_DURATION_S
from crane_twin.cases import DEFAULT_CASE, parse_case
from crane_twin.nodes.rates import STEP_RATE_HZ
from crane_twin.errors import ConfigError
from crane_twin.outputs import check_inputs_outside, check_target, output_errors, staged_directory
from crane_twin.cli.options import NUMBERS, number

STEP_S = 1.0 / STEP_RATE_HZ  # one RK4 step [s]


def add_arguments(parser):
    parser.add_argument("case", nargs="?", default=DEFAULT_CASE, help=f"load case, e.g. {DEFAULT_CASE} (see `crane-twin cases`)")
    parser.add_argument("--out", required=True, type=Path, help="output directory (created)")
    parser.add_argument("--config", type=Path, default=None, help="parameter file in config/crane.yaml's format")
    parser.add_argument("--duration", type=number("duration"), default=RUN_DURATION_S,
                        help=f"simulated time [s] (default {RUN_DURATION_S:g}; the paper's indices use {CYCLE_END_S:g})")
    parser.add_argument("--accel-decimation", type=number("decimation"), default=10, help="10 kHz / N for the acceleration streams (default 10 -> 1 kHz)")
    parser.add_argument("--joint-decimation", type=number("decimation"), default=100, help="10 kHz / N for the joint streams (default 100 -> 100 Hz)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    parser.add_argument("--check-convergence", action="store_true",
                        help="repeat the run at half the RK4 step and report the largest relative change of "
                             "SV_RMS and every PV_RMS/PV_VDV in summary.json (converged: false above 2 %%)")


class _Progress:
    """One-line progress display on stderr: simulated time, percentage, real-time factor."""

    def __init__(self, stream=None):
        # sys.stderr looked up now, not at import: it may have been replaced since (pytest's capture).
        self.stream = sys.stderr if stream is None else stream
        stream = self.stream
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
    slowest = max(args.accel_decimation, args.joint_decimation) * STEP_S
    if args.duration < slowest:
        raise ConfigError(f"--duration {args.duration:g} s is shorter than one sample of the slowest output "
                          f"stream ({slowest:g} s at the decimations given); allowed [{slowest:g}, "
                          f"{NUMBERS['duration'].hi:g}] s")
    if args.check_convergence and args.duration < 1.0:
        raise ConfigError(f"--check-convergence compares comfort indices, which need --duration >= 1 s "
                             f"(their 1 s running-RMS window), got {args.duration:g}")
    params = load_parameters(args.config)
    check_target(args.out)  # before simulating: an unwritable --out fails at once
    check_inputs_outside(args.out, [args.config], "parameter file")
    if not args.quiet:
        print(f"crane-twin simulate: {case.name}, {args.duration:g} s at 10 kHz (parameters {params.source})", file=sys.stderr)
    result = simulate(params, case, duration_s=args.duration, accel_decimation=args.accel_decimation,
                      joint_decimation=args.joint_decimation, progress=None if args.quiet else _Progress())
    summary = result.summary()
    summary["parameters"] = params.to_dict()
    summary["parameter_file"] = params.source
    if args.check_convergence:
        summary.update(_convergence(params, case, args.duration, result, args.quiet))
    # Both files appear together or not at all; a failure keeps the old --out.
    with staged_directory(args.out) as stage, output_errors(args.out):
        np.savez_compressed(stage / "timeseries.npz", **result.arrays())
        (stage / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if not args.quiet:
        print(f"wrote {args.out / 'timeseries.npz'} and {args.out / 'summary.json'} "
              f"(real-time factor {summary['real_time_factor']:.1f})", file=sys.stderr)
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

