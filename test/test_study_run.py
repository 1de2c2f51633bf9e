"""``crane-twin study`` end to end on a small subset with a short duration."""
import importlib.util
import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(importlib.util.find_spec("crane_twin.cli.run") is None,
                                reason="crane-twin run (H4) not in the tree yet")

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"


def _study(out, *args, timeout=600):
    # Domains leased from 2 up: outside conftest's 20..99, which other test
    # processes on the machine draw from their pid.
    return subprocess.run([sys.executable, "-c", CLI, "study", "--out", str(out), "--domain-base", "2", *args],
                          capture_output=True, text=True, timeout=timeout, env=dict(os.environ))


def test_study_of_two_cases_in_parallel(tmp_path):
    result = _study(tmp_path, "--cases", "D1-F2-d20-F,D1-F2-d0-F", "--duration", "2", "--jobs", "2")
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    assert "2/2 done" in result.stderr and "ETA" in result.stderr
    study = json.loads((tmp_path / "study.json").read_text())
    assert study["failed"] == []
    domains, resting = set(), False
    for case in ("D1-F2-d20-F", "D1-F2-d0-F"):
        directory = tmp_path / case
        assert list(directory.glob("*.mcap")) or list(directory.glob("*/*.mcap"))
        report = json.loads((directory / "report.json").read_text())
        assert study["cases"][case]["sv_rms"] == pytest.approx(report["sv_rms"])
        domains.add(study["cases"][case]["domain_id"])
        resting |= bool(report["at_rest"])
    assert len(domains) == 2  # concurrent runs never share a ROS domain
    claims = {c["claim"].split(" (")[0]: c for c in study["claims"]}
    offset = claims["Set-2 with d = 20 cm far worse than d = 0"]
    # 2 s: the crane has not moved yet, so there is no SV_RMS to compare (issue 18: no ratio of noise)
    if resting:
        assert offset["status"] == "not evaluated" and "at rest" in offset["detail"], offset
    else:
        assert offset["status"] in ("agrees", "differs")
    assert (tmp_path / "fig11.png").stat().st_size > 0


def test_failing_cases_are_reported(tmp_path):
    # A run argument crane-twin run refuses: every case fails, each is
    # reported with its log, and the study exits 2.
    result = _study(tmp_path, "--cases", "D1-F1-d0-E,D1-F2-d0-E", "--run-arg=--no-such-option", "--no-plots")
    assert result.returncode == 2
    study = json.loads((tmp_path / "study.json").read_text())
    assert study["failed"] == ["D1-F1-d0-E", "D1-F2-d0-E"]
    assert "no-such-option" in study["cases"]["D1-F1-d0-E"]["message"]
    assert "failed" in result.stderr


def test_study_on_a_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster:
        result = _study(tmp_path, "--cases", "D1-F1-d0-E", "--duration", "1", "--dask", cluster.scheduler_address,
                        "--no-plots")
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    study = json.loads((tmp_path / "study.json").read_text())
    assert study["settings"]["executor"].startswith("DaskExecutor(")
    assert study["cases"]["D1-F1-d0-E"]["ok"]
    assert (tmp_path / "D1-F1-d0-E" / "report.json").exists()
