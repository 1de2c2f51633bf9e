"""Bad input: each case is handled as documented or stops with a message naming it."""
import json

import numpy as np
import pytest

from crane_twin.comfort import (
    LOCATIONS,
    ComfortEvaluator,
    comfort_scale,
    evaluate,
    health_guidance,
    regularize,
    resolve_presets,
)
from crane_twin.errors import CraneTwinError, SignalError

FS = 1000.0


def test_signal_error_is_a_user_error():
    assert issubclass(SignalError, CraneTwinError)


# ---------------------------------------------------------------- regularize
def test_regular_record_passes_untouched():
    t = np.arange(2000) / FS + 5.0
    v = np.random.default_rng(0).standard_normal((2000, 3))
    fs, out, notes = regularize(t, v)
    assert fs == pytest.approx(FS) and notes == []
    assert out is v or np.array_equal(out, v)


def test_small_jitter_is_regular():
    rng = np.random.default_rng(1)
    t = np.arange(2000) / FS + rng.uniform(-5e-6, 5e-6, 2000)   # 0.5 % of a period
    fs, out, notes = regularize(t, np.zeros((2000, 3)))
    assert notes == [] and out.shape == (2000, 3)


def test_irregular_record_is_resampled_with_a_warning():
    rng = np.random.default_rng(2)
    t = np.cumsum(rng.uniform(0.0008, 0.0012, 3000))
    f = 3.0
    v = np.sin(2 * np.pi * f * t)[:, None]
    fs, out, notes = regularize(t, v, 1000.0)
    assert fs == 1000.0
    assert len(notes) == 1 and "irregular" in notes[0] and notes[0].startswith("warning")
    grid = t[0] + np.arange(out.shape[0]) / fs
    np.testing.assert_allclose(out[:, 0], np.sin(2 * np.pi * f * grid), atol=1e-6)


def test_short_gap_is_bridged_and_flagged():
    t = np.arange(3000) / FS
    keep = np.ones(3000, bool)
    keep[1000:1020] = False                                       # 20 ms missing
    v = np.sin(2 * np.pi * 2.0 * t)[:, None] * np.ones(3)
    fs, out, notes = regularize(t[keep], v[keep])
    assert out.shape == (3000, 3)
    assert any("gap" in n and "0.9990 s" in n for n in notes)
    np.testing.assert_allclose(out, v, atol=1e-5)   # a 20-ms spline bridge of a 2 Hz sine


def test_long_gap_is_refused():
    t = np.r_[np.arange(1000), np.arange(1200, 2000)] / FS
    with pytest.raises(SignalError, match=r"gap of 0\.2010 s .* max_gap_s"):
        regularize(t, np.zeros((t.size, 3)))
    fs, out, notes = regularize(t, np.zeros((t.size, 3)), max_gap_s=1.0)   # on request
    assert out.shape[0] == 2000 and notes


@pytest.mark.parametrize("t,match", [
    (np.array([0.0, 0.001, 0.0005, 0.003]), "decreasing stamp at index 2"),
    (np.array([0.0, 0.001, 0.001, 0.003]), "repeated stamp at index 2"),
    (np.array([0.0, np.nan, 0.002, 0.003]), "non-finite time stamp at index 1"),
])
def test_bad_time_stamps_are_named(t, match):
    with pytest.raises(SignalError, match=match):
        regularize(t, np.zeros((4, 3)))


def test_non_finite_value_is_named():
    v = np.zeros((10, 3))
    v[6, 1] = np.inf
    with pytest.raises(SignalError, match="non-finite sample at index 6"):
        regularize(np.arange(10) / FS, v)


def test_too_short_and_downsampling_are_refused():
    with pytest.raises(SignalError, match="too short"):
        regularize([0.0], [[1.0, 2.0, 3.0]])
    with pytest.raises(SignalError, match="anti-alias"):
        regularize(np.arange(100) / FS, np.zeros((100, 3)), 500.0)


# ----------------------------------------------------------------- evaluator
def test_non_finite_sample_stops_and_leaves_state_intact():
    rng = np.random.default_rng(4)
    x = rng.standard_normal((3000, 3))
    ev = ComfortEvaluator(FS, locations=("seat",))
    ev.update("seat", x[:1500])
    bad = x[1500:1600].copy()
    bad[42, 2] = np.nan
    with pytest.raises(SignalError, match="seat: non-finite sample nan at index 1542, axis z"):
        ev.update("seat", bad)
    ev.update("seat", x[1500:])
    ref = evaluate({"seat": x}, FS, sv_locations=())
    assert ev.report()["locations"]["seat"]["z"]["vdv"] == pytest.approx(
        ref["locations"]["seat"]["z"]["vdv"], rel=1e-12)


