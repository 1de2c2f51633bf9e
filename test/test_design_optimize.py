"""crane-twin optimize: against a grid, best.yaml through simulate, constraints, resume, bad input.

One optimisation (seat damping in z over 0-3000 N*s/m, one case, 2.5 s runs:
the cycle's lift starts at 2 s) and one 41-point grid of the same range are
run once for the module. The seat-travel limit cuts the low-damping end off
the range, so the best lies on the constraint, inside the range: the
optimiser must find where the limit binds, not just an end.
"""
import json
import re
import shlex
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from crane_twin.cli import main

CASE = "D1-F2-d20-F"
DURATION = 2.5
LOW, HIGH = 0.0, 3000.0
LIMIT = 0.0008  # seat_travel_z [m]: met above ~330 N*s/m at 2.5 s
PATH = "seat.support_damping[2]"


def _argv(out, *extra, budget="20", jobs="2"):
    return ["optimize", "--vary", f"{PATH}={LOW:g}:{HIGH:g}", "--objective", "sv_rms:mean",
            "--constraint", f"seat_travel_z<={LIMIT}", "--cases", CASE, "--budget", budget, "--seed", "3",
            "--duration", str(DURATION), "--jobs", jobs, "--quiet", "--out", str(out), *extra]


@pytest.fixture(scope="module")
def optimized(tmp_path_factory):
    out = tmp_path_factory.mktemp("opt") / "run"
    assert main(_argv(out)) == 0
    return out


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """The 41-point grid through the sweep layer (plan, record, store, executor)."""
    from crane_twin.design.store import ResultStore
    from crane_twin.design.sweep import plan_sweep, run_sweep
    from crane_twin.design.variants import parse_vary
    from crane_twin.model.parameters import load_parameters
    from crane_twin.runtime.executor import LocalExecutor

    plan = plan_sweep(load_parameters(), [parse_vary(f"{PATH}={LOW:g}:{HIGH:g}:41")], [CASE], duration_s=DURATION)
    store = ResultStore(tmp_path_factory.mktemp("grid"))
    with LocalExecutor(2) as executor:
        run_sweep(plan, store, executor)
    rows = [store.get(k) for k in plan.keys]
    assert len(rows) == 41 and all(r["status"] == "ok" for r in rows)
    return rows


def _summary(out):
    return json.loads((Path(out) / "optimize.json").read_text())


def test_optimum_within_one_percent_of_grid_and_feasible(optimized, grid):
    feasible = [r for r in grid if r["seat_travel_z"] <= LIMIT]
    assert 0 < len(feasible) < len(grid)  # the limit binds inside the range
    grid_best = min(r["sv_rms"] for r in feasible)
    grid_worst = max(r["sv_rms"] for r in feasible)
    best = _summary(optimized)["best"]
    assert best["feasible"] and best["constraints"][f"seat_travel_z<={LIMIT:g}"] <= LIMIT
    assert all(row["seat_travel_z"] <= LIMIT for row in best["rows"])
    assert best["objective"] <= grid_best * 1.01
    # sv_rms spans only a few % over the feasible range: also ask for the
    # best tenth of that span, so that the test can fail.
    assert best["objective"] <= grid_best + 0.1 * (grid_worst - grid_best)
    # The grid's best point is feasible and near the binding limit; so is ours.
    assert abs(best["values"][PATH] - min(r[PATH] for r in feasible if r["sv_rms"] == grid_best)) <= 3 * 75.0


def test_history_plot_and_report(optimized):
    lines = (optimized / "history.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:4] == ["trial", "status", PATH, "objective"]
    assert len(lines) == 21
    best_col = header.index("best_so_far")
    running = [float(line.split(",")[best_col]) for line in lines[1:] if line.split(",")[best_col]]
    assert running == sorted(running, reverse=True)  # best-so-far never gets worse
    assert (optimized / "convergence.png").stat().st_size > 1000
    md = (optimized / "optimize.md").read_text()
    assert "| sv_rms |" in md and "half the RK4 step" in md
    best = _summary(optimized)["best"]
    assert best["converged"] in (True, False)  # always checked
    assert all(row["converged"] is not None for row in best["rows"])


def _as_result(directory):
    """The SimulationResult fields that the record reads, from simulate's files."""
    arrays = np.load(Path(directory) / "timeseries.npz")
    summary = json.loads((Path(directory) / "summary.json").read_text())
    locations = summary["locations"]
    return SimpleNamespace(
        accel_time_ns=arrays["accel_time_ns"], duration_s=summary["duration_s"],
        accel_rate_hz=summary["accel_rate_hz"], joint_rate_hz=summary["joint_rate_hz"],
        acceleration={loc: arrays[f"acceleration_{loc}"] for loc in locations},
        q=arrays["q"], qd=arrays["qd"], drive_effort=arrays["drive_effort"], friction=arrays["friction"])


def test_best_yaml_reproduces_the_best_row_through_simulate(optimized, tmp_path):
    from crane_twin.cases import parse_case
    from crane_twin.design.record import comfort_report, engineering_figures
    from crane_twin.model.parameters import load_parameters

    best = _summary(optimized)["best"]
    # the command exactly as optimize.md and best.yaml print it (the trials' duration included)
    text = (optimized / "optimize.md").read_text()
    command = re.search(r"`(crane-twin simulate [^`]+)`", text).group(1)
    assert f"`{command}`" in (optimized / "best.yaml").read_text()
    argv = shlex.split(command)[1:]
    sim = Path(argv[argv.index("--out") + 1])
    assert main(argv + ["--quiet"]) == 0
    params = load_parameters(optimized / "best.yaml")
    assert params["seat"]["support_damping"][2] == best["values"][PATH]  # full precision
    result = _as_result(sim)
    report = comfort_report(result)
    figures = engineering_figures(result, params, parse_case(CASE))
    row = best["rows"][0]
    written = json.loads((sim / "report.json").read_text())  # simulate's own report.json: the node's sums
    for name in ("sv_rms", "sv_vdv", "t15"):
        assert written[name] == pytest.approx(row[name], rel=1e-12)
    assert report["sv_rms"] == pytest.approx(row["sv_rms"], rel=1e-12)
    assert report["t15"] == pytest.approx(row["t15"], rel=1e-12)
    for loc, entry in report["locations"].items():
        assert entry["pv_rms"] == pytest.approx(row[f"pv_rms.{loc}"], rel=1e-12)
    assert figures["seat_travel_z"] == pytest.approx(row["seat_travel_z"], rel=1e-12)


def test_resume_runs_nothing_when_the_budget_is_done(optimized, capsys):
    before = (optimized / "history.csv").read_text()
    rows_before = json.loads((optimized / "results.json").read_text())["rows"]
    capsys.readouterr()
    assert main(_argv(optimized, jobs="1")) == 0
    assert "(0 runs now," in capsys.readouterr().out
    assert (optimized / "history.csv").read_text() == before  # the same trials, replayed
    assert json.loads((optimized / "results.json").read_text())["rows"] == rows_before


def _snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(Path(folder).rglob("*")) if p.is_file()}


