"""Quintic Hermite setpoints and ros2_control-style trajectory replacement."""
import numpy as np
import pytest

from crane_twin.setpoints import SetpointInterpolator, quintic_hermite

NS = 1_000_000_000


def test_quintic_hermite_reproduces_a_quintic():
    rng = np.random.default_rng(4)
    c = rng.standard_normal(6)
    p = np.polynomial.Polynomial(c)
    t0, t1 = 0.3, 1.7
    t = np.linspace(t0, t1, 101)
    pos, vel, acc = quintic_hermite(t0, t1, p(t0), p.deriv()(t0), p.deriv(2)(t0), p(t1), p.deriv()(t1), p.deriv(2)(t1), t)
    np.testing.assert_allclose(pos, p(t), atol=1e-12)
    np.testing.assert_allclose(vel, p.deriv()(t), atol=1e-11)
    np.testing.assert_allclose(acc, p.deriv(2)(t), atol=1e-10)


def test_hold_without_trajectory():
    interp = SetpointInterpolator(["a", "b"], [0.5, -1.0])
    pos, vel = interp.sample(np.array([0, 10 * NS], dtype=np.int64))
    np.testing.assert_array_equal(pos, [[0.5, -1.0], [0.5, -1.0]])
    np.testing.assert_array_equal(vel, 0.0)


def test_knots_are_hit_and_end_is_held():
    interp = SetpointInterpolator(["a"], [0.0])
    times = np.array([0, NS, 3 * NS], dtype=np.int64)
    interp.replace(0, times, [[0.0], [1.0], [2.0]], [[0.0], [0.5], [0.0]], [[0.0], [0.0], [0.0]])
    pos, vel = interp.sample(np.array([0, NS, 3 * NS, 5 * NS], dtype=np.int64))
    np.testing.assert_allclose(pos[:, 0], [0.0, 1.0, 2.0, 2.0], atol=1e-15)
    np.testing.assert_allclose(vel[:, 0], [0.0, 0.5, 0.0, 0.0], atol=1e-15)


def test_replace_starts_from_current_setpoint():
    interp = SetpointInterpolator(["a"], [0.0])
    interp.replace(0, np.array([0, 2 * NS], dtype=np.int64), [[0.0], [1.0]])
    before = interp.sample(np.array([NS // 2], dtype=np.int64))
    p_mid, v_mid = interp.sample(np.array([NS], dtype=np.int64))
    interp.replace(NS, np.array([3 * NS], dtype=np.int64), [[-1.0]])
    # unchanged before start_ns, continuous (position and velocity) at start_ns
    np.testing.assert_array_equal(interp.sample(np.array([NS // 2], dtype=np.int64))[0], before[0])
    p, v = interp.sample(np.array([NS], dtype=np.int64))
    np.testing.assert_allclose(p, p_mid, atol=1e-15)
    np.testing.assert_allclose(v, v_mid, atol=1e-15)
    assert interp.sample(np.array([3 * NS], dtype=np.int64))[0][0, 0] == -1.0
    # the old trajectory's end (t = 2 s) is gone
    assert interp.sample(np.array([2 * NS], dtype=np.int64))[0][0, 0] < 1.0


def test_acceleration_continuous_across_knots():
    interp = SetpointInterpolator(["a"], [0.0])
    interp.replace(0, np.array([0, NS, 2 * NS], dtype=np.int64), [[0.0], [1.0], [0.0]], [[0.0], [0.3], [0.0]],
                   [[0.0], [-2.0], [0.0]])
    eps = 1000  # 1 µs
    a = interp.sample_acceleration(np.array([NS - eps, NS + eps], dtype=np.int64))
    assert abs(a[0, 0] - a[1, 0]) < 1e-3


def test_rejects_bad_knots():
    interp = SetpointInterpolator(["a"], [0.0])
    with pytest.raises(ValueError):
        interp.replace(0, np.array([NS, NS], dtype=np.int64), [[0.0], [1.0]])
    with pytest.raises(ValueError):
        interp.replace(0, np.array([NS], dtype=np.int64), [[np.nan]])
