"""The compiled stream blocks (crane_twin/model/core/stream.hpp) against the numpy glue they replace.

The reference is what TwinStream did per block before: the kernel's per-step arrays
(``Simulator._advance_arrays``), gathered into each stream's channels and run through
:class:`crane_twin.model.decimation.Decimator`, orientation sampled at the Imu instants.
Every rate a node may take (a divisor of 10 kHz; 1 = no filter, 7 is not one but a design
the package does not ship) and seeded random block sizes, zero included: equal to the last bit.
"""
import numpy as np
import pytest

from crane_twin import kernels
from crane_twin.model.decimation import Decimator, antialias_design
from crane_twin.model.simulator import Simulator
from crane_twin.runtime.pipeline import TwinStream, effort_columns

CASE = "D1-F2-d20-F"


class NumpyGlue:
    """The streams of one block from the kernel's arrays, in numpy (TwinStream's former advance)."""

    def __init__(self, params, accel, joint, loads):
        self.sim = Simulator(params, CASE)
        self.accel = accel
        self.dec = (Decimator(accel, 24), Decimator(joint, 43), Decimator(loads, 42))
        self.steps = 0

    def advance(self, pos, vel):
        n = (pos.shape[0] - 1) // 2
        out = self.sim._advance_arrays(pos, vel)
        acc = self.dec[0].process(np.concatenate([out["o_acc"].reshape(n, 12), out["o_angvel"].reshape(n, 12)], 1))
        joint = self.dec[1].process(np.concatenate([out["o_q"], out["o_qd"], out["o_drv"]], 1))
        loads = self.dec[2].process(np.concatenate([out["o_rf"].reshape(n, 21), out["o_rm"].reshape(n, 21)], 1))
        first = -(self.steps + 1) % self.accel
        self.steps += n
        effort = np.zeros((joint.shape[0], 19))
        effort[:, list(effort_columns)] = joint[:, 38:]
        return acc, out["o_quat"][first::self.accel], joint[:, :38], effort, loads


def drive_input(sim, n, rng):
    """Setpoints at the block's half steps: the hold position with a seeded wiggle."""
    pos = sim.hold_positions()[None, :] + 0.02 * rng.standard_normal((2 * n + 1, 5)).cumsum(axis=0) / (2 * n + 1)
    return pos, 0.01 * rng.standard_normal((2 * n + 1, 5))


@pytest.mark.parametrize("accel, joint, loads", [(10, 100, 50), (1, 100, 50), (20, 200, 7), (2, 1, 1)])
def test_compiled_streams_equal_the_numpy_glue_bit_for_bit(params, accel, joint, loads):
    rng = np.random.default_rng(20261220)
    ref = NumpyGlue(params, accel, joint, loads)
    sim = Simulator(params, CASE)
    blocks = kernels.StreamBlocks(*antialias_design(accel), accel, *antialias_design(joint), joint,
                                  *antialias_design(loads), loads)
    for n in [20, 0, 1, *rng.integers(0, 230, 12), 20, 20]:
        pos, vel = drive_input(sim, int(n), rng)
        got = sim._advance_streams(pos, vel, blocks)
        want = ref.advance(pos, vel)
        for name, g, w in zip(("accel", "quat", "joint", "effort", "loads"), got, want):
            np.testing.assert_array_equal(g, w, err_msg=f"{name} after {sim.time_ns} ns")
            # bit for bit, signed zeros included (assert_array_equal takes -0.0 for 0.0)
            assert np.ascontiguousarray(g).tobytes() == np.ascontiguousarray(w).tobytes(), name
    assert sim.time_ns == ref.sim.time_ns


def test_twin_stream_keeps_each_block_its_own_arrays(params):
    s = TwinStream(params, CASE)
    a = s.advance(250)  # samples of every stream (joint states every 100 steps, loads every 50)
    fields = ("accel_time_ns", "joint_time_ns", "q", "qd", "effort", "loads_time_ns", "force", "moment")
    assert all(len(getattr(a, name)) for name in fields)
    kept = {name: getattr(a, name).copy() for name in fields}
    kept.update({(name, loc): getattr(a, name)[loc].copy() for name in ("acceleration", "angular_velocity",
                                                                        "orientation") for loc in s.locations})
    for _ in range(3):
        s.advance(250)
    for key, value in kept.items():
        now = getattr(a, key) if isinstance(key, str) else getattr(a, key[0])[key[1]]
        np.testing.assert_array_equal(now, value, err_msg=str(key))


def test_a_diverging_block_raises_and_leaves_the_streams_where_they_were(params):
    from crane_twin.errors import SimulationDiverged
    s = TwinStream(params, CASE)
    s.advance(20)
    hold = s.sim.hold_positions()
    s.replace(s.time_ns, np.array([s.time_ns, s.time_ns + 1_000_000]), np.stack([hold, hold + 1e4]))
    with pytest.raises(SimulationDiverged, match="non-finite or runaway state"):
        for _ in range(50):
            before = s.time_ns, s.steps
            s.advance(20)
    assert (s.time_ns, s.steps) == before  # the failed block counted nowhere


def test_a_factor_and_its_design_must_agree():
    sos, zi = antialias_design(10)
    none = np.empty((0, 6)), np.empty((0, 2))
    with pytest.raises(ValueError, match="accel: factor 1 needs sections"):
        kernels.StreamBlocks(sos, zi, 1, *none, 1, *none, 1)
    with pytest.raises(ValueError, match="joint: factor 10 needs sections"):
        kernels.StreamBlocks(sos, zi, 10, *none, 10, *none, 1)
    with pytest.raises(ValueError, match="zi"):
        kernels.StreamBlocks(sos, zi[:2], 10, *none, 1, *none, 1)
