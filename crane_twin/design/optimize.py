"""Optimise a design: the best variant within bounds, under constraints.

``crane-twin optimize`` searches a box of parameter values (``--vary
PATH=LOW:HIGH``) for the variant that minimises one result-row index
aggregated over the load cases (``--objective sv_rms:mean``), subject to
limits on other indices that must hold in every case (``--constraint
seat_travel_z<=0.05``).

Why Optuna's TPE sampler: a simulated variant-case costs seconds, so the
search must be sample-efficient at budgets of tens; TPE handles bounded and
log-scaled boxes, is seeded, proposes several trials at once
(``constant_liar``) and treats constraints as constraints
(``Trial.set_constraint``, Optuna 5's replacement of ``constraints_func``:
an infeasible trial is ranked by its violation, never traded against the
objective). CMA-ES (``cmaes``) has no constraint handling and needs
populations of tens per generation; Optuna's GP sampler needs torch. On the
one-parameter seat problem of test/test_design_optimize.py a budget of 20
lands within 1 % of a 41-point grid, and within a tenth of the grid's
feasible spread; where the optimum lies on a constraint TPE approaches it
slowly (docs/design.md, "What to expect of it").

Determinism: trials are asked and told in batches of a fixed size
(``batch``), in trial order, whatever the number of workers, so a seed
gives the same sequence on one core or a cluster. Resuming replays that
sequence: the results store answers every evaluation it holds (keyed by
the content hash of the resolved parameters and case), so a restarted
optimisation re-asks the same trials, pays nothing for finished ones and
continues where it stopped.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from crane_twin.design.record import INDEX_COLUMNS, VariantTask, task_key, varied_values
from crane_twin.design.variants import parse_vary, resolve_variant
from crane_twin.errors import ConfigError

__all__ = ["Bound", "Objective", "Constraint", "Problem", "TrialRecord", "OptimizeResult", "StoreEvaluator",
           "parse_bound", "parse_objective", "parse_constraint", "run_trials", "optimize", "best_record",
           "best_so_far", "base_values", "parameter_file_text", "INDICES", "AGGREGATES", "DEFAULT_BATCH"]

# How many trials are asked before any is told: fixed, so results never depend on --jobs.
DEFAULT_BATCH = 4
AGGREGATES = ("mean", "max", "min")
DIRECTIONS = ("minimize", "maximize")
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


@dataclass(frozen=True)
class Bound:
    """One varied parameter: the leaf at ``path`` searched in [low, high].

    Attributes
    ----------
    path : str
        Dotted path of a numeric leaf of the parameter file, one element as
        ``seat.support_damping[2]``.
    low, high : float
        Bounds, in the leaf's unit.
    log : bool
        Search uniformly in log(value) (both bounds > 0).
    """

    path: str
    low: float
    high: float
    log: bool = False

    def suggest(self, trial) -> float:
        """The trial's value of this parameter (Optuna ``suggest_float``)."""
        return trial.suggest_float(self.path, self.low, self.high, log=self.log)

    def contains(self, value) -> bool:
        return isinstance(value, (int, float)) and self.low <= value <= self.high


