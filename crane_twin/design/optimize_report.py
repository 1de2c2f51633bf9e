"""What ``crane-twin optimize`` leaves in its folder.

- ``best.yaml``: the best variant as a complete parameter file in
  ``config/crane.yaml``'s layout, the varied leaves' origins saying so;
  written, read back and checked equal (values to the bit) before it is
  kept, so ``crane-twin simulate CASE --config best.yaml`` runs exactly the
  variant whose row is reported.
- ``history.csv``: one line per trial (values, objective, the constraints'
  deciding values, feasibility, best so far).
- ``convergence.png``: the objective per trial and the best feasible so far.
- ``optimize.md`` (and ``optimize.json``): the problem, the best, its
  comfort table beside the base file's, and the half-step convergence check.

Every file is written to a temporary name and renamed into place.
"""
from __future__ import annotations

import csv
import io
import json
import shlex
from pathlib import Path

import numpy as np
import yaml

from crane_twin.design.optimize import best_so_far, parameter_file_text
from crane_twin.design.record import COMFORT_LOCATIONS, DEFAULT_STEP_NS
from crane_twin.design.store import StoreError, atomic_write_text
from crane_twin.design.variants import apply_assignments, check_path
from crane_twin.errors import ConfigError
from crane_twin.model.parameters import parameters_from_dict
from crane_twin.outputs import atomic_file
from crane_twin.report.plots import save_figure

__all__ = ["write_outputs", "best_parameter_tree", "history_rows", "comfort_rows", "OUTPUT_FILES"]

OUTPUT_FILES = ("best.yaml", "history.csv", "convergence.png", "optimize.md", "optimize.json")


def best_parameter_tree(params, record, note: str) -> dict:
    """The base tree with the best's values, each varied leaf's origin saying where it came from."""
    raw = apply_assignments(params.raw, record.values)
    for path, value in record.values.items():
        target = check_path(path)
        node = raw
        for part in target.leaf.split("."):
            node = node[part]
        node["origin"] = f"{note}: {path} = {value!r} (was: {node['origin']})"
    return raw


def reproduce_command(case: str, duration_s: float, best_yaml: Path) -> str:
    """The command that reproduces the best's row of ``case``: simulate with ``best_yaml`` for the
    trials' duration, into a folder beside the results folder (not inside it: it is the store's)."""
    out = best_yaml.parent
    return (f"crane-twin simulate {case} --config {shlex.quote(str(best_yaml))} --duration {duration_s!r} "
            f"--out {shlex.quote(str(out.with_name(f'{out.name}-best-{case}')))}")


def _write_best(path, params, result):
    best, problem = result.best, result.problem
    raw = best_parameter_tree(params, best, f"crane-twin optimize, trial {best.number}")
    header = [f"crane_twin parameter file written by crane-twin optimize: the best of {len(result.records)} trials",
              f"objective {problem.objective.direction} {problem.objective.name} over {', '.join(problem.cases)}"
              f" = {best.objective!r}" + ("" if best.feasible else " (NO trial met the constraints; least infeasible)"),
              *(f"constraint {c.name}: {best.constraints.get(c.name)!r}" for c in problem.constraints),
              f"base file: {params.source}",
              *(f"varied: {p} = {v!r} (base {result.baseline_values.get(p)!r})" for p, v in best.values.items()),
              f"run settings of the row: duration {problem.duration_s!r} s, RK4 step {DEFAULT_STEP_NS * 1e-9:g} s "
              f"(the default), indices at t = min(13 s, duration); reproduced by "
              + "; ".join(f"`{reproduce_command(case, problem.duration_s, Path(path).absolute())}`"
                          for case in problem.cases)
              + " (its report.json)"]
    text = parameter_file_text(raw, header)
    check = parameters_from_dict(yaml.safe_load(text), str(path))
    expected = parameters_from_dict(raw)
    if not _same_values(check.values, expected.values):  # a guard: the file must be the variant
        raise ConfigError(f"{path}: the written parameter file does not read back as the best variant")
    atomic_write_text(path, text)


