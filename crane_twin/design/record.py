"""One (variant, case) simulated and evaluated: the flat result row of a study.

:func:`evaluate_variant` resolves the variant through the file's validation,
runs :func:`crane_twin.model.simulator.simulate` (the path of ``crane-twin
simulate``), evaluates comfort as the ROS comfort node does (ISO 2631-1 on the
1 kHz dynamic accelerations, samples up to t = 13 s or the end of a shorter
run, :func:`comfort_report`), and adds the figures a designer checks beside
comfort:

- ``seat_travel_x/y/z`` [m]: the largest deflection of a seat suspension
  spring from its rest (static equilibrium) length, over the four mounts, in
  the column frame's axes (x fore-aft, y lateral, z vertical), whole run;
- ``drive_max_<drive>`` [N·m | N]: the largest |drive torque / force|;
- ``friction_energy`` [J]: the energy the seven joints' friction dissipates,
  the integral of sum |friction · joint rate| over the run;
- per crane joint j (``psi_c1`` .. ``psi_c7``, :data:`LOAD_COLUMNS`): the
  peak joint force ``force_max_<j>`` [N] and moment ``moment_max_<j>``
  [N·m] (magnitudes), and the damage-equivalent ranges (rainflow, ASTM
  E1049-85, N_ref = 2e6, :mod:`crane_twin.fatigue`) of the force magnitude,
  ``del_m3_<j>``, ``del_m5_<j>`` [N], and of the bending moment |M_xy|,
  ``del_m3_bending_<j>``, ``del_m5_bending_<j>`` [N·m], over the whole run,
  from the 200 Hz loads stream (:mod:`crane_twin.model.loads`).

All three come from the 100 Hz joint stream that :func:`simulate` returns
(anti-aliased at 40 Hz); the simulator keeps no full-rate history. The seat's
travel (a ~1 Hz mode) and the drive efforts are not affected; the friction
energy of the short stick-slip shocks is (docs/design.md gives the measured
difference against the 10 kHz stream).

A row's ``key`` is a hash of what decides the result: the resolved parameter
values, the case, the duration and the integration step, so that rows of
equal content are computed once (:mod:`crane_twin.design.store`).
"""
from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, field

import numpy as np

from crane_twin.constants import LOCATIONS, STEP_NS
from crane_twin.cycle import CYCLE_END_S, DRIVE_NAMES, RUN_DURATION_S
from crane_twin.design.specs import parse_factor
from crane_twin.design.variants import apply_assignments, check_path, resolve_variant, variant_case
from crane_twin.errors import ConfigError, CraneTwinError
from crane_twin.fatigue.joints import LOAD_COLUMNS, load_figures

__all__ = ["VariantTask", "evaluate_variant", "task_key", "comfort_report", "engineering_figures",
           "load_figures", "INDEX_COLUMNS", "LOAD_COLUMNS", "TIMING_COLUMNS", "DEFAULT_STEP_NS"]

#: The simulator's RK4 step [ns] (crane_twin.model.simulator.DT_NS; not imported
#: here so that building tasks does not load the compiled kernel).
DEFAULT_STEP_NS = STEP_NS
COMFORT_LOCATIONS = LOCATIONS


def _index_columns():
    cols = ["sv_rms", "sv_vdv", "t15", "comfort_class"]
    cols += [f"pv_rms.{loc}" for loc in COMFORT_LOCATIONS] + [f"pv_vdv.{loc}" for loc in COMFORT_LOCATIONS]
    cols += ["seat_travel_x", "seat_travel_y", "seat_travel_z"]
    cols += [f"drive_max_{name}" for name in DRIVE_NAMES] + ["friction_energy"]
    return cols + list(LOAD_COLUMNS)




#: Result columns of an evaluated row, in order (numbers except comfort_class).
INDEX_COLUMNS = tuple(_index_columns())
#: Columns that measure the evaluation, not the variant.
TIMING_COLUMNS = ("wall_s", "cpu_s")


