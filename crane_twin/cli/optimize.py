"""Optimise parameters for comfort under constraints: best.yaml, history, convergence plot."""
import argparse
import os
import sys

from crane_twin.cli.options import add_out_arguments
from crane_twin.cli.sweep import add_run_arguments
from crane_twin.errors import ConfigError
from crane_twin.stop import mark_reported, signal_label

EPILOG = """PATH: a numeric leaf of config/crane.yaml or one element of it (seat.support_damping[2]);
range LOW:HIGH, LOW:HIGH:log, or factors of the file's value x0.5:x2.
INDEX (objective, constraints): sv_rms sv_vdv t15 pv_rms.<location> pv_vdv.<location>
seat_travel_x|y|z drive_max_<drive> friction_energy. See docs/design.md."""


def add_arguments(parser):
    parser.epilog = EPILOG
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument("--vary", action="append", required=True, metavar="PATH=LOW:HIGH",
                        help="a parameter and its search range (repeat for more)")
    parser.add_argument("--objective", required=True, metavar="INDEX[:mean|max|min]",
                        help="index to minimise, aggregated over the cases (default mean)")
    parser.add_argument("--maximize", action="store_true", help="maximise the objective instead (e.g. t15)")
    parser.add_argument("--constraint", action="append", default=[], metavar="INDEX<=LIMIT",
                        help="a limit every case must meet, INDEX<=LIMIT or INDEX>=LIMIT (repeatable)")
    parser.add_argument("--cases", required=True, metavar="LIST",
                        help="load cases: names, 'all' or patterns, comma-separated")
    parser.add_argument("--budget", required=True, help="trials (each: one variant over every case)")
    add_out_arguments(parser, "results folder", "resumed, runs done not run again (an optimize or sweep results.json)")
    parser.add_argument("--seed", default="0", help="sampler seed (default 0)")
    parser.add_argument("--batch", default="4",
                        help="trials evaluated at once (default 4; fixed, so results do not depend on --jobs)")
    add_run_arguments(parser)
    parser.add_argument("--no-plots", action="store_true", help="no convergence.png")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")


class _Progress:
    """A tqdm bar over the trials (time left), its postfix the best feasible so far."""

    def __init__(self, problem, quiet):
        self.problem = problem
        self.bar = None
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=problem.budget, unit="trial", desc="optimize", file=sys.stderr, dynamic_ncols=True)

    def __call__(self, records):
        if self.bar is None:
            return
        from crane_twin.design.optimize import best_record

        best = best_record(records, self.problem.objective)
        if best is not None and best.feasible:
            self.bar.set_postfix_str(f"best {self.problem.objective.name} {best.objective:.5g} (trial {best.number})",
                                     refresh=False)
        self.bar.update(len(records) - self.bar.n)

    def close(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def checking(self, best):
        """Before the best's half-step repeat."""
        if self.bar is not None:
            self.close()
            print(f"crane-twin optimize: best trial {best.number}; convergence check: its runs at half the step "
                  f"(unless the store has them)", file=sys.stderr)


def run(args) -> int:
    from crane_twin.design.designs import check_option
    from crane_twin.design.optimize import (
        Problem,
        StoreEvaluator,
        optimize,
        parse_bound,
        parse_constraint,
        parse_objective,
    )
    from crane_twin.design.optimize_report import write_outputs
    from crane_twin.design.store import ResultStore, check_results_folder
    from crane_twin.design.sweep import parse_cases
    from crane_twin.model.parameters import load_parameters
    from crane_twin.runtime.executor import make_executor

    try:
        import optuna
    except ImportError:
        raise ConfigError("crane-twin optimize needs Optuna: pip install 'crane_twin[optimize]'") from None
    # Every input is checked before anything in --out is created or changed.
    params = load_parameters(args.config)
    objective = parse_objective(args.objective, "maximize" if args.maximize else "minimize")
    constraints = tuple(parse_constraint(text) for text in args.constraint)
    bounds = tuple(parse_bound(text, params.raw) for text in args.vary)
    cases = tuple(parse_cases(args.cases))
    problem = Problem(bounds, objective, constraints, cases, budget=check_option("budget", args.budget),
                      seed=check_option("seed", args.seed), batch=check_option("batch", args.batch),
                      duration_s=check_option("duration", args.duration))
    jobs = check_option("jobs", args.jobs) if args.jobs is not None else (os.cpu_count() or 1)
    out = check_results_folder(args.out, "optimize", args.overwrite)
    store = ResultStore(out)  # loads (and checks) an earlier run's results

    settings = {"vary": list(args.vary), "objective": objective.name, "direction": objective.direction,
                "constraints": [c.name for c in constraints], "cases": list(cases), "budget": problem.budget,
                "seed": problem.seed, "batch": problem.batch, "duration_s": problem.duration_s,
                "parameter_file": params.source, "sampler": f"optuna {optuna.__version__} TPESampler"}
    # The executor first: an unreachable Dask scheduler is an input error that leaves --out as it was.
    executor = make_executor(jobs, args.dask) if (args.dask or jobs > 1) else None
    if not args.quiet:
        where = f"Dask {args.dask}" if args.dask else (f"{jobs} processes" if jobs > 1 else "this process")
        print(f"crane-twin optimize: {problem.budget} trials x {len(cases)} cases on {where}, "
              f"{len(store)} rows already in {out}", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    evaluate = StoreEvaluator(params, store, executor, problem.duration_s)
    progress = _Progress(problem, args.quiet)
    try:
        result = optimize(problem, evaluate, params, progress, progress.checking)
    except KeyboardInterrupt as error:
        if executor is not None:
            executor.close(cancel=True)
        progress.close()
        store.write()
        print(f"crane-twin optimize: interrupted ({signal_label(error)}); kept {out / 'results.json'} with the "
              f"{len(store)} runs finished; the same command resumes", file=sys.stderr)
        mark_reported(error)
        raise
    finally:
        if executor is not None:
            executor.close()
    progress.close()
    write_outputs(out, result, params, settings, plots=not args.no_plots)
    best = result.best
    if best is None:
        print("crane-twin optimize: no trial could be evaluated; see history.csv", file=sys.stderr)
        return 1
    values = ", ".join(f"{path} = {value:.6g}" for path, value in best.values.items())
    print(f"best: trial {best.number}: {values}: {objective.name} = {best.objective:.6g}"
          + "".join(f", {c.index} = {best.constraints[c.name]:.4g}" for c in constraints))
    for row in best.rows:
        if row.get("converged") is False:
            print(f"crane-twin optimize: warning: the best is not converged in {row['case']}: "
                  f"{row.get('convergence_index')} moves {100 * row.get('convergence_max_change', 0):.3g} % "
                  f"at half the step", file=sys.stderr)
    if not best.feasible:
        print("crane-twin optimize: warning: no trial met the constraints; best.yaml is the least infeasible",
              file=sys.stderr)
    reused = f", {result.reused} found in {out} from before" if result.reused else ""
    print(f"wrote {out / 'best.yaml'}, {out / 'optimize.md'} ({result.ran} runs now{reused})")
    return 0 if best.feasible else 1