def parse_bound(text: str, base_raw: dict) -> Bound:
    """``PATH=LOW:HIGH`` (``:log`` to search in log) as a :class:`Bound`.

    PATH and the range are parsed as ``crane-twin sweep``'s ``--vary``
    (:func:`crane_twin.design.variants.parse_vary`); factors of the base
    file's value (``x0.5:x2``) become the values they give. Both ends must
    give valid parameters.

    Parameters
    ----------
    text : str
        The ``--vary`` argument.
    base_raw : dict
        The base parameter tree (``CraneParameters.raw``).

    Raises
    ------
    ConfigError
        An unknown path (the nearest valid ones listed), a case axis, a
        whole array, a SPEC that is not a range without a count, LOW >= HIGH,
        or an end that fails the parameter file's validation.
    """
    form = "PATH=LOW:HIGH or PATH=LOW:HIGH:log, e.g. seat.support_damping[2]=40:400"
    axis = parse_vary(text)
    if axis.target.is_case:
        raise ConfigError(f"--vary {text!r}: {axis.path} is a case axis, not a number to optimise; "
                          f"choose the cases with --cases (or compare them with crane-twin sweep)")
    if axis.target.is_choice:
        raise ConfigError(f"--vary {text!r}: {axis.path} is a choice ({', '.join(axis.choices)}), not a number to "
                          f"optimise; compare the choices with crane-twin sweep, or set one in --config")
    spec = axis.spec
    if not spec.is_range or spec.count is not None:
        raise ConfigError(f"--vary {text!r}: optimize searches a continuous range; expected {form} "
                          f"(lists and counts are crane-twin sweep's)")
    if not axis.target.scalar:
        raise ConfigError(f"--vary {text!r}: {axis.path} is an array; optimise one element of it, "
                          f"e.g. {axis.path}[0]")
    low, high = spec.low, spec.high
    if spec.factor:  # the file's value times each factor
        values = [varied_values(VariantTask(base_raw, {axis.path: f"x{f!r}"}, "D1-F2-d20-F"))[axis.path]
                  for f in (low, high)]
        low, high = min(values), max(values)
    if not low < high:
        raise ConfigError(f"--vary {text!r}: LOW must be below HIGH, got {low:g} and {high:g}")
    for end in (low, high):
        try:
            resolve_variant(base_raw, {axis.path: end})
        except ConfigError as error:
            raise ConfigError(f"--vary {text!r}: {axis.path} = {end:g} gives invalid parameters: {error}") from None
    return Bound(axis.path, float(low), float(high), spec.log)


#: The result-row indices an objective or a constraint may name.
INDICES = tuple(c for c in INDEX_COLUMNS if c != "comfort_class")


def _check_name(name, allowed, option, text):
    if name not in allowed:
        raise ConfigError(f"{option} {text!r}: unknown index {name!r}; allowed: {', '.join(allowed)}")


@dataclass(frozen=True)
class Objective:
    """The index to optimise, aggregated over the cases.

    Attributes
    ----------
    index : str
        A result-row column (``sv_rms``, ``t15``, ``pv_rms_seat``, ...).
    aggregate : str
        ``mean``, ``max`` or ``min`` over the cases.
    direction : str
        ``minimize`` or ``maximize``.
    """

    index: str
    aggregate: str = "mean"
    direction: str = "minimize"

    @property
    def name(self) -> str:
        return f"{self.index}:{self.aggregate}"

    def value(self, rows) -> float:
        """The aggregate of ``index`` over ``rows`` (one per case)."""
        values = np.array([float(row[self.index]) for row in rows])
        return float(getattr(np, self.aggregate)(values))

    def better(self, a, b) -> bool:
        """Whether objective value ``a`` is better than ``b``."""
        return a < b if self.direction == "minimize" else a > b


def parse_objective(text: str, direction: str = "minimize", allowed=INDICES) -> Objective:
    """``INDEX`` or ``INDEX:mean|max|min`` (default mean) as an :class:`Objective`.

    Raises
    ------
    ConfigError
        An unknown index (the message lists ``allowed``), aggregate or direction.
    """
    index, _, aggregate = str(text).strip().partition(":")
    aggregate = aggregate.strip() or "mean"
    _check_name(index.strip(), allowed, "--objective", text)
    if aggregate not in AGGREGATES:
        raise ConfigError(f"--objective {text!r}: unknown aggregate {aggregate!r}; allowed: {', '.join(AGGREGATES)}")
    if direction not in DIRECTIONS:
        raise ConfigError(f"--direction {direction!r}: allowed: {', '.join(DIRECTIONS)}")
    return Objective(index.strip(), aggregate, direction)


@dataclass(frozen=True)
class Constraint:
    """A limit an index must meet in every case: ``index <= limit`` or ``>=``.

    The case that comes closest to (or furthest past) the limit decides:
    the maximum over the cases for ``<=``, the minimum for ``>=``.
    """

    index: str
    op: str
    limit: float

    @property
    def name(self) -> str:
        return f"{self.index}{self.op}{self.limit:g}"

    def worst(self, rows) -> float:
        """The deciding value of ``index`` over ``rows``."""
        values = [float(row[self.index]) for row in rows]
        return max(values) if self.op == "<=" else min(values)

    def violation(self, worst) -> float:
        """Optuna's constraint value: <= 0 where met, else how far past the limit."""
        return worst - self.limit if self.op == "<=" else self.limit - worst


