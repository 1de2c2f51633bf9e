"""Run one load case of a study: ``crane-twin run`` in a child process.

Each case runs as its own ``crane-twin run`` (all ROS nodes, recorder, MCAP)
with a leased ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``,
so concurrent cases never see each other. Its console output goes to
``DIR/<case>/run.log``; the outcome carries the case's report dict back to
the study (also across a Dask cluster).
"""
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from crane_twin.outputs import atomic_write_text
from crane_twin.stop import die_with_parent
from crane_twin.study.domains import lease_domain

# The crane-twin command in this interpreter (the console script may not be on
# PATH inside a worker).
CLI_BOOTSTRAP = "import sys; from crane_twin.cli import main; sys.exit(main())"


@dataclass(frozen=True)
class CaseTask:
    """One case to run.

    Attributes
    ----------
    case : str
        Load-case name (``D1-F2-d20-F``).
    out_dir : str
        The study directory; the case writes into ``out_dir/<case>/``.
    duration_s : float or None
        Simulated time [s]; ``None`` = ``crane-twin run``'s default.
    domain_base : int or None
        First ROS domain ID to try leasing.
    timeout_s : float or None
        Wall-clock limit of the run [s].
    extra_args : tuple of str
        More ``crane-twin run`` arguments (e.g. ``--config FILE``).
    case_report : bool
        Also analyse the case's MCAP offline into ``DIR/<case>/report/``
        (report.md, report.html, PNG plots).
    check_convergence : bool
        Repeat the case in-process at half the RK4 step and add
        ``convergence``/``converged`` to its report
        (:func:`crane_twin.study.inprocess.add_convergence`).
    """

    case: str
    out_dir: str
    duration_s: float | None = None
    domain_base: int | None = None
    timeout_s: float | None = None
    extra_args: tuple = ()
    case_report: bool = False
    check_convergence: bool = False


@dataclass
class CaseOutcome:
    """What a case run left: status, its report dict, where its files are."""

    case: str
    ok: bool
    directory: str
    elapsed_s: float
    report: dict | None = None
    message: str = ""
    domain_id: int | None = None
    files: list = field(default_factory=list)


def run_command(task):
    """The ``crane-twin run`` command line for ``task`` (without the domain)."""
    cmd = [sys.executable, "-c", CLI_BOOTSTRAP, "run", "--case", task.case,
           "--out", str(Path(task.out_dir) / task.case)]
    if task.duration_s is not None:
        cmd += ["--duration", repr(float(task.duration_s))]
    return cmd + list(task.extra_args)


def _tail(path, lines=12):
    try:
        return "\n".join(Path(path).read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def _settle_log(log_path, directory, returncode, started):
    """Move the run's console log into the folder its outputs went to; its new path.

    A complete run's outputs are in ``directory``; a failed run's in
    ``directory`` if it was empty, else in a ``<case>.partial`` beside it
    made since ``started`` (wall clock [s]).
    """
    partial = directory.with_name(directory.name + ".partial")
    fresh = partial.is_dir() and partial.stat().st_mtime >= started
    home = partial if returncode != 0 and fresh else directory
    home.mkdir(parents=True, exist_ok=True)
    os.replace(log_path, home / "run.log")
    return home / "run.log"


def run_case(task):
    """Run one case to completion; never raises for a failing run.

    Returns
    -------
    CaseOutcome
        ``ok`` when ``crane-twin run`` exited 0 and left a readable
        ``report.json``; otherwise ``message`` says why, with the log's tail.
    """
    directory = Path(task.out_dir) / task.case
    # The console log goes beside the case's folder while the run is on:
    # `crane-twin run` may replace its --out folder whole when it finishes
    # (staged outputs), which would take a log inside it along.
    live_log = Path(task.out_dir) / f".{task.case}.run.log"
    Path(task.out_dir).mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    started = time.time()
    with lease_domain(task.domain_base) as domain_id:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        with open(live_log, "w") as log:
            try:
                proc = subprocess.run(run_command(task), env=env, stdout=log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, timeout=task.timeout_s, preexec_fn=die_with_parent)
                returncode = proc.returncode
            except subprocess.TimeoutExpired:
                returncode = None
    log_path = _settle_log(live_log, directory, returncode, started)
    elapsed = time.monotonic() - start
    files = sorted(p.name for p in directory.iterdir())
    outcome = CaseOutcome(task.case, False, str(directory), elapsed, domain_id=domain_id, files=files)
    if returncode is None:
        outcome.message = f"timed out after {task.timeout_s} s (log: {log_path})"
        return outcome
    if returncode != 0:
        outcome.message = f"crane-twin run exited {returncode}; last lines of {log_path}:\n{_tail(log_path)}"
        return outcome
    report_path = directory / "report.json"
    try:
        outcome.report = json.loads(report_path.read_text())
    except (OSError, ValueError) as error:
        outcome.message = f"no readable {report_path} after the run ({error})"
        return outcome
    if task.check_convergence:
        from crane_twin.errors import CraneTwinError
        from crane_twin.study.inprocess import add_convergence

        try:
            add_convergence(outcome.report, task)
        except CraneTwinError as error:
            outcome.message = f"convergence check failed: {error}"
            return outcome
        _write_json(report_path, outcome.report)
    outcome.ok = True
    if task.case_report:
        _case_report(directory, outcome)
    return outcome


def _write_json(path, data):
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")  # a reader never sees half a file


def _case_report(directory, outcome):
    """Offline report of the case's MCAP into ``directory/report/``; a failure
    here is noted in the outcome's message, the case stays ok (its figures
    come from the run's own report.json)."""
    from crane_twin.errors import CraneTwinError
    from crane_twin.report.analysis import analyze_bag, write_analysis

    bags = sorted(directory.glob("*.mcap")) or sorted(directory.glob("*/*.mcap"))
    if not bags:
        outcome.message = "no MCAP found for the case report"
        return
    try:
        write_analysis(analyze_bag(bags[0]), directory / "report", title=f"{outcome.case}: vibration comfort")
    except CraneTwinError as error:
        outcome.message = f"case report not written: {error}"