def test_update_all_validates_every_block_before_touching_state():
    ev = ComfortEvaluator(FS)
    blocks = {loc: np.zeros((10, 3)) for loc in LOCATIONS}
    blocks["feet"] = np.full((10, 3), np.nan)
    with pytest.raises(SignalError, match="feet"):
        ev.update_all(blocks)
    assert set(ev.sample_counts().values()) == {0}


@pytest.mark.parametrize("shape", [(10,), (10, 2), (3, 10, 3)])
def test_wrong_shape_is_named(shape):
    with pytest.raises(SignalError, match=r"expected an \(n, 3\) array"):
        ComfortEvaluator(FS).update("seat", np.zeros(shape))


def test_too_short_record_is_refused():
    ev = ComfortEvaluator(FS)
    ev.update_all({loc: np.zeros((999, 3)) for loc in LOCATIONS})
    with pytest.raises(SignalError, match=r"record too short at seat_mount: 999 samples"):
        ev.report()


def test_unknown_location_standard_weighting():
    with pytest.raises(SignalError, match="unknown location 'cab'; valid: seat_mount, seat"):
        ComfortEvaluator(FS, locations=("cab",))
    with pytest.raises(SignalError, match="unknown standard 'iso2631'; valid: iso2631-1, bs6841"):
        ComfortEvaluator(FS, standard="iso2631")
    with pytest.raises(SignalError, match="unknown frequency weighting 'Wq'"):
        ComfortEvaluator(FS, presets={"seat": {"z": ("Wq", 1.0)}})
    with pytest.raises(SignalError, match="unknown location 'head'; this evaluator"):
        ComfortEvaluator(FS).update("head", np.zeros((1, 3)))


def test_rate_too_low_is_refused_at_construction():
    with pytest.raises(SignalError, match="too low for weighting"):
        ComfortEvaluator(200.0)


def test_below_the_bound_the_report_states_the_error():
    x = np.random.default_rng(0).standard_normal((2000, 3))
    r = evaluate({"seat": x}, 350.0, sv_locations=())
    assert any("deviates up to 3." in n and "Wk" in n for n in r["notes"])
    assert r["locations"]["seat"]["z"]["weighting_error_pct"] > 2.0


def test_unequal_lengths_in_batch_are_refused():
    with pytest.raises(SignalError, match="different record lengths"):
        evaluate({"seat": np.zeros((2000, 3)), "feet": np.zeros((1999, 3))}, FS)


def test_presets_are_overridable_and_bs6841_uses_wb():
    t = resolve_presets("bs6841")
    assert t["seat"]["z"] == ("Wb", 1.0) and t["feet"]["x"] == ("Wb", 0.25)
    t = resolve_presets("iso2631-1", presets={"seat": {"z": ("Wb", 1.0)},
                                              "head": {"x": ("Wj", 1.0), "y": ("Wd", 1.0),
                                                       "z": ("Wd", 1.0)}})
    assert t["seat"]["z"] == ("Wb", 1.0) and t["seat"]["x"] == ("Wd", 1.0)
    assert t["head"]["x"] == ("Wj", 1.0)
    with pytest.raises(SignalError, match="lacks axes"):
        resolve_presets("iso2631-1", presets={"head": {"x": ("Wj", 1.0)}})


# -------------------------------------------------------- report and guidance
def test_report_schema_is_the_contracts():
    rng = np.random.default_rng(9)
    r = evaluate({loc: rng.standard_normal((3000, 3)) for loc in LOCATIONS}, FS)
    json.dumps(r, allow_nan=False)                       # plain JSON, no NaN
    assert r["schema"] == "crane_twin.comfort/1" and r["standard"] == "iso2631-1"
    for key in ("sample_rate_hz", "duration_s", "locations", "sv_rms", "sv_vdv", "t15",
                "comfort_class", "health"):
        assert key in r
    for loc in LOCATIONS:
        entry = r["locations"][loc]
        for key in ("pv_rms", "pv_vdv", "comfort_class"):
            assert key in entry
        for ax in "xyz":
            assert set(entry[ax]) >= {"rms", "crest_factor", "rmq", "kurtosis", "vdv", "t15",
                                      "mtvv", "weighting", "factor"}
    assert r["sv_locations"] == ["seat", "backrest", "feet"]


def test_zero_signal_gives_nulls_not_nan():
    r = evaluate({loc: np.zeros((1000, 3)) for loc in LOCATIONS}, FS)
    json.dumps(r, allow_nan=False)
    assert r["t15"] is None and r["locations"]["seat"]["x"]["crest_factor"] is None


