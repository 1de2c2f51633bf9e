"""The compiled setpoint evaluation equals the numpy formulation bit for bit."""
import numpy as np

from crane_twin.cycle import DRIVE_NAMES, operating_cycle
from crane_twin.model.parameters import load_parameters
from crane_twin.setpoints import SetpointInterpolator, quintic_hermite

NS = 1_000_000_000


def numpy_evaluate(interp, t_ns):
    """The interpolator's evaluation as it was written in numpy (masks + quintic_hermite)."""
    kt, kp, kv, ka = interp.knots
    t_ns = np.asarray(t_ns, dtype=np.int64).reshape(-1)
    n = kp.shape[1]
    pos, vel, acc = (np.empty((t_ns.size, n)) for _ in range(3))
    before = t_ns <= kt[0]
    after = t_ns >= kt[-1]
    pos[before], vel[before], acc[before] = kp[0], 0.0, 0.0
    pos[after], vel[after], acc[after] = kp[-1], 0.0, 0.0
    if kt.size > 1:
        inside = ~(before | after)
        idx = np.searchsorted(kt, t_ns[inside], side="right") - 1
        t0, t1 = kt[idx], kt[idx + 1]
        h = ((t1 - t0) * 1e-9)[:, None]
        tau = ((t_ns[inside] - t0) * 1e-9)[:, None]
        p, v, a = quintic_hermite(0.0, h, kp[idx], kv[idx], ka[idx], kp[idx + 1], kv[idx + 1], ka[idx + 1], tau)
        pos[inside], vel[inside], acc[inside] = p, v, a
        exact = t_ns == kt[0]
        pos[exact], vel[exact], acc[exact] = kp[0], kv[0], ka[0]
        exact_end = t_ns == kt[-1]
        pos[exact_end], vel[exact_end], acc[exact_end] = kp[-1], kv[-1], ka[-1]
    return pos, vel, acc


def assert_same(interp, t):
    pos, vel = interp.sample(t)
    acc = interp.sample_acceleration(t)
    ref = numpy_evaluate(interp, t)
    for got, want in zip((pos, vel, acc), ref):
        np.testing.assert_array_equal(got, want)


def test_random_knots_at_knots_between_and_outside():
    rng = np.random.default_rng(11)
    interp = SetpointInterpolator(["a", "b", "c"], [0.1, -0.2, 0.3])
    times = np.cumsum(rng.integers(1, 2 * NS, 9)).astype(np.int64)
    interp.replace(0, times, rng.standard_normal((9, 3)), rng.standard_normal((9, 3)), rng.standard_normal((9, 3)))
    kt = interp.knots[0]
    t = np.concatenate([kt, kt - 1, kt + 1, [-NS, kt[-1] + NS],
                        rng.integers(kt[0] - NS, kt[-1] + NS, 2000)]).astype(np.int64)
    rng.shuffle(t)
    assert_same(interp, t)


def test_hold_and_a_single_new_knot():
    interp = SetpointInterpolator(["a", "b"], [0.5, -1.0])
    t = np.array([-5, 0, 7, 10 * NS], dtype=np.int64)
    assert_same(interp, t)
    interp.replace(NS, np.array([NS], dtype=np.int64), [[1.0, 2.0]], [[0.5, 0.1]], [[0.2, 0.3]])
    assert_same(interp, np.array([0, NS - 1, NS, NS + 1], dtype=np.int64))
    assert_same(interp, np.empty(0, dtype=np.int64))


def test_the_cycle_at_the_simulators_half_steps():
    params = load_parameters()
    cyc = operating_cycle("D1-F2-d20-F", params)
    interp = cyc.interpolator()
    assert interp.joint_names == tuple(DRIVE_NAMES)
    assert_same(interp, 50_000 * np.arange(2 * 140_000 + 1, dtype=np.int64))
