"""The design layer's inputs: SPEC grammar, paths and variants, grid and Latin hypercube (no simulation)."""
import numpy as np
import pytest

from crane_twin.design.designs import check_option, design_points, grid, latin_hypercube
from crane_twin.design.record import VariantTask, evaluate_variant, task_key
from crane_twin.design.specs import parse_spec
from crane_twin.design.variants import apply_assignments, check_path, parse_vary, resolve_variant, variant_case
from crane_twin.errors import ConfigError
from crane_twin.model.parameters import load_parameters


def test_spec_forms():
    assert parse_spec("4e3,9e3,16e3").grid() == [4e3, 9e3, 16e3]
    assert parse_spec("4e3:16e3:7").grid() == [4e3, 6e3, 8e3, 10e3, 12e3, 14e3, 16e3]
    log = parse_spec("1e3:1e5:3:log").grid()
    assert log[0] == 1e3 and log[2] == 1e5 and log[1] == pytest.approx(1e4, rel=1e-12)
    assert parse_spec("x0.5,x1,x2").grid() == ["x0.5", "x1", "x2"]
    assert parse_spec("x0.5:x2:4").grid() == ["x0.5", "x1", "x1.5", "x2"]
    assert parse_spec("3:3:1").grid() == [3.0]


@pytest.mark.parametrize("text, words", [
    ("", "empty"), ("a,b", "not a number"), ("1,,2", "empty entry"), ("3:1:4", "LOW 3 > HIGH 1"),
    ("1:2:0", "count must be"), ("1:2:2.5", "not an integer"), ("0:1:3:log", "LOW > 0"),
    ("1,x2", "mixes values and factors"), ("1:2:3:4", "LOW:HIGH[:N][:log]"), ("inf,1", "not finite"),
])
def test_spec_errors_name_the_problem(text, words):
    with pytest.raises(ConfigError, match=words.replace("[", r"\[").replace("]", r"\]")):
        parse_spec(text)


def test_range_needs_count_on_a_grid_only():
    spec = parse_spec("1:2")
    with pytest.raises(ConfigError, match="needs a count"):
        spec.grid()
    assert 1.0 <= spec.sample(0.3) <= 2.0


def test_unknown_path_lists_the_nearest():
    with pytest.raises(ConfigError, match=r"nearest valid paths: seat\.support_stiffness"):
        check_path("seat.suport_stiffness")
    with pytest.raises(ConfigError, match=r"cycle\.slew_mid_velocity"):
        check_path("cycle.slew_mid_velocty")
    with pytest.raises(ConfigError, match=r"index 3 out of range .* \(0 to 2"):
        check_path("seat.support_stiffness[3]")
    # a choice leaf is varied over its choices (as a case axis), with no index
    assert check_path("friction.reading").is_choice
    with pytest.raises(ConfigError, match="takes no index"):
        check_path("friction.reading[0]")
    with pytest.raises(ConfigError, match="allowed: force, coefficient"):
        parse_vary("friction.reading=torque")
    assert check_path("seat.inertia[0,1]").path == "seat.inertia[0][1]"


def test_whole_array_takes_factors_not_values():
    with pytest.raises(ConfigError, match=r"array of shape \(3,\)"):
        parse_vary("seat.support_stiffness=1e3,2e3")
    axis = parse_vary("seat.support_stiffness=x0.5,x2")
    assert axis.column == "seat.support_stiffness (x)"


def test_assignments_change_only_their_target(params):
    raw = apply_assignments(params.raw, {"seat.support_stiffness[2]": 4e3, "seat.support_damping": "x0.5",
                                         "cycle.slew_mid_velocity": "x2", "case.friction": 1})
    assert raw["seat"]["support_stiffness"]["value"] == [1e3, 1e3, 4e3]
    assert raw["seat"]["support_damping"]["value"] == [20.0, 20.0, 60.0]
    assert raw["cycle"]["slew_mid_velocity"]["value"] == pytest.approx(1.1, rel=1e-15)
    assert params.raw["seat"]["support_stiffness"]["value"] == [1e3, 1e3, 9e3]  # base untouched
    resolved = resolve_variant(params, {"seat.support_stiffness[2]": 4e3})
    assert resolved["seat"]["support_stiffness"][2] == 4e3
    with pytest.raises(ConfigError, match="strictly increasing"):
        resolve_variant(params, {"cycle.slew_times[1]": 1.0})


def test_case_axes(params):
    assert variant_case("D1-F2-d20-F", {"case.friction": 1, "case.load": "E"}).name == "D1-F1-d20-E"
    assert variant_case("D1-F2-d20-F", {"case.damping": 0, "case.offset": 10}).name == "D0-F2-d10-F"
    assert parse_vary("case.load=F,E").grid() == ["F", "E"]
    with pytest.raises(ConfigError, match="values: 1, 2"):
        parse_vary("case.friction=1,3")


