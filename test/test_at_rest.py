"""A record at rest (weighted RMS below 1e-6 m/s² on an axis) reports no ratios of noise:
crest factor, kurtosis and T15 null with one note; SV and the comfort class null when every
SV axis is at rest; the console and report.md say "at rest" (issue 18)."""
import numpy as np
import pytest

from crane_twin.comfort import evaluate
from crane_twin.comfort.evaluator import REST_FLOOR
from crane_twin.comfort.presets import AXES, LOCATIONS
from crane_twin.report.render import headline, index_table, render_markdown

FS = 1000.0


def _record(seconds=3.0, moving=(), seed=3):
    rng = np.random.default_rng(seed)
    n = int(seconds * FS)
    t = np.arange(n) / FS
    signals = {}
    for loc in LOCATIONS:
        x = 1e-13 * rng.standard_normal((n, 3))  # the static equilibrium's numerical noise
        for k, ax in enumerate(AXES):
            if (loc, ax) in moving:
                x[:, k] += 0.8 * np.sin(2 * np.pi * 4.0 * t)
        signals[loc] = x
    return signals


def test_a_record_at_rest_reports_null_ratios_sv_and_class_with_one_note():
    report = evaluate(_record(), FS)
    assert report["at_rest"] is True
    for loc in LOCATIONS:
        entry = report["locations"][loc]
        assert entry["at_rest"] and entry["t15"] is None and entry["comfort_class"] is None
        for ax in AXES:
            axis = entry[ax]
            assert axis["at_rest"] and 0 < axis["rms"] < REST_FLOOR
            assert axis["crest_factor"] is None and axis["kurtosis"] is None and axis["t15"] is None
    assert report["sv_rms"] is None and report["sv_vdv"] is None and report["t15"] is None
    assert report["comfort_class"] is None
    rest_notes = [n for n in report["notes"] if "at rest" in n]
    assert len(rest_notes) == 1 and "seat.z" in rest_notes[0]
    assert not [n for n in report["notes"] if "crest factor" in n and "> 9" in n or "MTVV/RMS =" in n]
    assert "at rest" in headline(report)
    header, rows = index_table(report)
    by_title = {row[0]: row for row in rows}
    assert by_title["C_f [-]"][1:] == ["at rest"] * (len(header) - 1)
    assert by_title["SV_RMS [m/s²]"][1] == "at rest"
    assert "at rest" in render_markdown(report, "t")


def test_one_moving_axis_keeps_its_figures_and_the_whole_seat_ones():
    report = evaluate(_record(moving={("seat", "z")}), FS)
    assert report["at_rest"] is False
    seat = report["locations"]["seat"]
    assert not seat["at_rest"] and not seat["z"]["at_rest"]
    # a sine: crest factor sqrt(2), kurtosis 1.5 (of the weighted sine, nearly)
    assert seat["z"]["crest_factor"] == pytest.approx(np.sqrt(2), rel=0.05)
    assert seat["z"]["kurtosis"] == pytest.approx(1.5, rel=0.05)
    assert seat["x"]["at_rest"] and seat["x"]["crest_factor"] is None
    assert report["sv_rms"] > 0.1 and report["t15"] > 0 and report["comfort_class"]
    assert report["locations"]["feet"]["at_rest"] and report["locations"]["feet"]["t15"] is None
    rest_notes = [n for n in report["notes"] if "at rest" in n]
    assert len(rest_notes) == 1 and "seat.x" in rest_notes[0] and "seat.z" not in rest_notes[0]
    assert "at rest" not in headline(report)


def test_the_floor_is_on_the_weighted_rms():
    """1e-5 m/s² of 4 Hz (W_k gain ~1 there) is above the floor, 1e-7 below."""
    for amplitude, at_rest in ((1e-5, False), (1e-7, True)):
        t = np.arange(int(3 * FS)) / FS
        x = np.zeros((t.size, 3))
        x[:, 2] = amplitude * np.sin(2 * np.pi * 4.0 * t)
        report = evaluate({"seat": x}, FS, sv_locations=("seat",))
        assert report["locations"]["seat"]["z"]["at_rest"] is at_rest
