"""comfort report of one or more bags

``crane-twin analyze BAG [BAG...] --out DIR`` reads any rosbag2 MCAP (a bare
``.mcap`` or a rosbag2 directory) and writes report.json, report.md,
report.html and PNG plots. One bag reports into DIR; several bags report into
``DIR/<bag name>/`` each, plus ``DIR/summary.md``. Topics default to ours
(``/crane/<location>/imu``); ``--topic seat=/imu/data`` maps a foreign bag's
topic, ``--axes seat=-y,x,z`` (or a 3×3 matrix) a rotated sensor.

Exit codes: 0 every bag analysed completely; 1 partial success (a damaged
bag analysed as far as readable, or one of several bags failed); 2 failure
(nothing analysed: the message says why). A bag with load topics
(``geometry_msgs/msg/WrenchStamped``, e.g. ``/crane/loads/<joint>``) also gets
the fatigue section of ``crane-twin fatigue``: in report.json/md/html and as
fatigue.json, fatigue.md, fatigue.html beside them.
"""
import sys
from pathlib import Path

from crane_twin.cli.options import add_out_arguments, number
from crane_twin.errors import CraneTwinError
from crane_twin.outputs import check_inputs_outside, check_target, output_errors, staged_directory
from crane_twin.report.exitcodes import PARTIAL, SUCCESS


def add_arguments(parser):
    parser.add_argument("bags", nargs="+", metavar="BAG", help="bare .mcap file or rosbag2 directory")
    add_out_arguments(parser, "report folder")
    parser.add_argument("--topic", action="append", default=[], metavar="LOCATION=TOPIC",
                        help="topic of a location (seat_mount, seat, backrest, feet); repeatable; "
                             "default /crane/<location>/imu for all four")
    parser.add_argument("--axes", action="append", default=[], metavar="LOCATION=SPEC",
                        help="sensor-to-ISO axes of a location: signed axes '-y,x,z' (ISO x = sensor -y, ...) "
                             "or a 3×3 matrix '0,-1,0;1,0,0;0,0,1'; repeatable")
    parser.add_argument("--standard", default="iso2631-1", choices=("iso2631-1", "bs6841"),
                        help="weighting standard (default iso2631-1)")
    parser.add_argument("--rate", type=number("analysis_rate"), default=None, metavar="HZ",
                        help="resample every location to this rate (default: the records' own)")
    parser.add_argument("--max-gap", type=number("max_gap"), default=None, metavar="S",
                        help="longest gap in a record bridged by interpolation (default 0.05 s); "
                             "a longer one is an error")
    parser.add_argument("--start", type=number("window_start"), default=None, metavar="S",
                        help="evaluate from S seconds after the record's start (default: the start)")
    parser.add_argument("--end", type=number("window_end"), default=None, metavar="S",
                        help="evaluate up to S seconds after the record's start (e.g. 13, the paper's t); "
                             "default: a bag of crane-twin run up to the report instant of that run's "
                             "comfort node (its report_at_s, 13 s by default), any other bag to its end")
    parser.add_argument("--whole-record", action="store_true",
                        help="evaluate to the record's end even on a bag of crane-twin run")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")


def _report_dir(out, bag, several, used):
    if not several:
        return out
    name = Path(bag).name
    name = name[:-5] if name.endswith(".mcap") else name
    candidate, k = name, 1
    while candidate in used:
        k += 1
        candidate = f"{name}-{k}"
    used.add(candidate)
    return out / candidate


def run(args):
    from crane_twin.report.analysis import analyze_bag, write_analysis
    from crane_twin.report.fatigue import write_fatigue
    from crane_twin.report.mapping import build_channels
    from crane_twin.report.render import headline

    channels = build_channels(args.topic, args.axes)  # option errors: exit 2 before any bag
    check_inputs_outside(args.out, args.bags, "bag")
    check_target(args.out, "analyze", args.overwrite)  # an unwritable --out fails before the first bag is read
    several = len(args.bags) > 1
    used, results, failures = set(), [], []
    # Every report goes into a staging folder that replaces --out only when
    # all are written: a failure or Ctrl-C leaves the old --out as it was.
    with staged_directory(args.out, "analyze", args.overwrite) as stage, output_errors(args.out):
        for bag in args.bags:
            directory = _report_dir(args.out, bag, several, used)
            try:
                analysis = analyze_bag(bag, channels, standard=args.standard, sample_rate_hz=args.rate,
                                       max_gap_s=args.max_gap, keep_weighted=not args.no_plots,
                                       start_s=args.start, end_s=args.end, recorded_end=not args.whole_record)
            except CraneTwinError as error:
                if not several:
                    raise
                print(f"crane-twin analyze: error: {bag}: {error}", file=sys.stderr)
                failures.append((bag, str(error)))
                continue
            fatigue = _fatigue(bag, analysis)
            write_analysis(analysis, stage / directory.relative_to(args.out), plots=not args.no_plots)
            if fatigue is not None:
                write_fatigue(stage / directory.relative_to(args.out), *fatigue, with_plots=not args.no_plots)
            for warning in analysis.warnings:
                print(f"crane-twin analyze: warning: {bag}: {warning}", file=sys.stderr)
            report = analysis.report
            if report["source"].get("report_instant_s") is not None:
                print(f"{bag}: evaluated {report['source']['window']} (--end S or --whole-record to change)")
            print(f"{bag}: {headline(report)} -> {directory}")
            results.append((bag, directory, analysis))
        if not results:
            raise CraneTwinError(f"none of the {len(args.bags)} bags could be analysed; {args.out} is unchanged")
        if several:
            _write_summary(stage, results, failures)
    if failures or any(a.partial for _b, _d, a in results):
        return PARTIAL
    return SUCCESS


def _fatigue(bag, analysis):
    """The bag's fatigue evaluation (its WrenchStamped topics), put into the report's ``fatigue``
    block; None without load topics. A load record that cannot be counted is a warning of the
    comfort analysis, not its failure."""
    from crane_twin.report.fatigue import bag_fatigue

    try:
        fatigue = bag_fatigue(bag)
    except CraneTwinError as error:
        analysis.warnings.append(f"fatigue of the load topics skipped: {error}")
        return None
    if fatigue is not None:
        analysis.report["fatigue"] = fatigue[0]
    return fatigue


def _write_summary(out, results, failures):
    from crane_twin.report.render import format_number

    out.mkdir(parents=True, exist_ok=True)
    lines = ["# Comfort reports", "", "| bag | SV_RMS [m/s²] | SV_VDV [m/s^1.75] | T15 [s] | comfort class | report |",
             "|---|---|---|---|---|---|"]
    for bag, directory, analysis in results:
        r = analysis.report
        lines.append(f"| {bag} | {format_number(r.get('sv_rms'))} | {format_number(r.get('sv_vdv'))} "
                     f"| {format_number(r.get('t15'))} "
                     f"| {r.get('comfort_class')} | [{directory.name}]({directory.name}/report.md) |")
    for bag, message in failures:
        lines.append(f"| {bag} | failed: {message} | | | | |")
    (out / "summary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
