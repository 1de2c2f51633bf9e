"""Sweep parameters and cases in-process: results.csv/json, sweep.md and sweep.html."""
import argparse
import os
import sys
from pathlib import Path

from crane_twin.cli.options import add_out_arguments
from crane_twin.cycle import RUN_DURATION_S
from crane_twin.stop import mark_reported, signal_label

EPILOG = """PATH: a numeric leaf of config/crane.yaml (seat.support_stiffness), one element
(seat.support_stiffness[2]), a cycle key (cycle.slew_mid_velocity), or a case axis
(case.damping=0,1  case.friction=1,2  case.offset=0,10,20  case.load=F,E).
SPEC: 4e3,9e3,16e3 | 4e3:16e3:7 | 4e3:16e3:7:log | x0.5,x1,x2 | x0.5:x2:4
(--design lhs also takes LOW:HIGH without a count). See docs/design.md."""


def add_run_arguments(parser):
    """Where and how long the design layer runs: --jobs | --dask, --duration, --config
    (shared by sweep and optimize; checked by design.designs.check_option)."""
    runner = parser.add_mutually_exclusive_group()
    runner.add_argument("--jobs", default=None, help="worker processes (default: one per core; 1 = in this process)")
    runner.add_argument("--dask", default=None, metavar="ADDRESS", help="run on a Dask scheduler (tcp://host:8786)")
    parser.add_argument("--duration", default=str(RUN_DURATION_S),
                        help=f"simulated time per run [s] (default {RUN_DURATION_S:g}; indices at t = 13 s)")
    parser.add_argument("--config", type=Path, default=None, help="base parameter file (default config/crane.yaml)")


def add_arguments(parser):
    parser.epilog = EPILOG
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument("--vary", action="append", required=True, metavar="PATH=SPEC",
                        help="an axis of the study (repeat for more axes)")
    parser.add_argument("--cases", required=True, metavar="LIST",
                        help="load cases: names, 'all' or patterns, comma-separated (D1-F2-d20-F,D1-F?-d0-*)")
    add_out_arguments(parser, "results folder", "resumed, rows done not run again (a sweep or optimize results.json)")
    parser.add_argument("--design", default="grid", help="grid (every combination, default) or lhs (Latin hypercube)")
    parser.add_argument("--samples", default=None, help="points of --design lhs")
    parser.add_argument("--seed", default="0", help="seed of --design lhs (default 0)")
    add_run_arguments(parser)
    parser.add_argument("--check-convergence", action="store_true",
                        help="repeat every run at half the step; mark rows whose indices move > 2 %%")
    parser.add_argument("--pareto", default=None, metavar="A,B", help="two objectives for a Pareto front (sv_rms,seat_travel_z)")
    parser.add_argument("--no-plots", action="store_true", help="sweep.md/html without figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _to_run(todo: int, jobs: int, dask) -> str:
    """The banner's end: how many runs are left and where they run."""
    if todo == 0:
        return "nothing to run"
    if dask:
        return f"{todo} to run on Dask {dask}"
    workers = min(jobs, todo)
    return f"{todo} to run on " + ("this process" if jobs <= 1 else f"{workers} process{'es' if workers > 1 else ''}")


def run(args) -> int:
    from crane_twin.design.designs import check_option
    from crane_twin.design.report import check_objectives, write_sweep_report
    from crane_twin.design.store import ResultStore, check_results_folder
    from crane_twin.design.sweep import (
        parse_cases,
        plan_sweep,
        run_sweep,
        sweep_executor,
    )
    from crane_twin.design.variants import parse_vary
    from crane_twin.model.parameters import load_parameters

    # Every input is checked before anything in --out is created or changed.
    axes = [parse_vary(text) for text in args.vary]
    cases = parse_cases(args.cases)
    objectives = check_objectives(args.pareto) if args.pareto else None
    jobs = check_option("jobs", args.jobs) if args.jobs is not None else (os.cpu_count() or 1)
    seed = check_option("seed", args.seed)
    samples = args.samples if args.samples is None else check_option("samples", args.samples)
    params = load_parameters(args.config)
    plan = plan_sweep(params, axes, cases, design=args.design, samples=samples, seed=seed,
                      duration_s=args.duration, check_convergence=args.check_convergence)
    out = check_results_folder(args.out, "sweep", args.overwrite)
    store = ResultStore(out)  # loads (and checks) an earlier run's results

    todo = len(store.missing(plan.keys, args.check_convergence))
    quiet = args.quiet
    if not quiet:
        print(f"crane-twin sweep: {len(plan.variants)} variants x {len(cases)} cases = {len(plan.tasks)} runs"
              f"{f' ({plan.duplicates} duplicates left out)' if plan.duplicates else ''}, "
              f"{len(plan.tasks) - todo} already in {out}, {_to_run(todo, jobs, args.dask)}", file=sys.stderr)
    executor = None  # connecting to a Dask scheduler can fail: before --out is created
    if args.dask or jobs > 1:
        executor = sweep_executor(min(jobs, max(todo, 1)), args.dask)
    out.mkdir(parents=True, exist_ok=True)
    bar = None
    if not quiet:
        from tqdm import tqdm

        bar = tqdm(total=len(plan.tasks), initial=len(plan.tasks) - todo, unit="run", desc="sweep", file=sys.stderr,
                   dynamic_ncols=True)

    def on_row(row):
        if bar is not None:
            bar.set_postfix_str(f"{row.get('case', row.get('base_case'))} {row.get('status')}", refresh=False)
            bar.update(1)

    try:
        counts = run_sweep(plan, store, executor, on_row)
    except KeyboardInterrupt as error:
        if executor is not None:
            executor.close(cancel=True)
        if bar is not None:
            bar.close()
        store.write()
        write_sweep_report(out, plan, store, "interrupted: the rows finished so far", objectives, plots=False)
        print(f"crane-twin sweep: interrupted ({signal_label(error)}); kept {out / 'results.csv'} with the "
              f"{len(store)} rows finished; the same command resumes", file=sys.stderr)
        mark_reported(error)
        raise
    finally:
        if executor is not None:
            executor.close()
    if bar is not None:
        bar.close()
    store.write()
    text = (f"{counts.total} runs: {counts.already} found done, {counts.ran} run now "
            f"({counts.ok} ok, {counts.invalid} invalid, {counts.failed} failed) in {counts.wall_s:.1f} s")
    write_sweep_report(out, plan, store, text, objectives, plots=not args.no_plots)
    rows = [store.get(k) for k in plan.keys]
    for row in [r for r in rows if r and r.get("converged") is False][:10]:
        print(f"warning: {row['case']} {row['key']}: not converged, {row.get('convergence_index')} moved "
              f"{100 * row.get('convergence_max_change', 0):.1f} % at half the step", file=sys.stderr)
    if not quiet:
        print(f"crane-twin sweep: {text}; wrote {out / 'results.csv'}, {out / 'sweep.html'}", file=sys.stderr)
    return 1 if any(r and r.get("retry") for r in rows) else 0
