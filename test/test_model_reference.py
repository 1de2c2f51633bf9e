"""Fast recursive kernel against the paper's trace formulation (reference.py)."""
from dataclasses import replace

import numpy as np
import pytest

from crane_twin import kernels as K
from crane_twin.model import Simulator, load_parameters
from crane_twin.model.reference import ReferenceModel, T_base, T_tilde


@pytest.fixture(scope="module")
def sim():
    return Simulator(load_parameters(), "D1-F2-d20-F")


@pytest.fixture(scope="module")
def ref(sim):
    return ReferenceModel(sim.arrays)


def random_states(sim, n=5, seed=20260101):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = sim.q + rng.uniform(-0.6, 0.6, 19)
        q[9] = rng.uniform(2.5, 4.5)  # telescope within its stroke
        yield q, rng.uniform(-1.5, 1.5, 19)


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_transforms_are_the_papers(sim, ref):
    rng = np.random.default_rng(7)
    q = rng.uniform(-2, 2, 19)
    Rf, pf = np.empty((9, 3, 3)), np.empty((9, 3))
    K.frames(q, sim.arrays.lengths, Rf, pf)
    T = T_base(*q[:6])
    expected = [T]
    for link in range(1, 8):
        T = T @ T_tilde(link, q[5 + link], sim.arrays.lengths)
        expected.append(T)
    expected.append(T_base(*q[13:19]))
    for body in range(9):
        np.testing.assert_allclose(ref.transform(body, q), expected[body], rtol=0, atol=1e-13)
        np.testing.assert_allclose(Rf[body], expected[body][:3, :3], rtol=0, atol=1e-13)
        np.testing.assert_allclose(pf[body], expected[body][:3, 3], rtol=0, atol=1e-12)


def test_mass_matrix_and_e_match_trace_form(sim, ref):
    for q, qd in random_states(sim):
        M_ref, e_ref = ref.mass_matrix_and_e(q, qd)
        assert rel(sim.mass_matrix(q), M_ref) < 1e-9
        assert rel(sim.bias(q, qd, springs=False), e_ref) < 1e-9


def test_support_forces_match_paper_s(sim, ref):
    for q, qd in random_states(sim, n=3, seed=5):
        q = sim.q + 0.01 * (q - sim.q)  # near the working pose: springs in their working range
        s_fast = sim.bias(q, qd, springs=True) - sim.bias(q, qd, springs=False)
        assert rel(s_fast, ref.support_forces(q, qd)) < 1e-9


def test_mass_matrix_symmetric_positive_definite(sim):
    for q, _ in random_states(sim, n=10, seed=3):
        M = sim.mass_matrix(q)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M)[0] > 0
        np.linalg.cholesky(M)


def test_reference_detects_a_wrong_inertia(sim, ref):
    """The comparison can fail: perturb one link's inertia in the fast model only."""
    q, qd = next(random_states(sim))
    bodies = sim.arrays.bodies.copy()
    bodies[3, 4] *= 1.001
    data = K.Data()
    K.kinematics_and_bias(replace(sim.arrays, bodies=bodies).model(supports=False), data, q, qd)
    M_ref, _ = ref.mass_matrix_and_e(q, qd)
    M = np.zeros((19, 19))
    M[:13, :13], M[13:, 13:] = data.M_chain, data.M_seat
    assert rel(M, M_ref) > 1e-7