@dataclass(frozen=True)
class VariantTask:
    """One (variant, case) to evaluate; picklable for the executors.

    Attributes
    ----------
    base_raw : dict
        The base parameter tree (``CraneParameters.raw`` of ``--config``).
    assignments : dict
        ``{path: number | "x<factor>" | case value}`` (crane_twin.design.variants).
    case : str
        The case of ``--cases``; case axes in ``assignments`` replace its fields.
    duration_s : float
        Simulated time [s].
    step_ns : int
        RK4 step [ns].
    check_convergence : bool
        Repeat the run at half the step and record whether the indices moved.
    source : str
        The base parameter file (for messages).
    """

    base_raw: dict = field(repr=False)
    assignments: dict
    case: str
    duration_s: float = RUN_DURATION_S
    step_ns: int = DEFAULT_STEP_NS
    check_convergence: bool = False
    source: str = ""


def _canonical_values(tree):
    """The parameter tree's values only (units and origins do not change a result)."""
    if isinstance(tree, dict):
        if set(tree) == {"value", "unit", "origin"}:
            value = tree["value"]
            return value if isinstance(value, str) else np.asarray(value, dtype=float).tolist()
        return {k: _canonical_values(v) for k, v in sorted(tree.items())}
    return tree


def _key(raw, case_name, duration_s, step_ns):
    content = {"parameters": _canonical_values(raw), "case": case_name,
               "duration_s": float(duration_s), "step_ns": int(step_ns)}
    text = json.dumps(content, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _prepare(task):
    """(applied raw tree, resolved case, key) of a task; ConfigError for an unknown path or case value."""
    raw = apply_assignments(task.base_raw, task.assignments)
    case = variant_case(task.case, task.assignments)
    return raw, case, _key(raw, case.name, task.duration_s, task.step_ns)


def task_key(task: VariantTask) -> str:
    """The content hash of a task (20 hex digits)."""
    return _prepare(task)[2]


def varied_values(task: VariantTask, raw=None) -> dict:
    """``{column: value}`` of the task's assignments: the resolved number of a
    scalar target, the factor of a whole array scaled, a case axis's value."""
    raw = apply_assignments(task.base_raw, task.assignments) if raw is None else raw
    out = {}
    for path, value in task.assignments.items():
        target = check_path(path)
        if target.is_case or target.is_choice:
            out[target.path] = value
        elif target.scalar:
            node = raw
            for part in target.leaf.split("."):
                node = node[part]
            out[target.path] = float(np.asarray(node["value"], dtype=float)[target.index])
        else:
            out[f"{target.path} (x)"] = parse_factor(value)
    return out


def comfort_report(result, end_s: float = CYCLE_END_S) -> dict:
    """The comfort report (``report.json`` schema) of a :class:`SimulationResult`.

    The evaluation the comfort node of ``crane-twin run`` makes of the same
    samples (ISO 2631-1, the four locations, the 1 kHz dynamic accelerations
    stamped up to ``min(end_s, duration)``), as one batch
    (:func:`crane_twin.comfort.evaluate`): the node's 10 ms blocks
    (:func:`crane_twin.runtime.inprocess.node_report`) sum in another order
    and cost ~0.3 s of CPU per 4 s run here, a quarter of the simulation;
    the indices agree to round-off (within 2e-15 relative, docs/design.md).

    Parameters
    ----------
    result : SimulationResult
    end_s : float
        Report instant [s] (the paper's t = 13 s).
    """
    from crane_twin.comfort import evaluate

    keep = result.accel_time_ns <= int(round(min(end_s, result.duration_s) * 1e9))
    signals = {loc: result.acceleration[loc][keep] for loc in COMFORT_LOCATIONS}
    return evaluate(signals, result.accel_rate_hz, "iso2631-1")


def _seat_deflections(params, case, q):
    """Spring deflections (n, 4 mounts, 3) [m] of the seat supports, column-frame axes."""
    from crane_twin import kernels as K
    from crane_twin.model.arrays import build_arrays

    arrays = build_arrays(params, case)
    seat_pts, column_pts = arrays.ssup[:, 0:3], arrays.ssup[:, 3:6]
    Rf, pf = np.empty((9, 3, 3)), np.empty((9, 3))
    out = np.empty((q.shape[0], 4, 3))
    for k in range(q.shape[0]):
        K.frames(np.ascontiguousarray(q[k]), arrays.lengths, Rf, pf)
        P = pf[8] + seat_pts @ Rf[8].T       # mount points on the seat, world
        Pc = pf[1] + column_pts @ Rf[1].T    # their partners on the column, world
        out[k] = (P - Pc) @ Rf[1]            # in column axes
    return out


def engineering_figures(result, params, case, rest_q=None) -> dict:
    """Seat travel, drive efforts and friction energy of a run (module docstring).

    Parameters
    ----------
    result : SimulationResult
    params : CraneParameters
    case : LoadCase
    rest_q : (19,), optional
        The rest state the travel is measured from; default the first joint
        sample (10 ms, before any drive moves: the run starts at static
        equilibrium and the cycle's first motion starts at 0.5 s).
    """
    if rest_q is None:
        rest_q = result.q[0]
    deflection = _seat_deflections(params, case, result.q)
    rest = _seat_deflections(params, case, np.asarray(rest_q, float)[None])[0]
    travel = np.abs(deflection - rest[None]).max(axis=(0, 1))
    out = {f"seat_travel_{ax}": float(travel[i]) for i, ax in enumerate("xyz")}
    peak = np.abs(result.drive_effort).max(axis=0)
    out.update({f"drive_max_{name}": float(peak[i]) for i, name in enumerate(DRIVE_NAMES)})
    power = np.abs(result.friction * result.qd[:, 6:13]).sum(axis=1)
    out["friction_energy"] = float(power.sum() / result.joint_rate_hz)
    return out


def _simulate(params, case, task):
    from crane_twin.model.simulator import simulate

    return simulate(params, case, duration_s=task.duration_s, step_ns=task.step_ns, support_forces=False)


def _number(x):
    """A JSON-able float; None for an undefined (None or non-finite) index."""
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _convergence(params, case, task, report):
    from crane_twin.design.convergence import check_convergence

    check = check_convergence(params, case, task.duration_s, baseline=report, step_ns=task.step_ns)
    return {"converged": bool(check.converged), "convergence_max_change": float(check.max_change),
            "convergence_index": check.index, "convergence_half_step_s": float(check.half_step_s)}


def evaluate_variant(task: VariantTask) -> dict:
    """Evaluate one (variant, case): a flat result row; never raises for a bad variant.

    Returns
    -------
    dict
        ``key``, ``base_case``, ``case``, the varied values by column,
        ``status`` ("ok" | "invalid" | "failed"), ``reason`` ("" when ok),
        the :data:`INDEX_COLUMNS` (None unless ok), ``converged`` (None unless
        asked; then also ``convergence_max_change``, ``convergence_index``),
        ``duration_s``, ``step_ns`` and the :data:`TIMING_COLUMNS` ``wall_s``,
        ``cpu_s`` (this evaluation's wall and CPU time [s], the only fields
        that differ between two evaluations of one task).

    Raises
    ------
    ConfigError
        An unknown path or case value (bad input of the whole study, not of
        this variant).
    """
    start, cpu0 = time.perf_counter(), time.process_time()
    raw, case, key = _prepare(task)
    row = {"key": key, "base_case": str(task.case), "case": case.name, **varied_values(task, raw),
           "status": "ok", "reason": "", **dict.fromkeys(INDEX_COLUMNS), "converged": None,
           "duration_s": float(task.duration_s), "step_ns": int(task.step_ns)}
    try:
        params = resolve_variant(raw, {}, source=f"variant of {task.source or 'the base file'}")
    except ConfigError as error:
        row.update(status="invalid", reason=str(error), wall_s=time.perf_counter() - start,
                   cpu_s=time.process_time() - cpu0)
        return row
    try:
        result = _simulate(params, case, task)
        report = comfort_report(result)
        figures = {**engineering_figures(result, params, case), **load_figures(result)}
        if task.check_convergence:
            row.update(_convergence(params, case, task, report))
    except CraneTwinError as error:  # diverged, or a record the evaluator refuses
        row.update(status="failed", reason=f"{type(error).__name__}: {error}", wall_s=time.perf_counter() - start,
                   cpu_s=time.process_time() - cpu0)
        return row
    row.update(sv_rms=_number(report["sv_rms"]), sv_vdv=_number(report["sv_vdv"]), t15=_number(report["t15"]),
               comfort_class=report["comfort_class"])
    for loc in COMFORT_LOCATIONS:
        row[f"pv_rms.{loc}"] = _number(report["locations"][loc]["pv_rms"])
        row[f"pv_vdv.{loc}"] = _number(report["locations"][loc]["pv_vdv"])
    row.update(figures)
    row.update(wall_s=time.perf_counter() - start, cpu_s=time.process_time() - cpu0)
    return row
