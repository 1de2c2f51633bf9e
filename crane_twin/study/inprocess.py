"""The study's in-process worker: one case of ``crane-twin study --in-process``.

:func:`run_case_in_process` writes the same ``DIR/<case>/report.json`` and
:class:`~crane_twin.study.runner.CaseOutcome` as :func:`run_case`, plus
``DIR/<case>/loads.json``, from :func:`crane_twin.runtime.inprocess.simulated_case`
(the case simulated in this process and evaluated as the comfort node does).
"""
from __future__ import annotations

import time
from pathlib import Path

from crane_twin.cycle import RUN_DURATION_S
from crane_twin.runtime.inprocess import simulated_case

__all__ = ["run_case_in_process", "add_convergence", "config_argument", "REPORT_PROVENANCE", "report_figures"]

#: Top-level report.json blocks that say how a report was made, not its figures.
REPORT_PROVENANCE = frozenset({"run", "online", "convergence", "converged"})

def run_case_in_process(task):
    """Worker of ``crane-twin study --in-process``: one case, no ROS; never raises for a failing case.

    ``task`` is a :class:`~crane_twin.study.runner.CaseTask`; its
    ``extra_args`` may carry ``--config FILE`` (as ``crane-twin run``
    takes it) and ``check_convergence`` asks for the half-step repeat.

    Returns
    -------
    CaseOutcome
        ``ok`` with the report dict (also written to ``DIR/<case>/report.json``),
        or the reason in ``message``.
    """
    from crane_twin.errors import CraneTwinError
    from crane_twin.model.parameters import load_parameters
    from crane_twin.study.runner import CaseOutcome, _write_json

    directory = Path(task.out_dir) / task.case
    directory.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    outcome = CaseOutcome(task.case, False, str(directory), 0.0)
    try:
        params = load_parameters(config_argument(task.extra_args))
        report, loads = simulated_case(params, task.case,
                                       RUN_DURATION_S if task.duration_s is None else task.duration_s)
        if task.check_convergence:
            add_convergence(report, task, params)
        _write_json(directory / "report.json", report)
        _write_json(directory / "loads.json", loads)
    except CraneTwinError as error:
        outcome.message = f"{type(error).__name__}: {error}"
    else:
        outcome.ok = True
        outcome.report = report
    outcome.elapsed_s = time.monotonic() - start
    outcome.files = sorted(p.name for p in directory.iterdir())
    return outcome


def add_convergence(report, task, params=None):
    """Add ``convergence`` (:meth:`ConvergenceCheck.as_dict`) and ``converged`` to a case's report.

    The half-step repeat runs in this process (the ROS run equals the
    in-process run bit for bit, so the report is its baseline).

    Parameters
    ----------
    report : dict
        The case's report at the normal step, changed in place.
    task : CaseTask
        Its case, duration and ``--config`` (in ``extra_args``).
    params : CraneParameters, optional
        Already loaded parameters (default: loaded from the task's ``--config``).
    """
    from crane_twin.design.convergence import check_convergence
    from crane_twin.model.parameters import load_parameters

    if params is None:
        params = load_parameters(config_argument(task.extra_args))
    duration = RUN_DURATION_S if task.duration_s is None else task.duration_s
    check = check_convergence(params, task.case, duration, baseline=report)
    report["convergence"] = check.as_dict()
    report["converged"] = check.converged
    return check


def config_argument(extra_args, strict=False):
    """The ``--config`` file among ``crane-twin run`` arguments (``--config F`` or ``--config=F``), else None.

    Parameters
    ----------
    strict : bool
        Refuse any other argument (the in-process path takes no other
        ``crane-twin run`` option).

    Raises
    ------
    ConfigError
        With ``strict``, an argument other than ``--config``.
    """
    from crane_twin.errors import ConfigError

    args = list(extra_args)
    found, i = None, 0
    while i < len(args):
        arg = args[i]
        if arg == "--config" and i + 1 < len(args):
            found, i = Path(args[i + 1]), i + 2
            continue
        if arg.startswith("--config="):
            found = Path(arg.split("=", 1)[1])
        elif strict:
            raise ConfigError(f"--run-arg {arg!r} is not taken with --in-process; allowed: --config=FILE")
        i += 1
    return found


def report_figures(report, path=""):
    """Every number of a report (nested dicts and lists), as ``(path, float)``; the top-level
    :data:`REPORT_PROVENANCE` blocks left out. What "the same indices" compares between two
    reports of one case (``crane-twin run`` and ``study --in-process``)."""
    if isinstance(report, dict):
        for key, value in report.items():
            if not (path == "" and key in REPORT_PROVENANCE):
                yield from report_figures(value, f"{path}.{key}")
    elif isinstance(report, list):
        for i, value in enumerate(report):
            yield from report_figures(value, f"{path}[{i}]")
    elif isinstance(report, (int, float)) and not isinstance(report, bool):
        yield path, float(report)
