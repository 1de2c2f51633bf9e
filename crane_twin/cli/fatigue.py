"""rainflow load spectra and damage-equivalent loads of a bag or simulate output

``crane-twin fatigue SOURCE --out DIR`` counts the cycles of every load
signal of SOURCE (a bag, ours or foreign, or a ``crane-twin simulate``
folder) per ASTM E1049-85 and writes DIR/fatigue.json (schema
``crane_twin.fatigue/1``), fatigue.md and a self-contained fatigue.html with
the load spectra and time histories. ``--topic NAME=/topic[:field]`` picks
topics and fields; ``--slopes``, ``--n-ref`` set the S-N curve of the
damage-equivalent ranges; ``--reference-range [SIGNAL=]VALUE`` adds EN
13001-3-1's stress-history parameter. Exit 0, or 2 with one line naming the
problem (DIR then as it was).
"""
import sys

from crane_twin.cli.options import add_out_arguments, number
from crane_twin.fatigue.evaluate import check_slopes, parse_reference_ranges
from crane_twin.fatigue.rainflow import N_REF, SLOPES
from crane_twin.fatigue.sources import parse_pick
from crane_twin.outputs import check_inputs_outside, check_target, output_errors, staged_directory


def add_arguments(parser):
    parser.add_argument("source", metavar="SOURCE", help="bare .mcap, rosbag2 folder, or crane-twin simulate --out folder")
    add_out_arguments(parser, "output folder: fatigue.json, fatigue.md, fatigue.html, the plots")
    parser.add_argument("--topic", action="append", default=[], metavar="NAME=/TOPIC[:FIELD]",
                        help="a load topic (WrenchStamped, JointState effort, Float64-like scalar) and optionally "
                             "one field or group (wrench.force, wrench.torque.bending, effort.psi_c2, data); "
                             "repeatable; default every WrenchStamped topic")
    parser.add_argument("--slopes", default=",".join(f"{m:g}" for m in SLOPES), metavar="M[,M...]",
                        help="S-N slopes m of the damage-equivalent ranges (default 3,5: EN 13001-3-1 welded "
                             "details and base material)")
    parser.add_argument("--n-ref", type=number("n_ref"), default=N_REF, metavar="N",
                        help=f"reference number of cycles N_ref (default {N_REF:g})")
    parser.add_argument("--reference-range", action="append", default=[], metavar="[SIGNAL=]VALUE",
                        help="reference range S_ref in the signal's unit for EN 13001-3-1's stress-history "
                             "parameter s_m; SIGNAL a key or pattern (default all signals); repeatable")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots (fatigue.html then has none)")


def run(args) -> int:
    from crane_twin.fatigue.evaluate import evaluate_signals
    from crane_twin.fatigue.sources import read_signals
    from crane_twin.report.fatigue import summary_line, write_fatigue

    slopes = check_slopes(args.slopes.split(","))  # option errors first: exit 2 before reading anything
    references = parse_reference_ranges(args.reference_range)
    picks = [parse_pick(text) for text in args.topic]
    check_target(args.out, "fatigue", args.overwrite)
    check_inputs_outside(args.out, [args.source], "source")
    signals, notes, kind = read_signals(args.source, picks)
    result = evaluate_signals(signals, slopes, args.n_ref, references,
                              source={"path": str(args.source), "kind": kind}, notes=notes)
    with staged_directory(args.out, "fatigue", args.overwrite) as stage, output_errors(args.out):
        write_fatigue(stage, result, signals, with_plots=not args.no_plots)
    for note in notes:
        print(f"crane-twin fatigue: note: {note}", file=sys.stderr)
    print(f"{args.source}: {len(result['signals'])} load signals -> {args.out}/fatigue.json; largest: "
          f"{summary_line(result)}")
    return 0
