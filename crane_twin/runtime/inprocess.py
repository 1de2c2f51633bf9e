"""One case without ROS: ``simulate`` and the comfort node's evaluation, in this process.

:func:`simulated_report` gives the report ``crane-twin run`` writes (its
indices to the last bits): the ROS run's Imu samples are the in-process
run's (docs/ros.md: the simulator node uses :func:`simulate`'s pieces and
its decimators do not depend on the block size), and :func:`node_report`
feeds them to :class:`~crane_twin.comfort.ComfortEvaluator` in the blocks
the online comfort node uses (``crane_twin/nodes/comfort.py``: samples in
(previous boundary, boundary] on a 10 ms grid of stamps, the report at
min(13 s, duration)), so even the summation order is the node's.
:func:`simulated_case` adds the run's loads (each crane joint's peak loads
and DELs, the support forces' peaks). ``crane-twin simulate``, the study's
in-process worker and the design layer's convergence guard use these.
"""
from __future__ import annotations

import time

import numpy as np

from crane_twin.comfort import ComfortEvaluator
from crane_twin.constants import COMFORT_BLOCK_S, NS
from crane_twin.cycle import CYCLE_END_S, RUN_DURATION_S
from crane_twin.fatigue.joints import load_figures
from crane_twin.model.simulator import DT_NS, simulate

__all__ = ["NODE_BLOCK_S", "node_report", "result_report", "simulated_report", "simulated_case"]

#: The comfort node's evaluation block (config/nodes.yaml comfort.block_s) [s].
NODE_BLOCK_S = COMFORT_BLOCK_S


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
    locations = list(acceleration)
    evaluator = ComfortEvaluator(sample_rate_hz, standard, locations)
    stamps = np.asarray(time_ns, dtype=np.int64)
    report_ns = int(round(report_at_s * NS))
    chunk_ns = int(round(block_s * NS))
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