@pytest.mark.parametrize("change, expected", [
    (("--objective", "sv_rsm"), "unknown index 'sv_rsm'; allowed: sv_rms, sv_vdv, t15"),
    (("--constraint", "seat_travel_w<=0.05"), "unknown index 'seat_travel_w'"),
    (("--constraint", "seat_travel_z=<0.05"), "expected INDEX<=LIMIT"),
    (("--budget", "0"), "--budget (trials, each one variant over every case) must be from 1 to 100000, got '0'"),
    (("--vary", f"{PATH}=3000:0"), "LOW"),
    (("--vary", "seat.support_dampin[2]=0:300"), "nearest valid paths: seat.support_damping"),
    (("--vary", f"{PATH}=0:300:7"), "continuous range"),
    (("--objective", "sv_rms:median"), "allowed: mean, max, min"),
])
def test_bad_input_exits_2_and_leaves_out_untouched(tmp_path, capsys, change, expected):
    from crane_twin.design.store import ResultStore

    earlier = tmp_path / "earlier"  # a folder of an earlier optimisation: a store and its files
    ResultStore(earlier).write()
    (earlier / "best.yaml").write_text("# an earlier result\n")
    argv = _argv(earlier)
    option, value = change
    argv[argv.index(option) + 1] = value
    before = _snapshot(earlier)
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert _snapshot(earlier) == before
    fresh = tmp_path / "new"
    argv[argv.index("--out") + 1] = str(fresh)
    assert main(argv) == 2 and not fresh.exists()


# The optimiser's loop on a closed-form problem (no simulation): fast, and exact answers known.

def _closed_form_problem(batch, seed=0, budget=40):
    from crane_twin.design.optimize import Bound, Constraint, Objective, Problem

    # minimise x^2 + y^2 subject to x + y >= 1: the optimum is x = y = 0.5, objective 0.5.
    return Problem((Bound("x", -2.0, 2.0), Bound("y", -2.0, 2.0)), Objective("f"),
                   (Constraint("s", ">=", 1.0),), ("A",), budget=budget, seed=seed, batch=batch)


def _closed_form(pairs, check_convergence=False):
    out = []
    for values, case in pairs:
        x, y = values.get("x", 0.0), values.get("y", 0.0)
        out.append({"status": "ok", "case": case, "f": x * x + y * y, "s": x + y})
    return out


def test_constraint_is_honoured_and_the_sequence_is_seeded():
    from crane_twin.design.optimize import best_record, run_trials

    problem = _closed_form_problem(batch=4)
    records = run_trials(problem, _closed_form, baseline={"x": 0.0, "y": 0.0})
    assert records[0].values == {"x": 0.0, "y": 0.0} and not records[0].feasible  # the base file first
    best = best_record(records, problem.objective)
    assert best.feasible and best.constraints["s>=1"] >= 1.0
    # Infeasible trials with a lower objective exist (the unconstrained minimum is 0): they never win.
    assert any(r.objective < best.objective for r in records if not r.feasible)
    again = run_trials(problem, _closed_form, baseline={"x": 0.0, "y": 0.0})
    assert [r.values for r in again] == [r.values for r in records]
    other = run_trials(_closed_form_problem(batch=4, seed=1), _closed_form)
    assert [r.values for r in other] != [r.values for r in records]


def test_failed_trials_are_told_as_failures():
    from crane_twin.design.optimize import best_record, run_trials

    def half_invalid(pairs, check_convergence=False):
        rows = _closed_form(pairs)
        for (values, _), row in zip(pairs, rows):
            if values["x"] < 0:
                row.update(status="invalid", reason="x < 0", f=None)
        return rows

    records = run_trials(_closed_form_problem(batch=3, budget=15), half_invalid)
    assert {r.status for r in records} == {"ok", "invalid"}
    assert all(r.objective is None and "x < 0" in r.reason for r in records if r.status == "invalid")
    assert best_record(records, _closed_form_problem(batch=3).objective).values["x"] >= 0
