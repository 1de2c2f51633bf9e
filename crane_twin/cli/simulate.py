"""Simulate one load case in-process (no ROS) and write its time histories."""
import json
import sys
import time
from pathlib import Path

import numpy as np

from crane_twin.cases import DEFAULT_CASE, parse_case
from crane_twin.cli.options import NUMBERS, add_out_arguments, number
from crane_twin.constants import STEP_NS, STEP_RATE_HZ
from crane_twin.cycle import CYCLE_END_S, RUN_DURATION_S
from crane_twin.errors import ConfigError, SignalError
from crane_twin.outputs import check_inputs_outside, check_target, output_errors, staged_directory
from crane_twin.report.render import headline, to_json
from crane_twin.runtime.inprocess import result_report

STEP_S = 1.0 / STEP_RATE_HZ  # one RK4 step [s]

#: The comfort node's sample rate (config/nodes.yaml comfort.sample_rate_hz) [Hz]: the rate of
#: the acceleration streams at the default --accel-decimation 10.
NODE_ACCEL_RATE_HZ = 1000.0


def add_arguments(parser):
    parser.add_argument("case", nargs="?", default=DEFAULT_CASE, help=f"load case, e.g. {DEFAULT_CASE} (see `crane-twin cases`)")
    add_out_arguments(parser, "output folder: summary.json, timeseries.npz, report.json")
    parser.add_argument("--config", type=Path, default=None, help="parameter file in config/crane.yaml's format")
    parser.add_argument("--duration", type=number("duration"), default=RUN_DURATION_S,
                        help=f"simulated time [s] (default {RUN_DURATION_S:g}; the paper's indices use {CYCLE_END_S:g})")
    parser.add_argument("--accel-decimation", type=number("decimation"), default=10,
                        help="10 kHz / N for the acceleration streams (default 10 -> 1 kHz)")
    parser.add_argument("--joint-decimation", type=number("decimation"), default=100,
                        help="10 kHz / N for the joint streams (default 100 -> 100 Hz)")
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
    check_inputs_outside(args.out, [args.config], "parameter file")
    check_target(args.out, "simulate", args.overwrite)  # before simulating: an unwritable --out fails at once
    if not args.quiet:
        print(f"crane-twin simulate: {case.name}, {args.duration:g} s at 10 kHz (parameters {params.source})", file=sys.stderr)
    wall0 = time.perf_counter()
    result = simulate(params, case, duration_s=args.duration, accel_decimation=args.accel_decimation,
                      joint_decimation=args.joint_decimation, progress=None if args.quiet else _Progress())
    report = _report(result, args.duration, time.perf_counter() - wall0, args.quiet)
    summary = result.summary()
    summary["parameters"] = params.to_dict()
    summary["parameter_file"] = params.source
    if args.check_convergence:
        summary.update(_convergence(params, case, args.duration, result, report, args.quiet))
    # The files appear together or not at all; a failure keeps the old --out.
    with staged_directory(args.out, "simulate", args.overwrite) as stage, output_errors(args.out):
        np.savez_compressed(stage / "timeseries.npz", **result.arrays())
        (stage / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        if report is not None:
            (stage / "report.json").write_text(to_json(report))
    if not args.quiet:
        written = ["timeseries.npz", "summary.json"] + (["report.json"] if report is not None else [])
        print(f"wrote {', '.join(str(args.out / name) for name in written)} "
              f"(real-time factor {summary['real_time_factor']:.1f})", file=sys.stderr)
        if report is not None:
            print(f"crane-twin simulate: at t = {report['run']['report_time_s']:g} s: {headline(report)}",
                  file=sys.stderr)
    return 0


def _report(result, duration_s, wall_s, quiet):
    """report.json of ``crane-twin run`` for the same case and window, or None (and a note unless
    ``quiet``) where the run's comfort node would have none: streams not at its 1 kHz, or less
    than its 1 s window."""
    why = None
    if result.accel_rate_hz != NODE_ACCEL_RATE_HZ:
        why = (f"the acceleration streams are at {result.accel_rate_hz:g} Hz (--accel-decimation), "
               f"crane-twin run's comfort report at {NODE_ACCEL_RATE_HZ:g} Hz")
    else:
        try:
            return result_report(result, duration_s, STEP_NS, wall_s)
        except SignalError as error:
            why = str(error)
    if not quiet:
        print(f"crane-twin simulate: note: no report.json: {why}", file=sys.stderr)
    return None


def _convergence(params, case, duration_s, result, report, quiet):
    """summary.json's "convergence" and "converged"; a warning line on stderr when not converged.
    ``report`` (this run's report.json, at the comfort node's rate) is the baseline, if there is one."""
    from crane_twin.design.convergence import check_convergence

    if not quiet:
        print("crane-twin simulate: convergence check, the run again at half the step", file=sys.stderr)
    check = check_convergence(params, case, duration_s, baseline=report)
    if not check.converged:
        print(f"crane-twin simulate: warning: {check.warning()}", file=sys.stderr)
    elif not quiet:
        print(f"crane-twin simulate: converged: largest change {100 * check.max_change:.3g} % ({check.index})",
              file=sys.stderr)
    return {"convergence": check.as_dict(), "converged": check.converged}

