"""`crane-twin sweep` and the design layer's runs: equal to simulate, resumable, executor-independent.

Runs are 2 s of the empty-grab cycle (E: the first motion starts at 0.5 s),
long enough for the comfort evaluation's 1 s window and for motion.
"""
import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from crane_twin.cli import main
from crane_twin.comfort import evaluate
from crane_twin.design.record import TIMING_COLUMNS
from crane_twin.design.store import ResultStore
from crane_twin.design.sweep import parse_cases, plan_sweep, run_sweep
from crane_twin.design.variants import parse_vary, resolve_variant
from crane_twin.model.parameters import load_parameters

ROOT = Path(__file__).resolve().parents[1]
CASE = "D1-F2-d20-E"
LOCATIONS = ("seat_mount", "seat", "backrest", "feet")
DURATION = "2"


def _rows(directory):
    return {r["key"]: r for r in json.loads((directory / "results.json").read_text())["rows"]}


def _same_results(a, b):
    """Rows equal in everything but the wall time."""
    assert set(a) == set(b)
    for key in a:
        ra = {k: v for k, v in a[key].items() if k not in TIMING_COLUMNS}
        rb = {k: v for k, v in b[key].items() if k not in TIMING_COLUMNS}
        assert ra == rb


def test_sweep_row_equals_simulate_of_the_equivalent_file(tmp_path):
    out = tmp_path / "sweep"
    assert main(["sweep", "--vary", "seat.support_stiffness[2]=5e3", "--vary", "cycle.slew_mid_velocity=x1.2",
                 "--cases", CASE, "--out", str(out), "--duration", DURATION, "--jobs", "1", "--quiet",
                 "--no-plots", "--check-convergence"]) == 0
    (row,) = _rows(out).values()
    assert row["status"] == "ok" and row["case"] == CASE
    # The same variant as a parameter file, through `crane-twin simulate`.
    params = resolve_variant(load_parameters(), {"seat.support_stiffness[2]": 5e3, "cycle.slew_mid_velocity": "x1.2"})
    config = tmp_path / "variant.yaml"
    config.write_text(yaml.safe_dump(params.to_dict()))
    assert main(["simulate", CASE, "--config", str(config), "--out", str(tmp_path / "sim"), "--duration", DURATION,
                 "--quiet", "--check-convergence"]) == 0
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())
    values = summary["convergence"]["values"]  # simulate's indices at the normal step
    assert set(values) == {"sv_rms"} | {f"{i}.{loc}" for i in ("pv_rms", "pv_vdv") for loc in LOCATIONS}
    for name, value in values.items():
        assert row[name] == pytest.approx(value, rel=1e-12, abs=0), name
    assert row["converged"] is summary["converged"] is True
    assert row["convergence_max_change"] == pytest.approx(summary["convergence"]["max_change"], rel=1e-9, abs=1e-12)
    # The rest, against the time histories simulate wrote.
    data = np.load(tmp_path / "sim" / "timeseries.npz")
    report = evaluate({loc: data[f"acceleration_{loc}"] for loc in LOCATIONS}, summary["accel_rate_hz"])
    for name in ("sv_rms", "sv_vdv", "t15"):
        assert row[name] == pytest.approx(report[name], rel=1e-12, abs=0)
    assert row["comfort_class"] == report["comfort_class"]
    effort = data["drive_effort"]
    assert row["drive_max_psi_c2"] == pytest.approx(np.abs(effort[:, 1]).max(), rel=1e-12)
    assert 0 < row["seat_travel_z"] < 0.05 and row["friction_energy"] > 0