def parse_constraint(text: str, allowed=INDICES) -> Constraint:
    """``INDEX<=LIMIT`` or ``INDEX>=LIMIT`` as a :class:`Constraint`.

    Raises
    ------
    ConfigError
        Not of that form, or an unknown index (the message lists ``allowed``).
    """
    match = re.fullmatch(rf"\s*([A-Za-z_][\w.]*)\s*(<=|>=)\s*({_NUMBER})\s*", str(text))
    if not match:
        raise ConfigError(f"--constraint {text!r}: expected INDEX<=LIMIT or INDEX>=LIMIT, e.g. seat_travel_z<=0.05")
    index, op, limit = match.group(1), match.group(2), float(match.group(3))
    _check_name(index, allowed, "--constraint", text)
    return Constraint(index, op, limit)


@dataclass(frozen=True)
class Problem:
    """Everything that defines an optimisation (and so its results).

    Attributes
    ----------
    bounds : tuple of Bound
    objective : Objective
    constraints : tuple of Constraint
    cases : tuple of str
    budget : int
        Trials (each trial is one variant evaluated over every case).
    seed : int
    batch : int
        Trials asked before any is told.
    duration_s : float or None
        Simulated time per run [s]; None = the record's default.
    """

    bounds: tuple
    objective: Objective
    constraints: tuple = ()
    cases: tuple = ()
    budget: int = 20
    seed: int = 0
    batch: int = DEFAULT_BATCH
    duration_s: float | None = None

    def __post_init__(self):
        if isinstance(self.budget, bool) or not isinstance(self.budget, (int, np.integer)) or self.budget < 1:
            raise ConfigError(f"--budget must be an integer >= 1 (trials), got {self.budget!r}")
        if not isinstance(self.batch, (int, np.integer)) or self.batch < 1:
            raise ConfigError(f"--batch must be an integer >= 1 (trials asked at once), got {self.batch!r}")
        if not self.bounds:
            raise ConfigError("give at least one --vary PATH=LOW:HIGH")
        paths = [b.path for b in self.bounds]
        if len(set(paths)) != len(paths):
            twice = sorted({p for p in paths if paths.count(p) > 1})
            raise ConfigError(f"--vary: a parameter is given twice: {', '.join(twice)}")
        if not self.cases:
            raise ConfigError("give at least one case (--cases)")


@dataclass
class TrialRecord:
    """One trial's outcome.

    Attributes
    ----------
    number : int
        Trial number, from 0.
    values : dict
        ``{path: value}`` of the varied parameters.
    rows : list of dict
        The result row of each case, in the problem's case order.
    status : str
        ``ok``, or ``invalid`` / ``failed`` if any case was (``reason`` says why).
    objective : float or None
    constraints : dict
        ``{constraint name: deciding value}``.
    violation : float
        Sum of the positive constraint violations (0 = feasible).
    """

    number: int
    values: dict
    rows: list = field(default_factory=list)
    status: str = "ok"
    reason: str = ""
    objective: float | None = None
    constraints: dict = field(default_factory=dict)
    violation: float = 0.0

    @property
    def feasible(self) -> bool:
        return self.status == "ok" and self.violation <= 0.0


