"""TwinStream at the node's fixed block size: simulate's streams exactly, and blocks
already returned stay as they were while the next ones are computed."""
import copy

import numpy as np

from crane_twin.model.simulator import simulate
from crane_twin.runtime.pipeline import TwinStream

CASE = "D1-F2-d20-F"
FIELDS = ("accel_time_ns", "joint_time_ns", "q", "qd", "effort", "loads_time_ns", "force", "moment")
PER_LOCATION = ("acceleration", "angular_velocity", "orientation")


def stream(params):
    s = TwinStream(params, CASE)
    cyc = s.sim.trajectory
    s.replace(0, cyc.times_ns, cyc.positions, cyc.velocities, cyc.accelerations)
    return s


def joined(blocks, name, loc=None):
    return np.concatenate([getattr(b, name) if loc is None else getattr(b, name)[loc] for b in blocks])


def test_fixed_blocks_equal_simulate_and_earlier_blocks_stay_intact(params):
    duration = 0.3
    ref = simulate(params, CASE, duration_s=duration)
    s = stream(params)
    blocks, kept = [], []
    for _ in range(int(round(duration * 1e4)) // 40):
        blocks.append(s.advance(40))
        kept.append(copy.deepcopy(blocks[-1]))  # what the block held when it was returned
    for b, k in zip(blocks, kept):
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(b, name), getattr(k, name))
        for name in PER_LOCATION:
            for loc in ref.acceleration:
                np.testing.assert_array_equal(getattr(b, name)[loc], getattr(k, name)[loc])
    np.testing.assert_array_equal(joined(blocks, "accel_time_ns"), ref.accel_time_ns)
    np.testing.assert_array_equal(joined(blocks, "joint_time_ns"), ref.joint_time_ns)
    np.testing.assert_array_equal(joined(blocks, "q"), ref.q)
    np.testing.assert_array_equal(joined(blocks, "qd"), ref.qd)
    np.testing.assert_array_equal(joined(blocks, "effort")[:, [6, 7, 8, 9, 12]], ref.drive_effort)
    # the loads stream: simulate's joint reactions, sample for sample
    np.testing.assert_array_equal(joined(blocks, "loads_time_ns"), ref.loads_time_ns)
    np.testing.assert_array_equal(joined(blocks, "force"), ref.reaction_force)
    np.testing.assert_array_equal(joined(blocks, "moment"), ref.reaction_moment)
    assert ref.loads_time_ns.size == int(round(duration * ref.loads_rate_hz))
    for name in PER_LOCATION:
        for loc in ref.acceleration:
            np.testing.assert_array_equal(joined(blocks, name, loc), getattr(ref, name)[loc])


def test_block_sizes_may_change_and_be_zero(params):
    a, b = stream(params), stream(params)
    fixed = [a.advance(40) for _ in range(25)]
    mixed = [b.advance(n) for n in (40, 40, 0, 40, 7, 33, 40, 40, 0, 80, 40, 40, 40, 40, 40, 40, 40, 40, 40, 40,
                                    40, 40, 40, 40, 40, 40, 40)]
    assert a.time_ns == b.time_ns == 25 * 40 * 100_000
    for name in FIELDS:
        np.testing.assert_array_equal(joined(fixed, name), joined(mixed, name))
    for name in PER_LOCATION:
        for loc in a.locations:
            np.testing.assert_array_equal(joined(fixed, name, loc), joined(mixed, name, loc))
