"""run the paper's load-case study

``crane-twin study --out DIR [--cases NAMES] [--jobs N | --dask ADDRESS]``
runs each chosen case through ``crane-twin run`` (each with its own
``ROS_DOMAIN_ID``), in parallel, with a progress bar; every case leaves
``DIR/<case>/`` (MCAP, report.json, run.log) and the study leaves
``DIR/study.{md,json,html}`` and ``DIR/fig11.png``. A failing case is
reported and the others finish. Exit codes: 0 every case ok, 1 some cases
failed (study report written), 2 error or every case failed (the failure
report is written into an empty or new ``DIR``; a ``DIR`` holding earlier
results is kept unchanged and the cases' messages are printed).
"""
import fnmatch
import sys
import time

from crane_twin.cli.options import add_out_arguments, number
from crane_twin.errors import ConfigError
from crane_twin.outputs import (
    check_target,
    commit_directory,
    output_errors,
    partial_folder,
    staged_directory,
)
from crane_twin.report.exitcodes import FAILURE, PARTIAL, SUCCESS
from crane_twin.stop import mark_reported, signal_label


def add_arguments(parser):
    add_out_arguments(parser, "study folder")
    # --case too: argparse would otherwise refuse it as an ambiguous prefix of
    # --cases and --case-reports, instead of checking the name.
    parser.add_argument("--cases", "--case", dest="cases", action="append", default=[], metavar="NAMES",
                        help="cases to run: comma-separated names or shell patterns such as 'D1-*-F' "
                             "(repeatable; default all 24)")
    parser.add_argument("--duration", type=number("duration"), default=None, metavar="S",
                        help="simulated seconds per case (default: crane-twin run's)")
    parser.add_argument("--jobs", type=number("jobs"), default=None, metavar="N",
                        help="cases at once on this machine (default: number of cores)")
    parser.add_argument("--dask", default=None, metavar="ADDRESS",
                        help="run the cases on a Dask distributed scheduler (needs the 'dask' extra)")
    parser.add_argument("--domain-base", type=number("domain_base"), default=None, metavar="ID",
                        help="first ROS_DOMAIN_ID to lease for the runs (default: $ROS_DOMAIN_ID + 1)")
    parser.add_argument("--timeout", type=number("timeout"), default=None, metavar="S",
                        help="wall-clock limit per case (default none)")
    parser.add_argument("--no-plots", action="store_true", help="skip fig11.png")
    parser.add_argument("--case-reports", action="store_true",
                        help="also write each case's full report with plots into DIR/<case>/report/")
    parser.add_argument("--run-arg", action="append", default=[], metavar="ARG",
                        help="extra argument passed to every crane-twin run (repeatable), e.g. --run-arg=--config=my.yaml")
    parser.add_argument("--in-process", action="store_true",
                        help="run the cases in-process (simulate and the comfort node's evaluation, no ROS, no "
                             "MCAP): the same report.json indices as crane-twin run; --run-arg takes only --config")
    parser.add_argument("--check-convergence", action="store_true",
                        help="repeat every case at half the RK4 step (in-process) and report converged / the "
                             "largest relative change of SV_RMS, PV_RMS, PV_VDV (converged: false above 2 %%)")


def select_cases(patterns):
    """Case names matching comma-separated names or patterns, in the paper's order.

    Raises
    ------
    ConfigError
        A name or pattern matching no case (the message lists the valid names).
    """
    from crane_twin.cases import CASE_NAMES

    items = [p.strip() for text in patterns for p in text.split(",") if p.strip()]
    if not items:
        return list(CASE_NAMES)
    chosen = set()
    for item in items:
        matched = fnmatch.filter(CASE_NAMES, item)
        if not matched:
            raise ConfigError(f"--cases {item!r} matches no load case; valid cases: {', '.join(CASE_NAMES)}")
        chosen.update(matched)
    return [c for c in CASE_NAMES if c in chosen]