def _sampler(problem):
    import optuna

    # Random start-up trials: Optuna's 10, but at most half the budget so a
    # small budget still gets model-guided trials.
    startup = max(1, min(10, problem.budget // 2))
    return optuna.samplers.TPESampler(seed=problem.seed, n_startup_trials=startup, constant_liar=True)


def _score(record, objective, constraints, rows):
    """Fill ``record``'s status, objective and constraints from its rows."""
    record.rows = rows
    bad = next((row for row in rows if row.get("status", "ok") != "ok"), None)
    if bad is not None:
        record.status = bad.get("status") or "failed"
        record.reason = f"{bad.get('case', '?')}: {bad.get('reason', '')}"
        return
    try:
        record.objective = objective.value(rows)
        record.constraints = {c.name: c.worst(rows) for c in constraints}
    except (TypeError, ValueError) as error:  # an index the record left empty (e.g. no T15)
        record.status, record.reason = "failed", f"index missing in a row: {error}"
        record.objective, record.constraints = None, {}
        return
    if not math.isfinite(record.objective):
        record.status, record.reason = "failed", f"{objective.name} is {record.objective}"
        return
    record.violation = sum(max(0.0, c.violation(record.constraints[c.name])) for c in constraints)


def run_trials(problem, evaluate, baseline=None, on_batch=None):
    """Ask, evaluate and tell ``problem.budget`` trials in fixed batches.

    Parameters
    ----------
    problem : Problem
    evaluate : callable
        ``evaluate(list of (assignments dict, case)) -> list of result rows``
        in the same order (from the store where it has them).
    baseline : dict, optional
        ``{path: value}`` of the base parameter file; if every value lies in
        its bounds it is trial 0, so the best is never worse than the base.
    on_batch : callable(list of TrialRecord), optional
        Called after each batch is told (progress display).

    Returns
    -------
    list of TrialRecord
        In trial order.
    """
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction=problem.objective.direction, sampler=_sampler(problem))
    if baseline and all(b.contains(baseline.get(b.path)) for b in problem.bounds):
        study.enqueue_trial({b.path: float(baseline[b.path]) for b in problem.bounds})
    records = []
    while len(records) < problem.budget:
        trials = [study.ask() for _ in range(min(problem.batch, problem.budget - len(records)))]
        batch = [TrialRecord(t.number, {b.path: b.suggest(t) for b in problem.bounds}) for t in trials]
        tasks = [(record.values, case) for record in batch for case in problem.cases]
        rows = evaluate(tasks)
        n = len(problem.cases)
        for k, (trial, record) in enumerate(zip(trials, batch)):
            _score(record, problem.objective, problem.constraints, rows[k * n:(k + 1) * n])
            if record.status != "ok":
                study.tell(trial, state=TrialState.FAIL)
                continue
            for c in problem.constraints:
                trial.set_constraint(c.name, c.violation(record.constraints[c.name]))
            study.tell(trial, record.objective)
        records.extend(batch)
        if on_batch is not None:
            on_batch(records)
    return records


def best_so_far(records, objective):
    """Per trial, the best feasible objective up to and including it (None before the first)."""
    best, out = None, []
    for record in records:
        if record.feasible and (best is None or objective.better(record.objective, best)):
            best = record.objective
        out.append(best)
    return out


def best_record(records, objective):
    """The best feasible trial; if none is feasible, the least infeasible one (or None)."""
    feasible = [r for r in records if r.feasible]
    if feasible:
        sign = 1.0 if objective.direction == "minimize" else -1.0
        return min(feasible, key=lambda r: (sign * r.objective, r.number))
    scored = [r for r in records if r.status == "ok"]
    return min(scored, key=lambda r: (r.violation, r.number)) if scored else None


def _is_leaf(node) -> bool:
    return isinstance(node, dict) and set(node) == {"value", "unit", "origin"}


def parameter_file_text(raw: dict, header=()) -> str:
    """A parameter tree as YAML in ``config/crane.yaml``'s layout.

    One ``key: {value: ..., unit: ..., origin: ...}`` line per leaf, sections
    indented by two spaces; floats are written as their shortest exact
    ``repr``, so loading the text gives back exactly the same values.

    Parameters
    ----------
    raw : dict
        The parameter tree (plain Python lists and floats).
    header : sequence of str
        Comment lines put at the top (without the ``#``).
    """
    import yaml

    lines = [f"# {line}".rstrip() for line in header]

    def emit(node, indent):
        for key, value in node.items():
            pad = "  " * indent
            if _is_leaf(value):
                leaf = {k: value[k] for k in ("value", "unit", "origin")}
                text = yaml.safe_dump(leaf, default_flow_style=True, width=10 ** 9, sort_keys=False).strip()
                lines.append(f"{pad}{key}: {text}")
            else:
                if indent == 0 and len(lines) > len(header):
                    lines.append("")
                lines.append(f"{pad}{key}:")
                emit(value, indent + 1)

    emit(raw, 0)
    return "\n".join(lines) + "\n"


class StoreEvaluator:
    """Evaluates (assignments, case) pairs through the results store and an executor.

    Pairs whose row the store holds cost nothing; the others run through
    :func:`crane_twin.design.sweep.run_sweep` (so through the same executors
    and the same record as ``crane-twin sweep``) and are stored as they finish.

    Parameters
    ----------
    params : CraneParameters
        The base parameters (``--config``).
    store : ResultStore
    executor : Executor or None
        None: in this process.
    duration_s : float
        Simulated time per run [s].
    on_row : callable(row), optional
        Called after each row is stored.
    """

    def __init__(self, params, store, executor=None, duration_s=None, on_row=None):
        from crane_twin.cycle import RUN_DURATION_S

        self.params, self.store, self.executor, self.on_row = params, store, executor, on_row
        self.duration_s = RUN_DURATION_S if duration_s is None else float(duration_s)
        self.ran = 0
        self.reused = 0  # rows the store held before this evaluator (an earlier command's)
        self._earlier = set(store.rows)

    def task(self, assignments, case, check_convergence=False):
        return VariantTask(self.params.raw, dict(assignments), case, self.duration_s,
                           check_convergence=check_convergence, source=self.params.source)

    def __call__(self, pairs, check_convergence=False):
        """The result rows of ``pairs`` = [(assignments, case), ...], in order."""
        from crane_twin.design.sweep import SweepPlan, run_sweep

        tasks = [self.task(a, c, check_convergence) for a, c in pairs]
        keys = [task_key(t) for t in tasks]
        unique = dict(zip(keys, tasks))
        plan = SweepPlan([], [], [], tasks=list(unique.values()), keys=list(unique),
                         settings={"check_convergence": check_convergence})
        before = {k: self.store.get(k) for k in plan.keys} if check_convergence else {}
        earlier = {k for k in plan.keys if k in self._earlier and self.store.is_done(k, check_convergence)}
        counts = run_sweep(plan, self.store, self.executor, self.on_row)
        self.ran += counts.ran
        self.reused += len(earlier)  # not a repeat of a run made by this command (a trial drawn twice)
        self._earlier -= earlier
        for key, old in before.items():
            new = self.store.get(key)
            if old is not None and old.get("status") == "ok" and new.get("status") != "ok":
                # The half-step repeat failed (diverged): keep the row's result, marked
                # unconverged, so that a resumed optimisation replays the same trials.
                self.store.add({**old, "converged": False, "convergence_index": new.get("reason", "")})
        return [self.store.get(k) for k in keys]


@dataclass
class OptimizeResult:
    """What :func:`optimize` found.

    Attributes
    ----------
    problem : Problem
    records : list of TrialRecord
    best : TrialRecord or None
        The best feasible trial (the least infeasible if none is).
    baseline_rows : list of dict
        The base parameter file's row per case.
    baseline_values : dict
        ``{path: value}`` of the base file.
    ran, reused : int
        Runs done now, and rows found in the store from before the command (a variant drawn
        twice by this command is neither).
    """

    problem: Problem
    records: list
    best: TrialRecord | None
    baseline_rows: list
    baseline_values: dict
    ran: int = 0
    reused: int = 0

    @property
    def converged(self) -> bool | None:
        """Whether every case of the best passed the half-step check (None: not checked)."""
        if self.best is None:
            return None
        flags = [row.get("converged") for row in self.best.rows]
        return None if any(f is None for f in flags) else all(flags)


def base_values(params, bounds) -> dict:
    """``{path: value}`` of the varied parameters in the base file."""
    return {b.path: varied_values(VariantTask(params.raw, {b.path: "x1"}, "D1-F2-d20-F"))[b.path] for b in bounds}


def optimize(problem, evaluate, params, on_batch=None, on_check=None) -> OptimizeResult:
    """Run the optimisation, then check the best for step convergence.

    Parameters
    ----------
    problem : Problem
    evaluate : StoreEvaluator
        Or any callable ``(pairs, check_convergence=False) -> rows``.
    params : CraneParameters
        The base parameters.
    on_batch : callable(list of TrialRecord), optional
    on_check : callable(TrialRecord), optional
        Called with the best before its convergence check runs.
    """
    baseline = base_values(params, problem.bounds)
    baseline_rows = evaluate([({}, case) for case in problem.cases])
    records = run_trials(problem, evaluate, baseline, on_batch)
    best = best_record(records, problem.objective)
    if best is not None:
        if on_check is not None:
            on_check(best)
        # The half-step repeat of the best's runs: their rows gain "converged".
        best.rows = evaluate([(best.values, case) for case in problem.cases], check_convergence=True)
    return OptimizeResult(problem, records, best, baseline_rows, baseline,
                          getattr(evaluate, "ran", 0), getattr(evaluate, "reused", 0))
