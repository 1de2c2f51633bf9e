"""Study machinery: executors (local and Dask LocalCluster), domain leases, progress, case choice."""
import io
import math
import subprocess
import sys

import pytest

from crane_twin.errors import ConfigError
from crane_twin.runtime.executor import DaskExecutor, LocalExecutor
from crane_twin.study.domains import lease_domain
from crane_twin.study.progress import Progress, format_seconds


def _outcomes(executor):
    # math.sqrt: picklable, and fails on a negative task like a failing case.
    return {task: (result, error) for task, result, error in executor.run(math.sqrt, [4.0, -1.0, 9.0])}


def _check_isolated_failure(results):
    assert results[4.0] == (2.0, None)
    assert results[9.0] == (3.0, None)
    assert results[-1.0][0] is None and isinstance(results[-1.0][1], ValueError)


def test_local_executor_runs_all_and_isolates_a_failure():
    with LocalExecutor(2) as executor:
        _check_isolated_failure(_outcomes(executor))
    with pytest.raises(ConfigError):
        LocalExecutor(0)


def test_dask_executor_on_a_local_cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster:
        with DaskExecutor(cluster.scheduler_address) as executor:
            assert executor.workers == 2
            _check_isolated_failure(_outcomes(executor))


def test_dask_executor_unreachable_scheduler_is_a_user_error():
    pytest.importorskip("distributed")
    with pytest.raises(ConfigError, match="cannot reach"):
        DaskExecutor("tcp://127.0.0.1:9")


def test_domain_leases_are_exclusive_across_processes(tmp_path):
    with lease_domain(40, tmp_path) as a, lease_domain(40, tmp_path) as b:
        assert a == 40 and b == 41
        # Another process sees both leased and gets the next one.
        code = ("from crane_twin.study.domains import lease_domain\n"
                f"with lease_domain(40, {str(tmp_path)!r}) as d: print(d)")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
        assert out.strip() == "42"
    with lease_domain(40, tmp_path) as again:
        assert again == 40  # released on exit
    with lease_domain(101, tmp_path) as high, lease_domain(101, tmp_path) as wrapped:
        assert (high, wrapped) == (101, 1)
    with pytest.raises(ConfigError):
        with lease_domain(0, tmp_path):
            pass


def test_progress_eta_from_the_rate_of_finished_cases():
    now = [0.0]
    stream = io.StringIO()
    progress = Progress(4, stream=stream, width=8, clock=lambda: now[0])
    assert progress.eta() is None
    now[0] = 10.0
    progress.update("D1-F1-d0-F", True)
    assert progress.eta() == pytest.approx(30.0)
    now[0] = 20.0
    progress.update("D1-F2-d0-F", False)
    assert progress.eta() == pytest.approx(20.0)
    last = stream.getvalue().splitlines()[-1]
    assert last.startswith("[####....] 2/4 done, 1 failed, 0:20 elapsed, ETA 0:20")
    assert "D1-F2-d0-F FAILED" in last
    assert format_seconds(3725) == "1:02:05"


def test_case_selection_by_names_and_patterns():
    from crane_twin.cli.study import select_cases

    assert len(select_cases([])) == 24
    assert select_cases(["D1-F2-d20-F,D0-F1-d0-E"]) == ["D0-F1-d0-E", "D1-F2-d20-F"]
    assert len(select_cases(["D1-*-F"])) == 6
    with pytest.raises(ConfigError, match="valid cases"):
        select_cases(["D2-F2-d0-E"])


def _paper_report(case):
    """A report dict holding the paper's own printed figures for ``case``."""
    from crane_twin.report.paper import PAPER_TABLES

    table = PAPER_TABLES[case]
    return {"locations": table["locations"], "sv_rms": table["sv_rms"], "sv_vdv": 1.0, "t15": 3600.0,
            "comfort_class": "x"}


def test_study_report_beside_the_paper(tmp_path):
    """The paper's own figures as our results: every cell agrees, claims are checked."""
    import json

    from crane_twin.study.runner import CaseOutcome
    from crane_twin.study.summary import write_study

    order = ["D1-F2-d0-E", "D1-F1-d0-F", "D1-F2-d20-F", "D0-F1-d0-F"]
    outcomes = {c: CaseOutcome(c, True, str(tmp_path / c), 1.0, report=_paper_report(c)) for c in order[:3]}
    outcomes["D0-F1-d0-F"] = CaseOutcome("D0-F1-d0-F", False, str(tmp_path / "D0-F1-d0-F"), 0.5,
                                         message="crane-twin run exited 1")
    study = write_study(tmp_path, outcomes, order, {"executor": "test"}, plots=True)
    assert study["failed"] == ["D0-F1-d0-F"]
    assert {p.name for p in tmp_path.iterdir()} >= {"study.json", "study.md", "study.html", "fig11.png"}
    assert json.loads((tmp_path / "study.json").read_text())["schema"] == "crane_twin.study/1"
    cells = study["paper_comparison"]["D1-F2-d20-F"]
    assert all(c["ratio"] == 1.0 for c in cells if c["ratio"] is not None)
    claims = {c["claim"].split(" (")[0]: c["status"] for c in study["claims"]}
    assert claims["seat suspension removes most of the rigid-seat RMS"] == "agrees"
    assert claims["empty crane 'not uncomfortable'"] == "agrees"  # 0.25 m/s²
    assert claims["Set-2 with d = 20 cm far worse than d = 0"] == "not evaluated"  # D1-F2-d0-F not run
    assert "SV_RMS ×4.53 in ours, ×4.53 in the paper" in " ".join(study["observations"])
    text = (tmp_path / "study.md").read_text()
    assert "1.04 / 1.04" in text  # Table 8 rigid seat x RMS, ours / paper
    assert "D0-F1-d0-F" in text and "crane-twin run exited 1" in text
    assert "data:image/png;base64," in (tmp_path / "study.html").read_text()
