"""The friction / joint-reaction algebraic loop converges (fixed-point iteration)."""
from dataclasses import replace

import numpy as np
import pytest

from crane_twin import kernels as K
from crane_twin.model import Simulator, load_parameters

#: per reading: the largest change ratio between passes, and the accepted
#: friction's distance from the fixed point, relative (measured 2e-3 and 2e-11
#: in the force reading; 0.13 and 6e-8 in the coefficient reading, where
#: friction = μ N depends on the reactions in full, not only through ż).
LOOP_BOUNDS = {"force": (0.01, 1e-8), "coefficient": (0.2, 1e-6)}


@pytest.fixture(scope="module", params=["coefficient", "force"])
def sliding(request):
    """Equilibrium pose of D1-F2-d20-F with every crane joint sliding."""
    sim = Simulator(load_parameters().replaced("friction.reading", request.param), "D1-F2-d20-F")
    sim.reading = request.param
    qd = np.zeros(19)
    qd[6:13] = [0.3, 0.05, -0.08, 0.2, 0.4, -0.3, 0.5]
    return sim, qd


def solve(sim, qd, tol, maxit, z0=None):
    misc = sim.arrays.misc.copy()
    misc[2], misc[3] = tol, maxit
    model = replace(sim.arrays, misc=misc).model()
    qdr = np.zeros(7)
    qdr[[0, 1, 2, 3, 6]] = sim.hold_positions()
    qdd = np.empty(19)
    data = K.Data()
    z0 = np.zeros(7) if z0 is None else z0
    assert K.dynamics(model, data, sim.q, qd, z0, 0.5e-4, qdr, np.zeros(7), np.zeros(19), qdd)
    return qdd, data.friction, data.loop_iterations, data.normal_load


def steady_bristles(sim, qd):
    """Bristle states of steady sliding: friction then scales with the load.

    Force reading z = sgn(v) g(v) N / σ0; coefficient reading z = sgn(v) g(v) / σ0'
    with σ0' = min(σ0, cap / N) (friction.presliding_stiffness_max).
    """
    f = sim.arrays.fric
    nload = solve(sim, qd, 0.0, 50)[3]
    v = qd[6:13]
    g = f[:, 4] + (f[:, 5] - f[:, 4]) * np.exp(-(v / f[:, 6]) ** 2)
    if sim.arrays.misc[1] == 1.0:
        return np.sign(v) * g * nload / f[:, 1]
    return np.sign(v) * g / np.minimum(f[:, 1], f[:, 10] / nload)


def test_fixed_point_converges_geometrically(sliding):
    sim, qd = sliding
    z0 = steady_bristles(sim, qd)
    frictions = [solve(sim, qd, 0.0, n, z0)[1] for n in range(1, 16)]
    changes = [np.abs(b - a).max() for a, b in zip(frictions, frictions[1:])]
    assert changes[0] > 0  # there is a loop to solve
    # each pass shrinks the change by a factor well below one (a contraction) ...
    ratios = [b / a for a, b in zip(changes, changes[1:]) if a > 1e-9 * np.abs(frictions[-1]).max()]
    assert ratios and max(ratios) < LOOP_BOUNDS[sim.reading][0]
    # ... down to round-off
    assert changes[-1] < 1e-9 * np.abs(frictions[-1]).max()


def test_default_tolerance_reaches_the_fixed_point(sliding):
    sim, qd = sliding
    z0 = steady_bristles(sim, qd)
    exact, f_exact, _, _ = solve(sim, qd, 0.0, 50, z0)
    approx, f_approx, iterations, _ = solve(sim, qd, sim.arrays.misc[2], sim.arrays.misc[3], z0)
    assert iterations < sim.arrays.misc[3]
    bound = LOOP_BOUNDS[sim.reading][1]
    assert np.abs(f_approx - f_exact).max() <= bound * np.abs(f_exact).max()
    assert np.abs(approx - exact).max() <= bound * np.abs(exact).max()
    # friction really acts here (the loop is not trivially empty)
    assert np.abs(f_exact).min() > 0
