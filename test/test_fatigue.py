"""Rainflow counting, DEL and the ``crane-twin fatigue`` command.

Counts are checked against ASTM E1049-85's worked example (Fig. 6 / sec. 5.4.4:
ranges 3, 4, 6, 8, 9 with 0.5, 1.5, 0.5, 1.0, 0.5 cycles), a cosine's closed
form (N periods of amplitude A: N cycles of range 2A, DEL_m = 2A (N/N_ref)^(1/m)),
and the ``rainflow`` package, a second implementation of the same standard.
"""
import json
import math
from collections import defaultdict

import numpy as np
import pytest
import rainflow

from crane_twin.bag import BagWriter
from crane_twin.cli import main as cli_main
from crane_twin.fatigue.evaluate import signal_figures
from crane_twin.fatigue.rainflow import CycleError, count_cycles, damage_equivalent_range, turning_points

rosbags = pytest.importorskip("rosbags")
from rosbags.typesys import Stores, get_typestore  # noqa: E402

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
ASTM_SERIES = [-2, 1, -3, 5, -1, 3, -4, 4, -2]
ASTM_COUNTS = {3: 0.5, 4: 1.5, 6: 0.5, 8: 1.0, 9: 0.5}


def histogram(count):
    out = defaultdict(float)
    for s, n in zip(count.ranges, count.counts):
        out[round(float(s), 9)] += float(n)
    return dict(out)


def reference_del(y, m, n_ref=2e6):
    """DEL_m from the rainflow package's count (the independent implementation)."""
    return (sum(n * s ** m for s, n in rainflow.count_cycles(y)) / n_ref) ** (1.0 / m)


def test_astm_worked_example_counts():
    count = count_cycles(ASTM_SERIES)
    assert histogram(count) == ASTM_COUNTS
    assert histogram(count) == dict(rainflow.count_cycles(ASTM_SERIES))
    assert count.cycles == 4.0  # (9 turning points - 1) / 2: every residual range a half cycle


@pytest.mark.parametrize("periods", [1, 7, 200])
@pytest.mark.parametrize("m", [3.0, 5.0])
def test_cosine_gives_n_cycles_of_twice_the_amplitude(periods, m):
    amplitude = 2.5e4
    t = np.linspace(0.0, periods, 64 * periods + 1)
    count = count_cycles(amplitude * np.cos(2 * np.pi * t))
    assert count.cycles == periods
    np.testing.assert_allclose(count.ranges, 2 * amplitude, rtol=1e-12)
    expected = 2 * amplitude * (periods / 2e6) ** (1.0 / m)
    assert damage_equivalent_range(count, m) == pytest.approx(expected, rel=1e-12)


def test_random_history_agrees_with_the_second_implementation():
    rng = np.random.default_rng(20261219)
    y = np.cumsum(rng.standard_normal(20000)) + 5 * np.sin(np.arange(20000) / 50)
    count = count_cycles(y)
    other = dict(rainflow.count_cycles(y))
    mine = histogram(count)
    assert sum(mine.values()) == pytest.approx(sum(other.values()), rel=1e-12)
    for m in (3.0, 5.0, 8.0):
        assert damage_equivalent_range(count, m) == pytest.approx(reference_del(y, m), rel=1e-9)


def test_turning_points_keep_plateaus_once_and_the_ends():
    np.testing.assert_array_equal(turning_points([0, 1, 1, 2, 2, 1, 3]), [0, 2, 1, 3])
    np.testing.assert_array_equal(turning_points([5, 5, 5]), [5])


def test_bad_histories_are_refused_with_the_reason():
    with pytest.raises(CycleError, match="not finite"):
        count_cycles([0.0, 1.0, np.nan, 0.0])
    with pytest.raises(CycleError, match="no load cycle"):
        count_cycles([0.0, 1.0, 2.0])
    with pytest.raises(CycleError, match="no load cycle"):
        count_cycles([3.0] * 10)


def test_stress_history_parameter_is_del_over_reference_to_the_m():
    t = np.linspace(0.0, 10.0, 641)
    figures = signal_figures(100.0 * np.cos(2 * np.pi * t), reference_range=200.0)
    # ten cycles of the reference range itself: s_m = 10 / 2e6 for every m
    for key in ("3", "5"):
        assert figures["stress_history"]["s"][key] == pytest.approx(10 / 2e6, rel=1e-12)
    assert sum(figures["spectrum"]["cycles"]) == pytest.approx(10.0)


