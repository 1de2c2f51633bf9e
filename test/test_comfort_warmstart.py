"""Records that start mid-vibration: no filter start-up transient in the peak-based indices (issue 11).

A steady 8 Hz, 0.3 m/s² lateral sine (Wd) on a foreign bag gave crest factor
2.00 (the signal's is sqrt 2) before: the weighting filters started from the
first sample's steady state and their start-up transient was the peak. Now
foreign records start the filters as if the signal had been running
(crane_twin.comfort.warmstart) and our own runs (which start at rest) keep
the old start bit for bit. Closed forms for y = A sin(2 pi f t + phi)
weighted by W in steady state: RMS = A|W(f)|/sqrt 2, crest factor sqrt 2,
MTVV = RMS (every 1 s running-RMS window holds 8 whole periods), VDV =
A|W(f)|(3T/8)^(1/4); for seeded random vibration the reference is the same
stretch cut from a record 100 s longer, weighted from its start.
"""
import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from scipy import signal

from crane_twin.bag import BagWriter
from crane_twin.comfort.evaluator import ComfortEvaluator, evaluate
from crane_twin.comfort.metrics import MetricState
from crane_twin.comfort.weighting import analog_response
from crane_twin.report.analysis import analyze_bag

FS = 1000.0
T_S = 12.0
A, F = 0.3, 8.0
TS = get_typestore(Stores.ROS2_JAZZY)
IMU = "sensor_msgs/msg/Imu"


def _imu_bytes(t_ns, acc):
    T = TS.types
    stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    v = T["geometry_msgs/msg/Vector3"]
    msg = T[IMU](header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="seat"),
                 orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                 orientation_covariance=np.zeros(9), angular_velocity=v(x=0.0, y=0.0, z=0.0),
                 angular_velocity_covariance=np.zeros(9),
                 linear_acceleration=v(x=float(acc[0]), y=float(acc[1]), z=float(acc[2])),
                 linear_acceleration_covariance=np.zeros(9))
    return bytes(TS.serialize_cdr(msg, IMU))


def _seat_bag(path, acc, metadata=None):
    """A one-topic bag written by crane_twin.bag's writer; ``metadata`` None: no case (foreign)."""
    t_ns = 1_700_000_000_000_000_000 + np.round(np.arange(acc.shape[0]) * 1e9 / FS).astype(np.int64)
    with BagWriter(path / "seat.mcap", metadata) as writer:
        writer.add_topic("/crane/seat/imu", IMU)
        for t, a in zip(t_ns, acc):
            writer.write("/crane/seat/imu", _imu_bytes(int(t), a), int(t))
    return path


def _lateral_sine(phase, n=int(T_S * FS)):
    t = np.arange(n) / FS
    acc = np.zeros((n, 3))
    acc[:, 1] = A * np.sin(2 * np.pi * F * t + phase)
    acc[:, 2] = 9.81                          # gravity on z, as a real seat sensor
    return acc


@pytest.mark.parametrize("phase", [0.0, 0.7, math.pi / 2, 2.5])
def test_foreign_sine_starting_mid_cycle_gives_the_closed_forms(tmp_path, phase):
    analysis = analyze_bag(_seat_bag(tmp_path / "bag", _lateral_sine(phase)), keep_weighted=False)
    y = analysis.report["locations"]["seat"]["y"]
    rms = A * abs(analog_response("Wd", F)) / math.sqrt(2)
    assert analysis.report["source"]["filter_start"]["method"] == "running"
    assert analysis.report["source"]["filter_start"]["fit_s"] == pytest.approx(5.627, abs=0.01)
    assert y["rms"] == pytest.approx(rms, rel=0.02)
    assert y["crest_factor"] == pytest.approx(math.sqrt(2), rel=0.02)
    assert y["mtvv"] == pytest.approx(y["rms"], rel=0.02)
    assert y["vdv"] == pytest.approx(A * abs(analog_response("Wd", F)) * (3 * T_S / 8) ** 0.25, rel=0.02)


def test_own_run_keeps_the_first_sample_start_bit_for_bit(tmp_path):
    """A bag with our metadata naming a case starts at rest: the old start, the old figures exactly."""
    acc = _lateral_sine(math.pi / 2)
    bag = _seat_bag(tmp_path / "bag", acc, {"case": "D1-F2-d20-F", "recorder": {"topics": ["/crane/seat/imu"]}})
    analysis = analyze_bag(bag, keep_weighted=False, recorded_end=False)
    assert analysis.report["source"]["filter_start"]["method"] == "rest"
    old = evaluate({"seat": acc}, FS)
    for axis in "xyz":
        assert analysis.report["locations"]["seat"][axis] == old["locations"]["seat"][axis]
    # ... which is the transient the foreign start removes: here the crest factor is far from sqrt 2.
    assert analysis.report["locations"]["seat"]["y"]["crest_factor"] > 1.2 * math.sqrt(2)


def _random_record(seed, n):
    rng = np.random.default_rng(seed)
    band = signal.butter(4, [1.0, 20.0], btype="band", fs=FS, output="sos")
    x = 0.5 * signal.sosfilt(band, rng.standard_normal((n, 3)), axis=0)
    x[:, 2] += 9.81
    return x


@pytest.mark.parametrize("seed", range(6))
def test_random_vibration_cut_from_a_long_record_matches_the_long_record(seed):
    """Crest factor and MTVV of a 60 s stretch cut from the middle of a 160 s record: within 2 %
    of the same stretch weighted as part of the whole record (its filters long settled)."""
    start, n = 100_000, 60_000
    x = _random_record(seed, start + n)
    whole = ComfortEvaluator(FS, "iso2631-1", ("seat",))
    weighted = whole.update("seat", x)[start:]
    reference = MetricState(3, FS, 1.0)
    reference.update(np.ascontiguousarray(weighted.T), slice(None))
    ref = reference.indices()
    report = evaluate({"seat": x[start:]}, FS, running_start=True)
    for k, axis in enumerate("xyz"):
        got = report["locations"]["seat"][axis]
        assert got["crest_factor"] == pytest.approx(ref["crest_factor"][k], rel=0.02), axis
        assert got["mtvv"] == pytest.approx(ref["mtvv"][k], rel=0.02), axis
        assert got["vdv"] == pytest.approx(ref["vdv"][k], rel=0.02), axis


def test_the_rest_start_misses_the_random_reference_somewhere():
    """The test above can fail: with the old start, one of these stretches is off by more than 2 %."""
    start, n = 100_000, 60_000
    worst = 0.0
    for seed in range(6):
        x = _random_record(seed, start + n)
        weighted = ComfortEvaluator(FS, "iso2631-1", ("seat",)).update("seat", x)[start:]
        reference = MetricState(3, FS, 1.0)
        reference.update(np.ascontiguousarray(weighted.T), slice(None))
        ref = reference.indices()
        old = evaluate({"seat": x[start:]}, FS)
        worst = max(worst, *(abs(old["locations"]["seat"][a]["mtvv"] / ref["mtvv"][k] - 1)
                             for k, a in enumerate("xyz")))
    assert worst > 0.02
