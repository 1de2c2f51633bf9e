"""Whole-cycle runs: every case finite, runs bit-identical, block sizes irrelevant.

All 24 cases run the full 15 s cycle (marked slow; about 50 s on this
machine). Set CRANE_TWIN_CASES=quick to run a representative four.
"""
import os

import numpy as np
import pytest

from crane_twin.cases import CASE_NAMES
from crane_twin.model import LOCATIONS, Simulator, simulate

QUICK = ("D1-F2-d20-F", "D0-F1-d0-E", "D1-F1-d10-F", "D0-F2-d20-E")
CASES = QUICK if os.environ.get("CRANE_TWIN_CASES") == "quick" else CASE_NAMES


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_full_cycle_is_finite(params, case):
    result = simulate(params, case, duration_s=15.0)
    for name, array in result.arrays().items():
        assert np.all(np.isfinite(array)), name
    assert result.q.shape == (1500, 19)
    assert result.acceleration["seat"].shape == (15000, 3)
    # the cycle really happened: the column slewed half a turn (forward or back)
    assert abs(result.q[-1, 6] - result.q[0, 6]) == pytest.approx(np.pi, abs=0.05)
    # the friction-reaction loop converged every time
    assert result.stats["friction_loop_max_relative_change"] <= 1e-6
    assert result.stats["friction_loop_max_iterations"] < 20


def run_blocks(params, case, sizes):
    sim = Simulator(params, case)
    interp = sim.trajectory.interpolator()
    out = []
    for n in sizes:
        t = sim.time_ns + 50_000 * np.arange(2 * n + 1, dtype=np.int64)
        pos, vel = interp.sample(t)
        out.append(sim.advance(pos, vel))
    return out


def stack(blocks, field):
    return np.concatenate([getattr(b, field) for b in blocks])


def test_runs_are_bit_identical_and_block_independent(params):
    # 2.0 .. 2.6 s: the lift starts, friction switches from stick to slip
    sizes_a = [20000, 6000]
    sizes_b = [20000, 1, 999, 3000, 2000]
    a = run_blocks(params, "D1-F2-d20-F", sizes_a)
    b = run_blocks(params, "D1-F2-d20-F", sizes_a)
    c = run_blocks(params, "D1-F2-d20-F", sizes_b)
    for field in ("q", "qd", "friction", "friction_coefficient", "reaction_force", "drive_effort"):
        np.testing.assert_array_equal(stack(a, field), stack(b, field))
        np.testing.assert_array_equal(stack(a, field), stack(c, field))
    for loc in LOCATIONS:
        np.testing.assert_array_equal(np.concatenate([x.acceleration[loc] for x in a]),
                                      np.concatenate([x.acceleration[loc] for x in c]))
    assert np.abs(stack(a, "qd")[-1, 8]) > 1e-3  # the jib is moving


def test_step_block_layout(params):
    (block,) = run_blocks(params, "D1-F1-d0-F", [10])
    assert block.time_ns.tolist() == [100_000 * k for k in range(1, 11)]
    assert block.reaction_force.shape == (10, 7, 3)
    for loc in LOCATIONS:
        quat = block.orientation[loc]
        np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, rtol=1e-12)
