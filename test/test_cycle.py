"""The operating cycle of sec. 3.1 as knots of a piecewise quintic."""
import numpy as np
import pytest

from crane_twin.cycle import DRIVE_NAMES, operating_cycle
from crane_twin.model import COORDINATE_NAMES

NS = 1_000_000_000


def sample(case, params, t_s):
    interp = operating_cycle(case, params).interpolator()
    t = np.rint(np.asarray(t_s) * NS).astype(np.int64)
    pos, vel = interp.sample(t)
    return pos, vel, interp.sample_acceleration(t)


def test_drive_names_are_coordinates():
    assert set(DRIVE_NAMES) <= set(COORDINATE_NAMES)
    assert "psi_c5" not in DRIVE_NAMES and "psi_c6" not in DRIVE_NAMES


def test_paper_milestones(params):
    idx = {name: k for k, name in enumerate(DRIVE_NAMES)}
    pos, vel, _ = sample("D1-F2-d20-F", params, [0.0, 1.99, 5.0, 9.0, 13.0])
    assert pos[2, idx["psi_c1"]] == pytest.approx(np.pi / 2)  # 90° at 5 s
    assert pos[3, idx["psi_c1"]] == pytest.approx(np.pi)  # 180° at the end of slewing
    assert pos[3, idx["z_c4"]] == pytest.approx(params["links"]["jib_length"])  # minimum length at 9 s
    np.testing.assert_array_equal(pos[0], pos[1])  # load resting until 2 s
    np.testing.assert_array_equal(vel[4], 0.0)  # at rest at 13 s
    jib = idx["psi_c3"]
    assert pos[4, jib] == pytest.approx(pos[0, jib])  # load lowered back by 13 s


def test_profiles_are_acceleration_continuous_and_slew_monotone(params):
    t = np.arange(0.0, 14.0, 1e-3)
    pos, vel, acc = sample("D1-F2-d20-F", params, t)
    # acceleration jumps between adjacent 1 ms samples stay small (no step in acceleration)
    assert np.abs(np.diff(acc, axis=0)).max() < 0.05
    # positions are the integral of velocities (consistent knots)
    np.testing.assert_allclose(np.cumsum(vel[:-1] + vel[1:], axis=0) * 0.5e-3, pos[1:] - pos[0], atol=1e-6)
    assert np.all(np.diff(pos[:, 0]) >= -1e-15)


def test_knots_reproduce_the_cycle_exactly(params):
    traj = operating_cycle("D1-F2-d20-F", params)
    assert traj.times_ns[0] == 0 and traj.times_ns[-1] == 13 * NS
    # each knot's own values come back from the interpolator
    pos, vel = traj.interpolator().sample(traj.times_ns)
    np.testing.assert_allclose(pos, traj.positions, atol=1e-15)
    np.testing.assert_allclose(vel, traj.velocities, atol=1e-15)


def test_empty_case_runs_the_cycle_in_reverse(params):
    t = np.arange(0.0, 13.0 + 1e-9, 0.01)
    pf, vf, af = sample("D1-F2-d0-F", params, t)
    pe, ve, ae = sample("D1-F2-d0-E", params, 13.0 - t)
    np.testing.assert_allclose(pe, pf, atol=1e-12)
    np.testing.assert_allclose(ve, -vf, atol=1e-12)
    np.testing.assert_allclose(ae, af, atol=1e-9)