def _same_values(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same_values(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    return a == b


def history_rows(result) -> list:
    """One dict per trial: the history.csv columns."""
    problem = result.problem
    running = best_so_far(result.records, problem.objective)
    rows = []
    for record, best in zip(result.records, running):
        row = {"trial": record.number, "status": record.status, **record.values, "objective": record.objective}
        for c in problem.constraints:
            row[c.name] = record.constraints.get(c.name)
        row.update(violation=record.violation if record.status == "ok" else None,
                   feasible=record.feasible, best_so_far=best, reason=record.reason,
                   keys=" ".join(str(r.get("key", "")) for r in record.rows))
        rows.append(row)
    return rows


def _csv(rows) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    columns = list(rows[0]) if rows else ["trial"]
    writer.writerow(columns)
    for row in rows:
        writer.writerow(["" if row.get(c) is None else (repr(row[c]) if isinstance(row[c], float) else
                                                         str(row[c]).lower() if isinstance(row[c], bool) else row[c])
                         for c in columns])
    return buffer.getvalue()


def _write_plot(path, result):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    problem = result.problem
    records = result.records
    running = best_so_far(records, problem.objective)
    fig, ax = plt.subplots(figsize=(7, 4))
    ok = [r for r in records if r.status == "ok"]
    feasible = [r for r in ok if r.feasible]
    infeasible = [r for r in ok if not r.feasible]
    ax.plot([r.number for r in feasible], [r.objective for r in feasible], "o", color="tab:blue",
            label="trial (feasible)")
    if infeasible:
        ax.plot([r.number for r in infeasible], [r.objective for r in infeasible], "x", color="tab:red",
                label="trial (violates a constraint)")
    steps = [(r.number, b) for r, b in zip(records, running) if b is not None]
    if steps:
        ax.step([n for n, _ in steps], [b for _, b in steps], where="post", color="k", label="best feasible so far")
    base = _aggregate(result.baseline_rows, problem.objective)
    if base is not None:
        ax.axhline(base, color="tab:gray", ls="--", lw=1, label="base file")
    ax.set_xlabel("trial")
    ax.set_ylabel(f"{problem.objective.name}")
    ax.set_title(f"crane-twin optimize: {problem.objective.direction} {problem.objective.name}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_file(path, StoreError) as tmp:
        save_figure(fig, tmp, dpi=110)
    plt.close(fig)


def _aggregate(rows, objective):
    try:
        return objective.value(rows) if all(r.get("status") == "ok" for r in rows) else None
    except (TypeError, ValueError):
        return None


def _indices(problem):
    names = ["sv_rms", "sv_vdv", "t15", "comfort_class"] + [f"pv_rms.{loc}" for loc in COMFORT_LOCATIONS]
    names += ["seat_travel_x", "seat_travel_y", "seat_travel_z", "friction_energy"]
    extra = [problem.objective.index] + [c.index for c in problem.constraints]
    return names + [n for n in dict.fromkeys(extra) if n not in names]


def comfort_rows(result) -> list:
    """Per index: (name, [(base value, best value) per case])."""
    best_rows = result.best.rows if result.best else [{} for _ in result.baseline_rows]
    return [(name, [(b.get(name), r.get(name)) for b, r in zip(result.baseline_rows, best_rows)])
            for name in _indices(result.problem)]


def _fmt(x):
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    return f"{x:.4g}"


def _change(a, b):
    if not isinstance(a, (int, float)) or not isinstance(b, (int, float)) or a == 0:
        return ""
    return f"{100 * (b - a) / abs(a):+.1f} %"


def markdown(result, params, settings, out=".") -> str:
    """optimize.md (``out``: the results folder, where best.yaml is)."""
    problem, best = result.problem, result.best
    lines = ["# crane-twin optimize", "",
             f"{problem.objective.direction.capitalize()} **{problem.objective.name}** "
             f"({problem.objective.aggregate} of {problem.objective.index} over {', '.join(problem.cases)})"
             + (f" subject to {', '.join(f'`{c.name}` in every case' for c in problem.constraints)}"
                if problem.constraints else "") + ".", ""]
    lines += ["| parameter | low | high | base file | best |", "|---|---|---|---|---|"]
    for b in problem.bounds:
        lines.append(f"| `{b.path}` | {b.low:g} | {b.high:g}{' (log)' if b.log else ''} | "
                     f"{_fmt(result.baseline_values.get(b.path))} | "
                     f"{_fmt(best.values.get(b.path)) if best else '-'} |")
    ok = sum(r.status == "ok" for r in result.records)
    feasible = sum(r.feasible for r in result.records)
    lines += ["", f"{len(result.records)} trials ({ok} evaluated, {feasible} feasible), seed {problem.seed}, "
              f"batches of {problem.batch}; {result.ran} runs now, {result.reused} from the results store. "
              f"Settings: {json.dumps(settings, sort_keys=True)}", ""]
    if best is None:
        lines += ["**No trial could be evaluated**; see history.csv for the reasons.", ""]
        return "\n".join(lines) + "\n"
    if not best.feasible:
        lines += ["**No trial met the constraints.** best.yaml is the least infeasible trial "
                  f"(trial {best.number}, violation {best.violation:.4g}).", ""]
    base_obj = _aggregate(result.baseline_rows, problem.objective)
    lines += [f"Best: trial {best.number}, {problem.objective.name} = {best.objective:.6g} "
              f"(base file {_fmt(base_obj)}{', ' + _change(base_obj, best.objective) if base_obj else ''}).", ""]
    header = "| index | " + " | ".join(f"{case}: base | best | change" for case in problem.cases) + " |"
    lines += ["## Comfort and engineering figures, base file beside the best", "", header,
              "|---|" + "---|---|---|" * len(problem.cases)]
    for name, pairs in comfort_rows(result):
        cells = " | ".join(f"{_fmt(a)} | {_fmt(b)} | {_change(a, b)}" for a, b in pairs)
        lines.append(f"| {name} | {cells} |")
    lines += ["", "## Convergence of the best (the runs repeated at half the RK4 step)", ""]
    for row in best.rows:
        flag = row.get("converged")
        if flag is None:
            lines.append(f"- {row.get('case')}: not checked ({row.get('reason') or 'no convergence fields'})")
        else:
            lines.append(f"- {row.get('case')}: {'converged' if flag else '**NOT converged**'}, largest change "
                         f"{100 * (row.get('convergence_max_change') or 0.0):.3g} % "
                         f"({row.get('convergence_index')}, tolerance 2 %)")
    best_yaml = Path(out).absolute() / "best.yaml"
    commands = ", ".join(f"`{reproduce_command(case, problem.duration_s, best_yaml)}`" for case in problem.cases)
    lines += ["", f"Files: best.yaml ({commands} reproduce these indices in report.json: the trials' duration, "
              f"the default RK4 step {DEFAULT_STEP_NS * 1e-9:g} s; best.yaml's header records both), "
              "history.csv, convergence.png, results.csv/json (the store of every run).", ""]
    return "\n".join(lines) + "\n"


def write_outputs(out, result, params, settings, plots=True) -> list:
    """Write the files of :data:`OUTPUT_FILES` into ``out``; returns the paths written."""
    out = Path(out)
    written = []
    if result.best is not None:
        _write_best(out / "best.yaml", params, result)
        written.append(out / "best.yaml")
    atomic_write_text(out / "history.csv", _csv(history_rows(result)))
    written.append(out / "history.csv")
    if plots:
        _write_plot(out / "convergence.png", result)
        written.append(out / "convergence.png")
    atomic_write_text(out / "optimize.md", markdown(result, params, settings, out))
    written.append(out / "optimize.md")
    summary = {"schema": "crane_twin.optimize/1", "settings": settings,
               "best": None if result.best is None else {
                   "trial": result.best.number, "values": result.best.values, "objective": result.best.objective,
                   "constraints": result.best.constraints, "feasible": result.best.feasible,
                   "converged": result.converged, "rows": result.best.rows},
               "baseline": {"values": result.baseline_values, "rows": result.baseline_rows},
               "history": history_rows(result)}
    atomic_write_text(out / "optimize.json", json.dumps(summary, indent=1, default=_json_default) + "\n")
    written.append(out / "optimize.json")
    return written


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"not JSON-able: {type(x).__name__}")