@pytest.mark.parametrize("value,classes", [
    (0.25, ["not uncomfortable"]),
    (0.4, ["a little uncomfortable"]),
    (0.55, ["a little uncomfortable", "fairly uncomfortable"]),
    (1.63, ["very uncomfortable"]),
    (2.38, ["very uncomfortable", "extremely uncomfortable"]),
    (3.0, ["extremely uncomfortable"]),
])
def test_comfort_scale(value, classes):
    c = comfort_scale(value)
    assert c["classes"] == classes and "Annex C" in c["source"]


def test_health_guidance_a8_and_vdv():
    # 1 h of a_w = (0.4, 0.3, 0.6) m/s^2, VDV = (2, 1, 4) m/s^1.75 measured over 1 h
    h = health_guidance({"x": 0.4, "y": 0.3, "z": 0.6}, {"x": 2.0, "y": 1.0, "z": 4.0},
                        3600.0, daily_exposure_h=8.0)
    assert h["a8_m_s2"] == pytest.approx(0.6) and h["a8_axis"] == "z"   # 1.4*0.4 = 0.56 < 0.6
    assert h["vdv_daily_m_s1_75"] == pytest.approx(4.0 * 8 ** 0.25)
    assert h["eu_2002_44_ec"]["a8"]["status"] == "above action value"
    assert h["eu_2002_44_ec"]["vdv"]["status"] == "below action value"
    assert h["iso2631_1_annex_b"]["rms"]["status"] == "in caution zone"
    assert "2002/44/EC" in h["eu_2002_44_ec"]["source"]
    assert "Annex B" in h["iso2631_1_annex_b"]["source"]
    h2 = health_guidance({"x": 0.4, "y": 0.3, "z": 0.6}, {"x": 2.0, "y": 1.0, "z": 4.0},
                         3600.0, daily_exposure_h=2.0)
    assert h2["a8_m_s2"] == pytest.approx(0.3)                         # (2/8)^(1/2) x 0.6


def test_bs6841_standard_end_to_end():
    rng = np.random.default_rng(8)
    sig = {loc: rng.standard_normal((3000, 3)) for loc in LOCATIONS}
    bs, iso = evaluate(sig, FS, standard="bs6841"), evaluate(sig, FS)
    assert bs["standard"] == "bs6841"
    assert bs["locations"]["seat"]["z"]["weighting"] == "Wb"
    assert bs["locations"]["feet"]["x"]["weighting"] == "Wb"
    assert bs["locations"]["seat"]["x"]["rms"] == iso["locations"]["seat"]["x"]["rms"]  # Wd both
    assert bs["locations"]["seat"]["z"]["rms"] != iso["locations"]["seat"]["z"]["rms"]


# ------------------------------------------------ garbage in: named, never a number
SEAT = np.zeros((2000, 3))


@pytest.mark.parametrize("kwargs,match", [
    ({"sample_rate_hz": float("nan")}, r"sample rate must be a finite number > 0 Hz, got nan"),
    ({"sample_rate_hz": float("inf")}, r"sample rate .* got inf"),
    ({"sample_rate_hz": None}, r"sample rate .* got None"),
    ({"sample_rate_hz": "1000"}, r"sample rate .* got '1000'"),
    ({"sample_rate_hz": FS, "tau_s": True}, r"tau_s must be a finite number > 0 s"),
    ({"sample_rate_hz": FS, "settle_s": -1.0}, r"settle_s must be a finite number >= 0 s"),
    ({"sample_rate_hz": FS, "presets": [("Wk", 1.0)]}, r"presets must be \{location"),
    ({"sample_rate_hz": FS, "presets": {"seat": ("Wk", 1.0)}}, r"presets\['seat'\] must be"),
    ({"sample_rate_hz": FS, "presets": {"seat": {"z": ("Wk", float("inf"))}}},
     r"factor seat\.z must be a finite number >= 0, got inf"),
    ({"sample_rate_hz": FS, "sv_locations": ("seat", "seats")}, r"unknown sv_locations \['seats'\]"),
])
def test_bad_evaluator_arguments_are_named(kwargs, match):
    with pytest.raises(SignalError, match=match):
        ComfortEvaluator(**kwargs)


def test_a_bare_location_string_is_one_location():
    ev = ComfortEvaluator(FS, locations="seat", sv_locations="seat")
    assert ev.locations == ("seat",) and ev.sv_locations == ("seat",)


@pytest.mark.parametrize("samples,match", [
    (SEAT + 0j, r"seat: samples must be real numbers, got an array of dtype complex128"),
    (np.full((2000, 3), "1.0"), r"seat: samples must be real numbers, got an array of dtype <U3"),
    (np.array([[None] * 3] * 2000), r"dtype object"),
])
def test_complex_text_and_objects_are_refused(samples, match):
    with pytest.raises(SignalError, match=match):
        evaluate({"seat": samples}, FS, sv_locations=())