def run(args):
    from crane_twin.runtime.executor import make_executor
    from crane_twin.study.inprocess import config_argument, run_case_in_process
    from crane_twin.study.progress import Progress
    from crane_twin.study.runner import CaseOutcome, CaseTask, run_case
    from crane_twin.study.summary import write_study

    cases = select_cases(args.cases)
    if args.dask and args.jobs is not None:
        raise ConfigError("give either --jobs (local processes) or --dask ADDRESS, not both")
    if args.in_process:
        _check_in_process(args, config_argument(args.run_arg, strict=True))
    out = check_target(args.out, "study", args.overwrite)
    had_results = out.is_dir() and any(out.iterdir())
    worker = run_case_in_process if args.in_process else run_case
    # The cases run into a staging folder beside --out, which replaces it
    # once the study report is written: an interrupted or wholly failed
    # study leaves the old --out as it was.
    with staged_directory(out, "study", args.overwrite) as stage, output_errors(out):
        tasks = [CaseTask(case, str(stage), args.duration, args.domain_base, args.timeout, tuple(args.run_arg),
                          args.case_reports, args.check_convergence)
                 for case in cases]
        outcomes = {}
        start = time.monotonic()
        try:
            with make_executor(args.jobs, args.dask) as executor:
                progress = Progress(len(tasks))
                progress.begin(f"study: {len(tasks)} case(s) on {executor!r}, output in {out}")
                for task, outcome, error in executor.run(worker, tasks):
                    if error is not None:
                        # run_case reports failing runs itself; this is a crash of the
                        # worker (or of run_case), still only this case's failure.
                        outcome = CaseOutcome(task.case, False, str(stage / task.case), 0.0,
                                              message=f"worker error: {type(error).__name__}: {error}")
                    # Name the files where they will be, not in the staging folder.
                    outcome.directory = outcome.directory.replace(str(stage), str(out))
                    outcome.message = outcome.message.replace(str(stage), str(out))
                    outcomes[task.case] = outcome
                    progress.update(task.case, outcome.ok)
                executor_name = repr(executor)
        except KeyboardInterrupt as error:  # the executor has ended the cases under way
            _keep_finished(stage, out, outcomes, error)
            raise
        settings = {"executor": executor_name, "duration_s": args.duration, "cases": cases,
                    "wall_time_s": time.monotonic() - start, "in_process": bool(args.in_process),
                    "check_convergence": bool(args.check_convergence)}
        study = write_study(stage, outcomes, cases, settings, plots=not args.no_plots)
        if len(study["failed"]) == len(cases) and had_results:
            for case in study["failed"]:
                print(f"crane-twin study: case {case} failed: {outcomes[case].message}", file=sys.stderr)
            raise ConfigError(f"every case failed; {out} is unchanged (it holds earlier results)")
    for case in study["failed"]:
        print(f"crane-twin study: case {case} failed: {outcomes[case].message}", file=sys.stderr)
    for case in study["unconverged"]:
        print(f"crane-twin study: warning: case {case} {study['cases'][case]['convergence_warning']}",
              file=sys.stderr)
    for claim in study["claims"]:
        print(f"{claim['status']:>13}: {claim['claim']}: {claim['detail']}")
    print(f"study report: {out / 'study.md'}")
    if len(study["failed"]) == len(cases):
        return FAILURE
    return PARTIAL if study["failed"] else SUCCESS


def _keep_finished(stage, out, outcomes, error):
    """After a stop signal: the cases' folders written so far (finished ones, and what an
    interrupted ``crane-twin run`` kept) go to ``out`` if it was empty, else ``out.partial``."""
    keep = partial_folder(out)
    commit_directory(stage, keep, "study")
    done = sorted(case for case, outcome in outcomes.items() if outcome.ok)
    print(f"crane-twin study: interrupted ({signal_label(error)}); kept {len(done)} finished case(s)"
          f"{': ' + ', '.join(done) if done else ''} and the interrupted ones' files in {keep}"
          f"{f'; {out} (earlier results) is unchanged' if keep != out else ''}", file=sys.stderr)
    mark_reported(error)


def _check_in_process(args, config):
    """Options that mean nothing without ROS, and the --config file, before anything runs."""
    if args.case_reports:
        raise ConfigError("--case-reports analyses each case's MCAP, which --in-process does not record; "
                          "leave out one of them")
    if config is not None:
        from crane_twin.model.parameters import load_parameters

        if not config.is_file():
            raise ConfigError(f"--run-arg --config {config}: no such file")
        load_parameters(config)

