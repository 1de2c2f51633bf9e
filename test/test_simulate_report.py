"""simulate writes report.json beside its summary: the report crane-twin run writes for the
same case and window (through crane_twin.study.inprocess, whose equality with the ROS run
test_study_inprocess checks), so every figure equals the in-process study's (issue 18)."""
import json

from crane_twin.cli import main
from crane_twin.model.parameters import load_parameters
from crane_twin.report.render import to_json
from crane_twin.runtime.inprocess import simulated_report
from crane_twin.study.inprocess import report_figures

CASE = "D1-F2-d20-F"


def test_simulate_report_has_the_figures_of_run_for_the_same_window(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", CASE, "--duration", "2.5", "--out", str(out)]) == 0
    assert "at t = 2.5 s: SV_RMS" in capsys.readouterr().err
    report = json.loads((out / "report.json").read_text())
    expected = json.loads(to_json(simulated_report(load_parameters(), CASE, 2.5)))
    assert report["schema"] == expected["schema"]
    assert dict(report_figures(report)) == dict(report_figures(expected))
    assert report["run"]["report_time_s"] == 2.5 and report["run"]["in_process"] is True


def test_simulate_shorter_than_the_window_or_at_another_rate_says_why_there_is_no_report(tmp_path, capsys):
    assert main(["simulate", CASE, "--duration", "0.5", "--out", str(tmp_path / "a")]) == 0
    assert "no report.json: record too short" in capsys.readouterr().err
    assert not (tmp_path / "a" / "report.json").exists()
    assert main(["simulate", CASE, "--duration", "1.2", "--accel-decimation", "5", "--out", str(tmp_path / "b")]) == 0
    assert "no report.json: the acceleration streams are at 2000 Hz" in capsys.readouterr().err
