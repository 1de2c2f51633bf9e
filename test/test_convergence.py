"""The RK4 step as a choice (simulate(step_ns=...)) and the convergence guard
(crane_twin.design.convergence, crane-twin simulate --check-convergence)."""
import json
from pathlib import Path

import numpy as np
import pytest

from crane_twin.cli import main
from crane_twin.design.convergence import check_convergence
from crane_twin.errors import ConfigError
from crane_twin.model.parameters import load_parameters
from crane_twin.model.simulator import DT_NS, Simulator, simulate

ROOT = Path(__file__).resolve().parents[1]
CASE = "D1-F2-d20-F"
# 3 s: the crane starts moving after 2 s; by then the literal Table 3 chatters
# already at rest (SV_RMS 0.32 m/s² at 1e-4 s, 0.06 at 5e-5 s after 2 s) while
# config/crane.yaml rests (indices ~1e-14); at 3 s it moves by ~1e-4.
DURATION = 3.0


@pytest.mark.parametrize("step", [30_000, 99_999, 0, -100_000, 100_000.0, 400_000])
def test_a_step_that_does_not_fit_the_output_periods_is_refused_naming_the_allowed(step):
    with pytest.raises(ConfigError, match=r"step_ns must be .*allowed e\.g\. .*100000.*50000"):
        simulate(load_parameters(), CASE, duration_s=0.01, step_ns=step)


def test_half_step_keeps_the_output_rates_and_instants():
    params = load_parameters()
    a = simulate(params, CASE, duration_s=0.3)
    b = simulate(params, CASE, duration_s=0.3, step_ns=DT_NS // 2)
    assert b.stats["step_s"] == 5e-5 and a.stats["step_s"] == 1e-4
    assert (a.accel_time_ns == b.accel_time_ns).all() and (a.joint_time_ns == b.joint_time_ns).all()
    assert (a.accel_rate_hz, a.joint_rate_hz) == (b.accel_rate_hz, b.joint_rate_hz) == (1000.0, 100.0)
    for loc in a.acceleration:
        assert b.acceleration[loc].shape == a.acceleration[loc].shape
        # near rest at the start: the same signal to far below its own size
        assert np.abs(b.orientation[loc] - a.orientation[loc]).max() < 1e-9
    assert np.abs(b.q - a.q).max() < 1e-7
    sim = Simulator(params, CASE, step_ns=50_000)
    assert sim.step_ns == 50_000


def test_guard_flags_the_literal_table_3_and_not_the_default_file(tmp_path, capsys):
    out = tmp_path / "literal"
    code = main(["simulate", CASE, "--config", str(ROOT / "config" / "paper_literal.yaml"), "--duration",
                 str(DURATION), "--out", str(out), "--quiet", "--check-convergence"])
    assert code == 0
    err = capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    check = summary["convergence"]
    assert summary["converged"] is False and check["converged"] is False
    assert check["max_change"] > 0.3 and check["max_change"] == max(check["changes"].values())
    assert check["index"] in check["changes"] and check["index"] in err and "warning: not converged" in err
    assert (check["step_s"], check["half_step_s"]) == (1e-4, 5e-5)
    assert set(check["changes"]) == {"sv_rms"} | {f"{k}.{loc}" for k in ("pv_rms", "pv_vdv")
                                                  for loc in ("seat_mount", "seat", "backrest", "feet")}

    ok = check_convergence(load_parameters(), CASE, DURATION)
    assert ok.converged and ok.max_change < 0.002, ok
    assert json.loads(json.dumps(ok.as_dict()))["index"] == ok.index
