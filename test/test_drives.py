"""Drive functions: the jerk-limited S-curve and the time scaling of a motion, as the
setpoints give them, their validation, and their use as sweep axes."""
import math

import numpy as np
import pytest

from crane_twin.cycle import operating_cycle
from crane_twin.design.optimize import parse_bound
from crane_twin.design.variants import parse_vary, resolve_variant
from crane_twin.drives import s_curve_knots, s_curve_min_jerk
from crane_twin.errors import ConfigError
from crane_twin.model.parameters import load_parameters

CASE = "D1-F2-d20-F"
SLEW = 0  # column of the slew among DRIVE_NAMES


@pytest.fixture(scope="module")
def params():
    return load_parameters()


def slew_setpoints(params, dt=1e-4):
    interp = operating_cycle(CASE, params).interpolator()
    t = np.arange(0.0, 13.0, dt)
    t_ns = np.rint(t * 1e9).astype(np.int64)
    pos, vel = interp.sample(t_ns)
    return t, pos[:, SLEW], vel[:, SLEW], interp.sample_acceleration(t_ns)[:, SLEW]


@pytest.mark.parametrize("jerk", [0.3, 0.6, 5.0])
def test_s_curve_setpoints_have_the_closed_form_extremes(params, jerk):
    p = resolve_variant(params, {"cycle.profile.slew.shape": "s_curve", "cycle.profile.slew.jerk": jerk})
    t, pos, vel, acc = slew_setpoints(p)
    (t0, _, t1), (p0, p1) = p["cycle"]["slew_times"], p["cycle"]["slew"]
    T, D = t1 - t0, p1 - p0
    tj = T / 4 - math.sqrt(T * T / 16 - 2 * D / (jerk * T))
    assert pos[t <= t0] == pytest.approx(p0) and pos[t >= t1] == pytest.approx(p1, abs=1e-12)
    assert vel.max() == pytest.approx(2 * D / T, rel=1e-7)  # triangular velocity, no cruise
    # the smallest peak the jerk allows (1e-5: knot times are whole ns, which the peak of a
    # near-triangular acceleration feels)
    assert acc.max() == pytest.approx(jerk * tj, rel=1e-5)
    jerk_seen = np.abs(np.diff(acc)).max() / 1e-4
    assert jerk_seen <= jerk * (1 + 1e-6) and jerk_seen > 0.9 * jerk
    assert np.interp(0.5 * (t0 + t1), t, pos) == pytest.approx(0.5 * (p0 + p1), abs=1e-9)  # symmetric


def test_s_curve_knots_integrate_their_constant_jerks():
    knots = s_curve_knots(1.0, 4.0, 2.0, -1.0, 2.0)
    for (ta, pa, va, aa), (tb, pb, vb, ab) in zip(knots, knots[1:]):
        d = tb - ta
        j = (ab - aa) / d
        assert pa + va * d + aa * d * d / 2 + j * d ** 3 / 6 == pytest.approx(pb, abs=1e-12)
        assert va + aa * d + j * d * d / 2 == pytest.approx(vb, abs=1e-12)
        assert abs(j) in (pytest.approx(0.0, abs=1e-9), pytest.approx(2.0))
    assert s_curve_min_jerk(3.0, 4.0) == pytest.approx(32 * 3 / 64)


def test_time_scale_stretches_the_motion_from_its_start(params):
    s = 1.25
    t, pos, vel, _ = slew_setpoints(params)
    ts, pos_s, vel_s, _ = slew_setpoints(resolve_variant(params, {"cycle.profile.slew.time_scale": s}))
    t0 = params["cycle"]["slew_times"][0]
    tau = np.linspace(0.0, 7.0, 57)
    np.testing.assert_allclose(np.interp(t0 + s * tau, ts, pos_s), np.interp(t0 + tau, t, pos), atol=1e-6)
    np.testing.assert_allclose(np.interp(t0 + s * tau, ts, vel_s), np.interp(t0 + tau, t, vel) / s, atol=1e-6)


@pytest.mark.parametrize("assignment, needle", [
    ({"cycle.profile.slew.shape": "s_curve", "cycle.profile.slew.jerk": 0.2}, "cycle.profile.slew.jerk: 0.2 is too low"),
    ({"cycle.profile.lower.time_scale": 1.3}, "every motion must end by cycle.end_time"),
    ({"cycle.profile.lift.time_scale": 3.0, "cycle.lower_times[0]": 6.0}, "lowering must start after the lift ends"),
    ({"cycle.profile.telescope.time_scale": 0.0}, "cycle.profile.telescope.time_scale: out of range"),
])
def test_bad_drive_functions_are_refused_naming_the_key(params, assignment, needle):
    with pytest.raises(ConfigError, match=needle):
        resolve_variant(params, assignment)


def test_shape_is_a_sweep_axis_of_its_choices_and_not_an_optimize_bound(params):
    axis = parse_vary("cycle.profile.slew.shape=s_curve,quintic")
    assert axis.grid() == ["s_curve", "quintic"] and axis.discrete
    with pytest.raises(ConfigError, match="not a choice of cycle.profile.slew.shape; allowed: quintic, s_curve"):
        parse_vary("cycle.profile.slew.shape=bezier")
    with pytest.raises(ConfigError, match="is a choice"):
        parse_bound("cycle.profile.slew.shape=quintic", params.raw)
    assert parse_bound("cycle.profile.slew.jerk=0.3:2", params.raw).high == 2.0