def test_invalid_variant_is_a_row_not_an_error(params):
    task = VariantTask(params.raw, {"seat.mass": -1.0}, "D1-F2-d20-F", 2.0)
    row = evaluate_variant(task)
    assert row["status"] == "invalid"
    assert "seat.mass: out of range" in row["reason"]
    assert row["sv_rms"] is None and row["seat.mass"] == -1.0 and row["key"] == task_key(task)


def test_key_is_content():
    base = load_parameters().raw
    a = VariantTask(base, {"seat.support_stiffness[2]": 4e3}, "D1-F2-d20-F", 2.0)
    half = VariantTask(base, {"seat.support_stiffness[2]": "x0.5"}, "D1-F2-d20-F", 2.0)
    c = VariantTask(base, {"case.friction": 2}, "D1-F1-d20-F", 2.0)  # the same case as the base's
    assert task_key(VariantTask(base, {}, "D1-F2-d20-F", 2.0)) == task_key(c)
    assert task_key(a) != task_key(VariantTask(base, {}, "D1-F2-d20-F", 2.0))
    assert task_key(a) != task_key(VariantTask(base, {"seat.support_stiffness[2]": 4e3}, "D1-F2-d20-F", 3.0))
    assert task_key(half) == task_key(VariantTask(base, {"seat.support_stiffness[2]": 4.5e3}, "D1-F2-d20-F", 2.0))


def test_grid_is_every_combination():
    axes = [parse_vary("seat.mass=100,110"), parse_vary("case.friction=1,2"), parse_vary("seat.com[2]=0.1:0.3:3")]
    points = grid(axes)
    assert len(points) == 12
    assert points[0] == {"seat.mass": 100.0, "case.friction": 1, "seat.com[2]": 0.1}
    assert points[-1] == {"seat.mass": 110.0, "case.friction": 2, "seat.com[2]": 0.3}
    assert len({tuple(p.values()) for p in points}) == 12
    with pytest.raises(ConfigError, match="more than once"):
        grid([parse_vary("seat.mass=1,2"), parse_vary("seat.mass=3")])


def test_latin_hypercube_is_seeded_and_stratified():
    axes = [parse_vary("seat.support_stiffness[2]=4e3:16e3"), parse_vary("seat.support_damping[2]=10:1000:log"),
            parse_vary("case.offset=0,10,20")]
    n = 12
    a = latin_hypercube(axes, n, seed=7)
    assert a == latin_hypercube(axes, n, seed=7)
    assert a != latin_hypercube(axes, n, seed=8)
    k = np.array([p["seat.support_stiffness[2]"] for p in a])
    assert sorted(np.floor((k - 4e3) / 12e3 * n).astype(int)) == list(range(n))  # one sample per stratum
    d = np.log(np.array([p["seat.support_damping[2]"] for p in a]))
    assert sorted(np.floor((d - np.log(10)) / (np.log(1000) - np.log(10)) * n).astype(int)) == list(range(n))
    offsets = [p["case.offset"] for p in a]
    assert all(offsets.count(v) == 4 for v in (0, 10, 20))  # 12 strata over 3 entries


def test_design_options():
    axes = [parse_vary("seat.mass=100,110")]
    with pytest.raises(ConfigError, match="--samples .* from 1 to"):
        design_points(axes, "lhs", 0)
    with pytest.raises(ConfigError, match="needs --samples"):
        design_points(axes, "lhs", None)
    with pytest.raises(ConfigError, match="--samples is for --design lhs"):
        design_points(axes, "grid", 5)
    with pytest.raises(ConfigError, match="choose one of: grid"):
        design_points(axes, "sobol")
    with pytest.raises(ConfigError, match="--jobs .* an integer"):
        check_option("jobs", "1.5")
    assert check_option("duration", "2") == 2.0


def test_store_round_trip_and_what_counts_as_done(tmp_path):
    from crane_twin.design.store import ResultStore, StoreError

    store = ResultStore(tmp_path)
    store.add({"key": "a", "status": "ok", "sv_rms": 0.1, "converged": None})
    store.add({"key": "b", "status": "invalid", "reason": "seat.mass: out of range", "converged": None})
    store.add({"key": "c", "status": "ok", "sv_rms": 0.2, "converged": False, "convergence_index": "sv_rms"})
    again = ResultStore(tmp_path)
    assert again.rows == store.rows
    assert again.missing(["a", "b", "c", "d", "a"]) == ["d"]
    # asking for the convergence check: an ok row without one runs again, an invalid row does not
    assert again.missing(["a", "b", "c", "d"], need_convergence=True) == ["a", "d"]
    header, *lines = (tmp_path / "results.csv").read_text().splitlines()
    assert header == "key,status,sv_rms,converged,reason,convergence_index"
    assert lines[2] == "c,ok,0.2,false,,sv_rms"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left
    (tmp_path / "results.json").write_text("{not json")
    with pytest.raises(StoreError, match="cannot be read as results"):
        ResultStore(tmp_path)