def test_interrupted_sweep_resumes_with_only_the_missing_runs(tmp_path, capsys):
    out = tmp_path / "sweep"
    vary = ["seat.support_damping[2]=60,240", "seat.mass=105,-1"]  # seat.mass -1: two invalid rows
    args = ["sweep", "--cases", CASE, "--out", str(out), "--duration", DURATION, "--jobs", "1", "--no-plots"]
    for v in vary:
        args += ["--vary", v]
    # Interrupt after 2 of the 4 rows (as Ctrl-C would, between two results).
    params = load_parameters()
    plan = plan_sweep(params, [parse_vary(v) for v in vary], parse_cases(CASE), duration_s=float(DURATION))
    assert len(plan.tasks) == 4
    done = []

    def stop_after_two(row):
        done.append(row["key"])
        if len(done) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(plan, ResultStore(out), None, stop_after_two)
    first = _rows(out)  # a valid results file of what finished
    assert list(first) == done
    assert (out / "results.csv").read_text().count("\n") == 3
    capsys.readouterr()
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "4 runs: 2 found done, 2 run now (1 ok, 1 invalid, 0 failed)" in err
    rows = _rows(out)
    assert set(rows) == set(plan.keys)
    assert all(rows[k] == first[k] for k in first)  # the finished rows were not run again
    invalid = [r for r in rows.values() if r["status"] == "invalid"]
    assert len(invalid) == 2 and all("seat.mass: out of range" in r["reason"] for r in invalid)
    assert main(args) == 0
    assert "4 runs: 4 found done, 0 run now" in capsys.readouterr().err
    text = (out / "sweep.md").read_text()
    assert "Invalid and failed variants" in text and (out / "sweep.html").exists()


def test_results_do_not_depend_on_jobs(tmp_path):
    args = ["--vary", "seat.support_stiffness[2]=4e3,16e3", "--vary", "case.friction=1,2", "--cases", CASE,
            "--duration", DURATION, "--quiet", "--pareto", "sv_rms,seat_travel_z"]
    assert main(["sweep", *args, "--out", str(tmp_path / "one"), "--jobs", "1", "--no-plots"]) == 0
    assert main(["sweep", *args, "--out", str(tmp_path / "two"), "--jobs", "2"]) == 0
    one, two = _rows(tmp_path / "one"), _rows(tmp_path / "two")
    assert len(one) == 4
    _same_results(one, two)
    # results.csv in the plan's order (stiffness, then friction), however the two workers finished
    csv_keys = [[row["key"] for row in csv.DictReader(io.StringIO((tmp_path / name / "results.csv").read_text()))]
                for name in ("one", "two")]
    assert csv_keys[0] == csv_keys[1] == list(one)
    assert "t15 [s]" in (tmp_path / "two" / "sweep.md").read_text()
    html = (tmp_path / "two" / "sweep.html").read_text()
    assert html.count("data:image/png;base64,") == 4  # two axes, heat map, Pareto front
    assert "Pareto front of sv_rms and seat_travel_z" in (tmp_path / "two" / "sweep.md").read_text()


@pytest.mark.parametrize("extra, words", [
    (["--vary", "seat.suport_stiffness=1"], "nearest valid paths: seat.support_stiffness"),
    (["--vary", "seat.mass=1:2:x"], "not an integer"),
    (["--vary", "seat.mass=5:1:3"], "LOW 5 > HIGH 1"),
    (["--vary", "seat.mass=1:2", "--design", "lhs", "--samples", "0"], "--samples"),
    (["--vary", "seat.mass=1,2", "--pareto", "sv_rms,comfort"], "unknown objective 'comfort'"),
    (["--vary", "seat.mass=1,2", "--jobs", "0"], "--jobs"),
    (["--vary", "seat.mass=1,2", "--cases", "D3-F1-d0-F"], "unknown load case"),
    (["--vary", "seat.mass=1,2", "--duration", "0.5"], "--duration"),
])
def test_bad_input_exits_2_and_leaves_out_untouched(tmp_path, capsys, extra, words):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.json").write_text('{"schema": "crane_twin.design.results/1", "rows": []}\n')
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    args = ["sweep", "--cases", CASE, "--out", str(out), "--duration", DURATION, "--quiet"]
    if "--cases" in extra:
        args = ["sweep", "--out", str(out), "--quiet"]
    assert main(args + extra) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    fresh = tmp_path / "fresh"
    assert main([a if a != str(out) else str(fresh) for a in args] + extra) == 2
    assert not fresh.exists()


