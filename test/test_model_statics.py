"""Static equilibrium start and support-force balance."""
import numpy as np
import pytest

from crane_twin.cases import CASE_NAMES
from crane_twin.model import Simulator
from crane_twin.model.simulator import specific_force


@pytest.mark.parametrize("case", ["D1-F2-d20-F", "D0-F1-d0-E", "D1-F1-d10-F"])
def test_support_forces_carry_the_weight(params, case):
    sim = Simulator(params, case)
    base, seat = sim.support_forces()
    g = params["gravity"]
    total = sim.arrays.bodies[:, 0].sum()
    np.testing.assert_allclose(base.sum(axis=0), [0.0, 0.0, total * g], rtol=1e-10, atol=1e-6)
    np.testing.assert_allclose(seat.sum(axis=0), [0.0, 0.0, sim.arrays.bodies[8, 0] * g], rtol=1e-10, atol=1e-8)
    # every support pushes up (no support pulls the machine down)
    assert np.all(base[:, 2] > 0)


def test_empty_grab_weighs_less(params):
    loaded = Simulator(params, "D1-F2-d0-F").support_forces()[0][:, 2].sum()
    empty = Simulator(params, "D1-F2-d0-E").support_forces()[0][:, 2].sum()
    assert loaded - empty == pytest.approx(params["load"]["mass"] * params["gravity"], rel=1e-9)


@pytest.mark.parametrize("case", ["D1-F2-d20-F", "D0-F2-d20-E"])
def test_equilibrium_start_holds(params, case):
    """With the drives held at their t = 0 setpoints, nothing moves (friction on)."""
    sim = Simulator(params, case)
    assert sim.equilibrium_residual < 1e-9
    n = 5000  # 0.5 s
    pos = np.tile(sim.hold_positions(), (2 * n + 1, 1))
    block = sim.advance(pos, np.zeros_like(pos))
    for loc in ("seat", "backrest", "seat_mount", "feet"):
        assert np.abs(block.acceleration[loc]).max() < 1e-6, loc
    assert np.abs(block.qd).max() < 1e-8
    # an accelerometer at rest reads 1 g upwards (REP 145 convention), here in seat axes
    f = specific_force(block.acceleration["seat"], block.orientation["seat"], params["gravity"])
    np.testing.assert_allclose(np.linalg.norm(f, axis=1), params["gravity"], rtol=1e-9)
    assert np.all(f[:, 2] > 0.99 * params["gravity"])  # seat almost level


def test_equilibrium_is_not_trivially_zero(params):
    """A start off the equilibrium (seat lifted 1 cm) does accelerate: the check can fail."""
    sim = Simulator(params, "D1-F2-d20-F")
    q = sim.q
    q[15] += 0.01
    sim.set_state(q=q)
    n = 100
    pos = np.tile(sim.hold_positions(), (2 * n + 1, 1))
    block = sim.advance(pos, np.zeros_like(pos))
    assert np.abs(block.acceleration["seat"][:, 2]).max() > 0.1


def test_all_cases_start_in_equilibrium(params):
    for case in CASE_NAMES:
        assert Simulator(params, case).equilibrium_residual < 1e-9, case


def test_unbounded_presliding_stiffness_loses_the_equilibrium_at_this_step(params):
    """Why the coefficient reading needs friction.presliding_stiffness_max: without
    the bound the bristle stiffness σ0·N of the telescope (≈ 5e11 N/m) is beyond
    what RK4 carries at 1e-4 s, and the held start does not stay at rest."""
    p = params.replaced("friction.reading", "coefficient").replaced("friction.presliding_stiffness_max", [1e15] * 7)
    sim = Simulator(p, "D1-F2-d20-F")
    n = 200
    pos = np.tile(sim.hold_positions(), (2 * n + 1, 1))
    block = sim.advance(pos, np.zeros_like(pos))
    assert np.abs(block.acceleration["seat_mount"]).max() > 1e-3


@pytest.mark.parametrize("reading", ["coefficient", "force"])
def test_both_readings_hold_the_equilibrium(params, reading):
    """With the bound (default config) the coefficient reading holds the start as the force reading does."""
    sim = Simulator(params.replaced("friction.reading", reading), "D1-F2-d20-F")
    n = 2000
    pos = np.tile(sim.hold_positions(), (2 * n + 1, 1))
    block = sim.advance(pos, np.zeros_like(pos))
    for loc in block.acceleration:
        assert np.abs(block.acceleration[loc]).max() < 1e-6, loc