# ---------------------------------------------------------------- the command
def wrench_cdr(stamp_ns, force, torque, frame="ft_sensor"):
    Wrench = TYPESTORE.types["geometry_msgs/msg/WrenchStamped"]
    H = TYPESTORE.types["std_msgs/msg/Header"]
    T = TYPESTORE.types["builtin_interfaces/msg/Time"]
    W = TYPESTORE.types["geometry_msgs/msg/Wrench"]
    V = TYPESTORE.types["geometry_msgs/msg/Vector3"]
    msg = Wrench(header=H(stamp=T(sec=stamp_ns // 10 ** 9, nanosec=stamp_ns % 10 ** 9), frame_id=frame),
                 wrench=W(force=V(*map(float, force)), torque=V(*map(float, torque))))
    return bytes(TYPESTORE.serialize_cdr(msg, Wrench.__msgtype__))


def float64_cdr(value):
    F = TYPESTORE.types["std_msgs/msg/Float64"]
    return bytes(TYPESTORE.serialize_cdr(F(data=float(value)), F.__msgtype__))


def foreign_histories(n=3000, seed=11):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 200.0
    force = np.stack([300 * np.sin(2 * np.pi * 0.7 * t) + 40 * rng.standard_normal(n),
                      50 * rng.standard_normal(n), 9000 + 1500 * np.sin(2 * np.pi * 1.3 * t)], axis=1)
    torque = np.stack([800 * np.cos(2 * np.pi * 0.4 * t), 200 * rng.standard_normal(n), 5 * np.ones(n)], axis=1)
    return t, force, torque


def write_foreign_bag(path, t, force, torque, *, nan_at=None, empty_topic=False, scalar=None):
    with BagWriter(path) as writer:
        writer.add_topic("/arm/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped")
        if empty_topic:
            writer.add_topic("/arm/other/wrench", "geometry_msgs/msg/WrenchStamped")
        if scalar is not None:
            writer.add_topic("/arm/pressure", "std_msgs/msg/Float64")
        for k in range(t.size):
            ns = int(round((t[k] + 100.0) * 1e9))
            f = force[k].copy()
            if nan_at is not None and k == nan_at:
                f[2] = np.nan
            writer.write("/arm/ft_sensor/wrench", wrench_cdr(ns, f, torque[k]), ns)
            if scalar is not None:
                writer.write("/arm/pressure", float64_cdr(scalar[k]), ns)
    return path


@pytest.fixture(scope="module")
def foreign(tmp_path_factory):
    t, force, torque = foreign_histories()
    bag = write_foreign_bag(tmp_path_factory.mktemp("bag") / "foreign.mcap", t, force, torque,
                            scalar=1e5 + 3e4 * np.sin(2 * np.pi * 0.9 * t))
    return bag, force, torque


def test_foreign_wrench_bag_del_equals_an_independent_count(foreign, tmp_path):
    bag, force, torque = foreign
    out = tmp_path / "fat"
    assert cli_main(["fatigue", str(bag), "--out", str(out), "--no-plots"]) == 0
    result = json.loads((out / "fatigue.json").read_text())
    assert result["schema"] == "crane_twin.fatigue/1"
    signals = result["signals"]
    key = "/arm/ft_sensor/wrench/wrench.force.z"
    assert signals[key]["unit"] == "N" and signals[key]["samples"] == force.shape[0]
    for m in ("3", "5"):
        assert signals[key]["del"][m] == pytest.approx(reference_del(force[:, 2], float(m)), rel=0.01)
    norm = signals["/arm/ft_sensor/wrench/wrench.force.norm"]
    assert norm["del"]["3"] == pytest.approx(reference_del(np.linalg.norm(force, axis=1), 3.0), rel=0.01)
    bending = signals["/arm/ft_sensor/wrench/wrench.torque.bending"]
    assert bending["unit"] == "N*m"
    assert bending["range_max"] == pytest.approx(max(s for s, _ in rainflow.count_cycles(np.hypot(*torque[:, :2].T))))
    assert "/arm/pressure/data" not in signals  # WrenchStamped topics are the default


def test_picked_scalar_field_and_html_with_plots(foreign, tmp_path):
    bag, _force, _torque = foreign
    out = tmp_path / "fat"
    assert cli_main(["fatigue", str(bag), "--out", str(out), "--topic", "p=/arm/pressure",
                     "--topic", "fz=/arm/ft_sensor/wrench:wrench.force.z", "--slopes", "4",
                     "--reference-range", "*/data=6e4", "--n-ref", "1e6"]) == 0
    result = json.loads((out / "fatigue.json").read_text())
    assert set(result["signals"]) == {"/arm/pressure/data", "/arm/ft_sensor/wrench/wrench.force.z"}
    p = result["signals"]["/arm/pressure/data"]
    assert p["name"] == "p" and list(p["del"]) == ["4"] and result["n_ref"] == 1e6
    assert p["stress_history"]["s"]["4"] == pytest.approx((p["del"]["4"] / 6e4) ** 4, rel=1e-12)
    assert result["signals"]["/arm/ft_sensor/wrench/wrench.force.z"]["stress_history"] is None
    page = (out / "fatigue.html").read_text()
    assert page.count("data:image/png;base64,") == 4 and "src='spectrum" not in page
    assert "DEL_4" in (out / "fatigue.md").read_text()


def _refused(capsys, argv, out, needle):
    # --overwrite: the folder holds the user's keep.txt, which the bad input must leave alone
    code = cli_main([*argv, "--overwrite"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and needle in err, err
    assert (out / "keep.txt").read_text() == "mine"  # what the user had stays


@pytest.mark.parametrize("extra, needle", [
    (["--slopes", "0"], "--slopes"),
    (["--slopes", "3,-5"], "--slopes"),
    (["--slopes", "x"], "--slopes"),
    (["--topic", "a=/arm/ft_sensor/wrench:wrench.force.w"], "no field 'wrench.force.w'"),
    (["--topic", "a=/arm/nothing"], "no such topic"),
    (["--topic", "a=/arm/other/wrench"], "no load messages"),
    (["--reference-range", "-3"], "--reference-range"),
])
def test_bad_options_and_fields_are_one_line_exit_2(tmp_path, capsys, extra, needle):
    t, force, torque = foreign_histories(400)
    bag = write_foreign_bag(tmp_path / "b.mcap", t, force, torque, empty_topic=True)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    _refused(capsys, ["fatigue", str(bag), "--out", str(out), *extra], out, needle)


def test_non_finite_and_too_short_records_are_refused(tmp_path, capsys):
    t, force, torque = foreign_histories(400)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    bag = write_foreign_bag(tmp_path / "nan.mcap", t, force, torque, nan_at=17)
    _refused(capsys, ["fatigue", str(bag), "--out", str(out)], out, "not finite")
    short = write_foreign_bag(tmp_path / "short.mcap", t[:2], force[:2], torque[:2])
    _refused(capsys, ["fatigue", str(short), "--out", str(out), "--topic", "z=/arm/ft_sensor/wrench:wrench.force.z"],
             out, "no load cycle")


def test_a_bag_without_load_topics_is_refused(tmp_path, capsys):
    bag = tmp_path / "imu.mcap"
    with BagWriter(bag) as writer:
        writer.add_topic("/imu", "geometry_msgs/msg/Vector3Stamped")
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    _refused(capsys, ["fatigue", str(bag), "--out", str(out)], out, "holds no load topic")


def vector3_cdr(stamp_ns, v):
    V3S = TYPESTORE.types["geometry_msgs/msg/Vector3Stamped"]
    H = TYPESTORE.types["std_msgs/msg/Header"]
    T = TYPESTORE.types["builtin_interfaces/msg/Time"]
    V = TYPESTORE.types["geometry_msgs/msg/Vector3"]
    msg = V3S(header=H(stamp=T(sec=stamp_ns // 10 ** 9, nanosec=stamp_ns % 10 ** 9), frame_id="s"), vector=V(*v))
    return bytes(TYPESTORE.serialize_cdr(msg, V3S.__msgtype__))


def test_analyze_of_a_bag_with_load_topics_has_the_fatigue_section(tmp_path):
    t, force, torque = foreign_histories(4000)
    bag = tmp_path / "run.mcap"
    with BagWriter(bag) as writer:
        writer.add_topic("/acc", "geometry_msgs/msg/Vector3Stamped")
        writer.add_topic("/crane/loads/psi_c2", "geometry_msgs/msg/WrenchStamped")
        for k in range(5 * t.size):  # accelerations at 1 kHz, the wrench at 200 Hz
            ns = 1_000_000_000 + 1_000_000 * k
            writer.write("/acc", vector3_cdr(ns, (0.3 * math.sin(8e-3 * k), 0.0, 0.5 * math.sin(25e-3 * k))), ns)
            if k % 5 == 0:
                writer.write("/crane/loads/psi_c2", wrench_cdr(ns, force[k // 5], torque[k // 5], "crane/boom"), ns)
    out = tmp_path / "rep"
    assert cli_main(["analyze", str(bag), "--out", str(out), "--topic", "seat=/acc", "--no-plots"]) == 0
    report = json.loads((out / "report.json").read_text())
    fatigue = json.loads((out / "fatigue.json").read_text())
    assert report["fatigue"] == fatigue and fatigue["schema"] == "crane_twin.fatigue/1"
    entry = fatigue["signals"]["/crane/loads/psi_c2/wrench.force.norm"]
    assert entry["frame"] == "crane/boom"
    assert entry["del"]["3"] == pytest.approx(reference_del(np.linalg.norm(force, axis=1), 3.0), rel=0.01)
    assert "Fatigue of the load topics" in (out / "report.md").read_text()
    assert "Fatigue of the load topics" in (out / "report.html").read_text()


def test_a_simulate_folder_reads_as_the_run_topics(tmp_path):
    """The folder's arrays as /crane/loads/<joint> WrenchStamped: same keys, same figures."""
    t, force, torque = foreign_histories(600)
    folder = tmp_path / "sim"
    folder.mkdir()
    rf = np.repeat(force[:, None, :], 7, axis=1)
    rm = np.repeat(torque[:, None, :], 7, axis=1)
    np.savez(folder / "timeseries.npz", reaction_force=rf, reaction_moment=rm,
             loads_time_ns=(np.arange(600) + 1) * 5_000_000)
    out = tmp_path / "fat"
    assert cli_main(["fatigue", str(folder), "--out", str(out), "--no-plots"]) == 0
    result = json.loads((out / "fatigue.json").read_text())
    assert result["source"]["kind"] == "simulate"
    entry = result["signals"]["/crane/loads/psi_c7/wrench.force.x"]
    assert entry["frame"] == "crane/grapple" and entry["duration_s"] == pytest.approx(599 * 0.005)
    assert entry["del"]["5"] == pytest.approx(reference_del(force[:, 0], 5.0), rel=1e-9)


def joint_state_cdr(stamp_ns, names, effort):
    JS = TYPESTORE.types["sensor_msgs/msg/JointState"]
    H = TYPESTORE.types["std_msgs/msg/Header"]
    T = TYPESTORE.types["builtin_interfaces/msg/Time"]
    n = len(names)
    msg = JS(header=H(stamp=T(sec=stamp_ns // 10 ** 9, nanosec=stamp_ns % 10 ** 9), frame_id=""), name=list(names),
             position=np.zeros(n), velocity=np.zeros(0), effort=np.asarray(effort, float))
    return bytes(TYPESTORE.serialize_cdr(msg, JS.__msgtype__))


def test_joint_state_efforts_are_the_fallback_and_constant_ones_left_out(tmp_path):
    t, force, _torque = foreign_histories(1500)
    bag = tmp_path / "js.mcap"
    with BagWriter(bag) as writer:
        writer.add_topic("/arm/joint_states", "sensor_msgs/msg/JointState")
        for k in range(t.size):
            ns = int(round((t[k] + 5.0) * 1e9))
            writer.write("/arm/joint_states", joint_state_cdr(ns, ["lift", "idle"], [force[k, 2], 0.0]), ns)
    out = tmp_path / "fat"
    assert cli_main(["fatigue", str(bag), "--out", str(out), "--no-plots"]) == 0
    result = json.loads((out / "fatigue.json").read_text())
    assert list(result["signals"]) == ["/arm/joint_states/effort.lift"]
    assert any("effort.idle: no load cycle" in n for n in result["notes"])
    entry = result["signals"]["/arm/joint_states/effort.lift"]
    assert entry["unit"] == "N*m | N" and entry["time_base"] == "header stamps"
    assert entry["del"]["3"] == pytest.approx(reference_del(force[:, 2], 3.0), rel=1e-9)
