"""One case without ROS: ``simulate`` and the comfort node's evaluation, in this process.

:func:`simulated_report` gives the report ``crane-twin run`` writes (its
indices to the last bits): the ROS run's Imu samples are the in-process
run's (docs/ros.md: the simulator node uses :func:`simulate`'s pieces and
its decimators do not depend on the block size), and :func:`node_report`
feeds them to :class:`~crane_twin.comfort.ComfortEvaluator` in the blocks
the online comfort node uses (``crane_twin/nodes/comfort.py``: samples in
(previous boundary, boundary] on a 10 ms grid of stamps, the report at
min(13 s, duration)), so even the summation order is the node's.
:func:`run_case_in_process` is the study's worker for ``crane-twin study
--in-process``: the same ``DIR/<case>/report.json`` and
:class:`~crane_twin.study.runner.CaseOutcome` as :func:`run_case`, plus
``DIR/<case>/loads.json`` (:func:`simulated_case`: each crane joint's peak
loads and DELs, the support forces' peaks).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from crane_twin.cycle import CYCLE_END_S, RUN_DURATION_S
from crane_twin.fatigue.joints import load_figures

__all__ = ["NODE_BLOCK_S", "node_report", "result_report", "simulated_report", "simulated_case",
           "run_case_in_process", "add_convergence", "config_argument", "REPORT_PROVENANCE", "report_figures"]

#: Top-level report.json blocks that say how a report was made, not its figures.
REPORT_PROVENANCE = frozenset({"run", "online", "convergence", "converged"})

#: The comfort node's evaluation block (config/nodes.yaml comfort.block_s) [s].
NODE_BLOCK_S = 0.01
_NS = 1_000_000_000


def node_report(acceleration, time_ns, report_at_s, *, sample_rate_hz=1000.0, standard="iso2631-1",
                block_s=NODE_BLOCK_S):
    """The comfort node's final report of acceleration streams, fed as the node feeds them.

    Parameters
    ----------
    acceleration : dict
        ``{location: (n, 3)}`` ISO-axis accelerations [m/s²], one time base.
    time_ns : int64 (n,)
        Sample stamps [ns], increasing.
    report_at_s : float
        Report instant [s]: samples stamped up to it count.
    sample_rate_hz, standard, block_s
        The node's parameters of the same names (config/nodes.yaml's values by default).

    Returns
    -------
    dict
        :meth:`ComfortEvaluator.report` (schema ``crane_twin.comfort/1``).
    """
    from crane_twin.comfort import ComfortEvaluator

    locations = list(acceleration)
    evaluator = ComfortEvaluator(sample_rate_hz, standard, locations)
    stamps = np.asarray(time_ns, dtype=np.int64)
    report_ns = int(round(report_at_s * _NS))
    chunk_ns = int(round(block_s * _NS))
    # The node's block ends: every multiple of block_s up to the report instant,
    # and the instant itself (its 0.1 s publications fall on the same grid).
    bounds = np.arange(chunk_ns, report_ns, chunk_ns, dtype=np.int64).tolist() + [report_ns]
    cuts = np.searchsorted(stamps, bounds, side="right")
    start = 0
    for stop in cuts.tolist():
        if stop > start:
            evaluator.update_all({loc: np.asarray(acceleration[loc][start:stop]) for loc in locations})
            start = stop
    return evaluator.report()


def simulated_report(params, case, duration_s=RUN_DURATION_S, *, step_ns=None, report_at_s=CYCLE_END_S):
    """The comfort report of one case simulated in-process, as ``crane-twin run`` writes it.

    Parameters
    ----------
    params : CraneParameters
    case : str or LoadCase
    duration_s : float
        Length of the run [s]; the report is at min(``report_at_s``, duration),
        so only that much is integrated (the filters are causal: the samples
        up to it do not depend on what follows).
    step_ns : int or None
        RK4 step [ns]; ``None`` = the model's default (1e-4 s).

    Returns
    -------
    report : dict
        Comfort report plus ``run`` (case, duration, report instant, step,
        wall time, ``in_process: true``, the simulator's statistics).
    """
    return simulated_case(params, case, duration_s, step_ns=step_ns, report_at_s=report_at_s, loads=False)[0]


def simulated_case(params, case, duration_s=RUN_DURATION_S, *, step_ns=None, report_at_s=CYCLE_END_S, loads=True):
    """:func:`simulated_report` and the run's loads (``loads.json`` of ``study --in-process``).

    Returns
    -------
    report : dict
    loads : dict or None
        With ``loads``: the joint-load figures of :func:`crane_twin.fatigue.joints.load_figures`
        over the simulated time, the loads stream's rate, and the largest force of each base and
        seat support [N] (world axes, the supports' order in crane.yaml).
    """
    from crane_twin.model.simulator import DT_NS, simulate

    step_ns = DT_NS if step_ns is None else step_ns
    until_s = min(report_at_s, duration_s)
    wall0 = time.perf_counter()
    result = simulate(params, case, duration_s=until_s, step_ns=step_ns, support_forces=loads)
    report = result_report(result, duration_s, step_ns, time.perf_counter() - wall0, report_at_s)
    if not loads:
        return report, None
    out = {"schema": "crane_twin.loads/1", "case": result.case, "duration_s": until_s,
           "loads_rate_hz": result.loads_rate_hz,
           "frames": "joint j: the wrench link j receives at its joint, in its own frame crane/<link>; "
                     "supports: world axes",
           "joints": load_figures(result),
           "base_support_force_max": np.linalg.norm(result.base_support_force, axis=2).max(axis=0).tolist(),
           "seat_support_force_max": np.linalg.norm(result.seat_support_force, axis=2).max(axis=0).tolist()}
    return report, out


def result_report(result, duration_s, step_ns, wall_s, report_at_s=CYCLE_END_S):
    """The report ``crane-twin run`` writes, of a finished in-process :func:`simulate` result.

    Parameters
    ----------
    result : SimulationResult
        Its acceleration streams at the comfort node's 1 kHz, covering
        min(``report_at_s``, ``duration_s``).
    duration_s : float
        Length of the run [s].
    step_ns : int
        Its RK4 step [ns].
    wall_s : float
        Wall time it took [s].

    Returns
    -------
    dict
        :func:`node_report` plus the ``run`` block of :func:`simulated_report`.
    """
    until_s = min(report_at_s, duration_s)
    report = node_report(result.acceleration, result.accel_time_ns, until_s)
    report["run"] = {"case": result.case, "duration_s": float(duration_s), "report_time_s": until_s,
                     "real_time": False, "in_process": True, "step_s": step_ns * 1e-9,
                     "wall_s": wall_s, "simulator": dict(result.stats)}
    return report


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
