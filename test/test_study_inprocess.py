"""``crane-twin study --in-process``: the report.json of crane-twin run, without ROS."""
import json
import os
import subprocess
import sys

import pytest

from crane_twin.cli import main
from crane_twin.study.inprocess import report_figures

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"
CASE = "D1-F2-d20-F"


def _study(out, *args):
    # Domains leased from 2 up: outside conftest's 20..99 (test_study_run.py does the same).
    return subprocess.run([sys.executable, "-c", CLI, "study", "--out", str(out), "--domain-base", "2",
                           "--no-plots", "--cases", CASE, "--duration", "3", *args],
                          capture_output=True, text=True, timeout=600, env=dict(os.environ))


@pytest.mark.ros
def test_in_process_study_gives_the_indices_of_crane_twin_run(tmp_path):
    ros, fast = tmp_path / "ros", tmp_path / "fast"
    for out, extra in ((ros, ()), (fast, ("--in-process",))):
        result = _study(out, "--check-convergence", *extra)
        assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    assert list((ros / CASE).glob("*.mcap")) and not list((fast / CASE).glob("*.mcap"))
    a = json.loads((ros / CASE / "report.json").read_text())
    b = json.loads((fast / CASE / "report.json").read_text())
    assert a["schema"] == b["schema"] and set(a) - {"online"} == set(b)
    va, vb = dict(report_figures(a)), dict(report_figures(b))
    assert va.keys() == vb.keys() and len(va) > 100
    worst = max(abs(va[k] - vb[k]) / max(abs(va[k]), 1e-300) for k in va)
    assert worst <= 1e-12, worst
    assert a["sv_rms"] > 0.05  # the crane moved: these are real figures, not rounding at rest
    # the ROS study's half-step repeat ran in-process on the same baseline
    assert a["convergence"] == b["convergence"] and a["converged"] is b["converged"] is True
    for out in (ros, fast):
        study = json.loads((out / "study.json").read_text())
        row = study["cases"][CASE]
        assert row["converged"] is True and row["max_change"] == a["convergence"]["max_change"]
        assert study["unconverged"] == []
        assert "converged (largest change at half step)" in (out / "study.md").read_text()
    assert json.loads((fast / "study.json").read_text())["settings"]["in_process"] is True


@pytest.mark.parametrize("args, says", [
    (["--run-arg=--params=x.yaml"], "not taken with --in-process; allowed: --config=FILE"),
    (["--case-reports"], "--case-reports"),
    (["--run-arg=--config=/nonexistent.yaml"], "no such file"),
])
def test_in_process_refuses_what_it_cannot_do_before_writing(tmp_path, capsys, args, says):
    out = tmp_path / "s"
    assert main(["study", "--in-process", "--out", str(out), "--cases", CASE, *args]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