def test_overflowing_power_sums_are_refused_not_reported_as_inf():
    x = SEAT.copy()
    x[1000:1010, 2] = 1e100                       # a unit mix-up, not a vibration
    with pytest.raises(SignalError, match=r"seat\.z: .* overflow float64 .* units"):
        evaluate({"seat": x}, FS, sv_locations=())


def test_signals_must_be_a_mapping():
    with pytest.raises(SignalError, match="signals must be a non-empty"):
        evaluate(SEAT, FS)
    with pytest.raises(SignalError, match="update_all takes a"):
        ComfortEvaluator(FS).update_all([SEAT])


@pytest.mark.parametrize("kwargs,match", [
    ({"max_gap_s": float("nan")}, r"max_gap_s must be a finite number >= 0 s, got nan"),
    ({"max_gap_s": -1.0}, r"max_gap_s must be a finite number >= 0 s"),
    ({"jitter_tolerance": float("nan")}, r"jitter_tolerance must be a finite number"),
    ({"sample_rate_hz": "fast"}, r"sample rate must be a finite number > 0 Hz, got 'fast'"),
])
def test_bad_regularize_arguments_are_named(kwargs, match):
    # A NaN max_gap_s would compare False with every gap and bridge them all.
    t = np.r_[np.arange(100), np.arange(400, 500)] / FS
    with pytest.raises(SignalError, match=match):
        regularize(t, np.zeros((t.size, 3)), **kwargs)


@pytest.mark.parametrize("value", [-0.1, float("nan"), "0.5"])
def test_comfort_scale_refuses_garbage(value):
    with pytest.raises(SignalError, match="comfort value"):
        comfort_scale(value)


@pytest.mark.parametrize("rms,measured_s,match", [
    ({"x": 0.1, "y": 0.1, "z": float("nan")}, 10.0, r"rms\['z'\] must be a finite number"),
    ({"x": 0.1, "y": 0.1}, 10.0, r"rms must map each axis x, y, z"),
    ({"x": 0.1, "y": 0.1, "z": 0.1}, 0.0, r"measured_s must be a finite number > 0 s"),
])
def test_health_guidance_refuses_garbage(rms, measured_s, match):
    with pytest.raises(SignalError, match=match):
        health_guidance(rms, {"x": 0.1, "y": 0.1, "z": 0.1}, measured_s)


def test_comfort_locations_are_the_models():
    """The comfort layer repeats the model's location names (it must not import the model)."""
    from crane_twin.model.simulator import LOCATIONS as MODEL_LOCATIONS
    assert LOCATIONS == tuple(MODEL_LOCATIONS)


def test_comfort_layer_imports_neither_ros_nor_the_model():
    """Numerics never import rclpy; the comfort layer stands alone (architecture.md)."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from crane_twin.comfort import evaluate\n"
        "evaluate({'seat': np.zeros((1500, 3))}, 1000.0, sv_locations=())\n"
        "bad = [m for m in sys.modules if m.split('.')[0] == 'rclpy' "
        "or m.startswith(('crane_twin.model', 'crane_twin.bag', 'crane_twin.nodes'))]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_up_sampling_is_said_and_bridges_no_gaps():
    """A 100 Hz record resampled to 1 kHz: one up-sampling warning, not 'N gaps bridged'."""
    t = np.arange(500) / 100.0
    fs, out, notes = regularize(t, np.sin(2 * np.pi * 1.0 * t)[:, None] * np.ones(3), 1000.0)
    assert fs == 1000.0 and out.shape == (4991, 3)
    assert len(notes) == 1 and "up-sampled (resampled) from the record's 100 Hz to 1000 Hz" in notes[0]
    assert "nothing above 50 Hz" in notes[0]
    # a real gap in it is still found, against the record's own 10 ms interval
    keep = np.ones(500, bool)
    keep[200:203] = False
    _fs, _out, notes = regularize(t[keep], np.zeros((keep.sum(), 3)), 1000.0)
    assert any("1 gap(s) bridged" in n and "1.9900 s (+0.0300 s)" in n for n in notes)


def test_a_preset_for_a_location_not_evaluated_is_refused():
    head = {"head": {ax: ("Wj", 1.0) for ax in "xyz"}}
    with pytest.raises(SignalError, match=r"presets give 'head', which is not among the locations"):
        ComfortEvaluator(FS, presets=head)
    assert "head" in ComfortEvaluator(FS, locations=LOCATIONS + ("head",), presets=head).locations
