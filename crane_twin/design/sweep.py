"""A sweep: the plan (variants x cases, each with its key) and its run through an executor.

:func:`plan_sweep` checks every input before anything runs or is written
(axes, design, cases, duration; a variant that fails the parameter
validation is not an input error, it becomes an "invalid" row).
:func:`run_sweep` evaluates the plan's missing keys through a
:class:`crane_twin.runtime.executor.Executor` and adds each row to the
:class:`~crane_twin.design.store.ResultStore` as it finishes. A row depends
on its task only, so the results are the same for any executor and any
number of workers (the store's order, completion order, is the only
difference; reports sort by the plan).
"""
from __future__ import annotations

import fnmatch
import time
from dataclasses import dataclass, field

from crane_twin.cases import CASE_NAMES, parse_case
from crane_twin.cycle import RUN_DURATION_S
from crane_twin.design.designs import check_option, design_points
from crane_twin.design.record import DEFAULT_STEP_NS, VariantTask, evaluate_variant, task_key
from crane_twin.errors import UnknownCaseError

__all__ = ["SweepPlan", "parse_cases", "plan_sweep", "run_sweep", "RunCounts", "sweep_executor", "WORKER_MODULES"]

#: Imported once by the forkserver that forks the local workers: a worker
#: then starts with them loaded (1.9 s of CPU per worker here, imports of
#: numpy, scipy and the model, its compiled core included).
WORKER_MODULES = ["crane_twin.design.record", "crane_twin.model.simulator", "crane_twin.comfort"]


def parse_cases(text: str) -> list:
    """Case names of ``--cases``: comma-separated names, ``all``, or shell patterns (``D1-F?-d20-*``).

    Raises
    ------
    UnknownCaseError
        A name or pattern that matches no case; the message lists the cases.
    """
    out = []
    for item in str(text).split(","):
        item = item.strip()
        if not item:
            continue
        if item.lower() == "all":
            names = list(CASE_NAMES)
        elif any(ch in item for ch in "*?["):
            names = [n for n in CASE_NAMES if fnmatch.fnmatchcase(n.lower(), item.lower())]
            if not names:
                raise UnknownCaseError(f"--cases pattern {item!r} matches no case; cases (Dx-Fy-dz-L): "
                                       f"{', '.join(CASE_NAMES)}")
        else:
            names = [parse_case(item).name]
        out += [n for n in names if n not in out]
    if not out:
        raise UnknownCaseError(f"--cases is empty; give names, 'all' or patterns of: {', '.join(CASE_NAMES)}")
    return out


@dataclass
class SweepPlan:
    """What a sweep runs.

    Attributes
    ----------
    axes : list of VaryAxis
    variants : list of dict
        ``{path: value}`` per design point.
    cases : list of str
    tasks : list of VariantTask
        Variants x cases, variant-major, duplicates (same key) left out.
    keys : list of str
        ``keys[i]`` is the content hash of ``tasks[i]``.
    settings : dict
        The options, for the report.
    """

    axes: list
    variants: list
    cases: list
    tasks: list = field(default_factory=list)
    keys: list = field(default_factory=list)
    duplicates: int = 0
    settings: dict = field(default_factory=dict)


def plan_sweep(params, axes, cases, *, design="grid", samples=None, seed=0, duration_s=RUN_DURATION_S,
               step_ns=DEFAULT_STEP_NS, check_convergence=False) -> SweepPlan:
    """Build and check the plan of a sweep.

    Parameters
    ----------
    params : CraneParameters
        The base parameters (``--config``).
    axes : list of VaryAxis
    cases : list of str
        Case names (:func:`parse_cases`).
    design, samples, seed
        :func:`crane_twin.design.designs.design_points`.
    duration_s : float
        Simulated time per run [s].
    step_ns : int
        RK4 step [ns].
    check_convergence : bool
        Each run also at half the step.

    Raises
    ------
    ConfigError
        Any input out of its allowed values.
    """
    duration_s = check_option("duration", duration_s)
    variants = design_points(axes, design, samples, seed)
    plan = SweepPlan(list(axes), variants, list(cases))
    seen = set()
    for assignments in variants:
        for case in cases:
            task = VariantTask(params.raw, assignments, case, duration_s, step_ns, check_convergence, params.source)
            key = task_key(task)
            if key in seen:
                plan.duplicates += 1
                continue
            seen.add(key)
            plan.tasks.append(task)
            plan.keys.append(key)
    plan.settings = {"design": design, "samples": samples, "seed": seed if design == "lhs" else None,
                     "duration_s": duration_s, "step_ns": step_ns, "check_convergence": check_convergence,
                     "cases": list(cases), "vary": [f"{a.path}={a.spec.text if a.spec else ','.join(map(str, a.choices))}"
                                                    for a in axes],
                     "parameter_file": params.source}
    return plan


def sweep_executor(jobs, dask_address=None):
    """The executor of a sweep: :func:`crane_twin.runtime.executor.make_executor` with
    :data:`WORKER_MODULES` preloaded in the local workers' forkserver.

    The preload applies if this process has not started a forkserver yet
    (otherwise the workers import the modules themselves: the same results).
    """
    import multiprocessing

    from crane_twin.runtime.executor import make_executor

    if not dask_address:
        multiprocessing.get_context("forkserver").set_forkserver_preload(WORKER_MODULES)
    return make_executor(jobs, dask_address)


@dataclass
class RunCounts:
    """What :func:`run_sweep` did: rows found done, run now, and of those ok / invalid / failed."""

    total: int
    already: int
    ran: int = 0
    ok: int = 0
    invalid: int = 0
    failed: int = 0
    wall_s: float = 0.0


def _failed_row(task, key, error):
    """The row of a task whose worker raised (a bug or a dead worker): run again on resume."""
    return {"key": key, "base_case": task.case, "status": "failed", "retry": True,
            "reason": f"{type(error).__name__}: {error}"}


def run_sweep(plan: SweepPlan, store, executor, on_row=None) -> RunCounts:
    """Run the plan's missing keys, adding each row to ``store`` as it finishes.

    Parameters
    ----------
    plan : SweepPlan
    store : ResultStore
    executor : Executor or None
        ``None`` evaluates in this process (one at a time).
    on_row : callable(row), optional
        Called after each row is stored (progress display).
    """
    start = time.perf_counter()
    store.plan(plan.keys)  # results.csv in the plan's order, not the order the runs finish in
    need = plan.settings.get("check_convergence", False)
    todo_keys = set(store.missing(plan.keys, need))
    todo = [(t, k) for t, k in zip(plan.tasks, plan.keys) if k in todo_keys]
    counts = RunCounts(total=len(plan.tasks), already=len(plan.tasks) - len(todo))
    key_of = {id(t): k for t, k in todo}

    def finish(task, row):
        store.add(row)
        counts.ran += 1
        status = row.get("status")
        counts.ok += status == "ok"
        counts.invalid += status == "invalid"
        counts.failed += status == "failed"
        if on_row is not None:
            on_row(row)

    if executor is None:
        for task, _key in todo:
            finish(task, evaluate_variant(task))
    else:
        for task, row, error in executor.run(evaluate_variant, [t for t, _ in todo]):
            finish(task, row if error is None else _failed_row(task, key_of.get(id(task)) or task_key(task), error))
    counts.wall_s = time.perf_counter() - start
    return counts
