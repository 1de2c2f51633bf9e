"""The `crane-twin cases` and `crane-twin simulate` subcommands."""
import json

import numpy as np

from crane_twin.cases import CASE_NAMES
from crane_twin.cli import main


def test_cases_lists_all(capsys):
    assert main(["cases", "--names"]) == 0
    assert capsys.readouterr().out.split() == list(CASE_NAMES)


def test_simulate_writes_histories(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "D1-F2-d20-F", "--out", str(out), "--duration", "0.3"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["case"] == "D1-F2-d20-F"
    assert summary["parameters"]["seat"]["mass"]["value"] == 105.0
    data = np.load(out / "timeseries.npz")
    assert data["acceleration_seat"].shape == (300, 3)
    assert data["q"].shape == (30, 19)
    assert "100%" in capsys.readouterr().err


def test_simulate_user_errors(tmp_path, capsys):
    assert main(["simulate", "D9-F2-d20-F", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown load case" in err and "D1-F2-d20-F" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("gravity: {value: 9.81, unit: m/s^2, origin: paper}\n")
    assert main(["simulate", "--out", str(tmp_path / "x"), "--config", str(bad)]) == 2
    assert "missing key" in capsys.readouterr().err