def test_out_of_another_kind_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["sweep", "--vary", "seat.mass=100", "--cases", CASE, "--out", str(out), "--quiet"]) == 2
    assert "notes.txt" in (err := capsys.readouterr().err) and "--overwrite" in err
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_convergence_guard_marks_the_unbounded_telescope(tmp_path, capsys):
    """Table 3 literally (no bound on sigma0*N): bounding the telescope's alone makes the rest state converge."""
    out = tmp_path / "sweep"
    literal = str(ROOT / "config" / "paper_literal.yaml")
    assert main(["sweep", "--config", literal, "--vary", "friction.presliding_stiffness_max[3]=2e9,1e15",
                 "--cases", "D1-F2-d20-F", "--duration", DURATION, "--check-convergence", "--jobs", "2",
                 "--out", str(out), "--quiet", "--no-plots"]) == 0
    rows = {r["friction.presliding_stiffness_max[3]"]: r for r in _rows(out).values()}
    assert rows[2e9]["converged"] is True and rows[2e9]["convergence_max_change"] < 0.02
    assert rows[1e15]["converged"] is False and rows[1e15]["convergence_max_change"] > 0.3
    err = capsys.readouterr().err
    assert f"not converged, {rows[1e15]['convergence_index']} moved" in err
    assert "converged" in (out / "sweep.md").read_text()


def test_dask_gives_the_same_rows(tmp_path):
    distributed = pytest.importorskip("distributed")
    args = ["--vary", "seat.support_stiffness[2]=6e3", "--vary", "seat.mass=105,-1", "--cases", CASE,
            "--duration", DURATION, "--quiet", "--no-plots"]
    assert main(["sweep", *args, "--out", str(tmp_path / "local"), "--jobs", "1"]) == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        assert main(["sweep", *args, "--out", str(tmp_path / "dask"), "--dask", cluster.scheduler_address]) == 0
    local, dask = _rows(tmp_path / "local"), _rows(tmp_path / "dask")
    assert sorted(r["status"] for r in local.values()) == ["invalid", "ok"]
    _same_results(local, dask)


def test_a_diverging_variant_is_a_failed_row_kept_on_resume(tmp_path):
    from crane_twin.design.record import VariantTask, evaluate_variant

    row = evaluate_variant(VariantTask(load_parameters().raw, {"seat.mass": 1e-6}, CASE, 1.0))
    assert row["status"] == "failed" and row["reason"].startswith("SimulationDiverged: ")
    assert row["sv_rms"] is None
    store = ResultStore(tmp_path)
    store.add(row)
    assert ResultStore(tmp_path).missing([row["key"]]) == []  # deterministic: not run again
    store.add(dict(row, key="crashed", retry=True))  # a worker that died: run again
    assert ResultStore(tmp_path).missing([row["key"], "crashed"]) == ["crashed"]


def test_lhs_from_the_command_line_is_reproducible(tmp_path):
    # every sample invalid (a negative seat mass): the design's path end to end without a simulation
    args = ["sweep", "--vary", "seat.mass=-5:-1", "--vary", "case.offset=0,10,20", "--design", "lhs",
            "--samples", "4", "--seed", "3", "--cases", CASE, "--quiet"]
    assert main(args + ["--out", str(tmp_path / "a"), "--jobs", "1"]) == 0
    assert main(args + ["--out", str(tmp_path / "b"), "--jobs", "1"]) == 0
    a, b = _rows(tmp_path / "a"), _rows(tmp_path / "b")
    assert len(a) == 4 and all(r["status"] == "invalid" for r in a.values())
    _same_results(a, b)
    masses = sorted(r["seat.mass"] for r in a.values())
    assert [int((m + 5) // 1) for m in masses] == [0, 1, 2, 3]  # one sample per quarter of [-5, -1]
    assert "lhs, 4 samples, seed 3" in (tmp_path / "a" / "sweep.md").read_text()
