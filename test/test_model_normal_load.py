"""Normal loads of the friction model against a closed form from the joint reactions."""
import numpy as np
import pytest

from crane_twin import kernels as K
from crane_twin.model import Simulator, load_parameters
from crane_twin.model.simulator import static_equilibrium


def held_state(params, case, telescope=None):
    """Equilibrium of ``case`` (telescope setpoint overridden), its reactions and the kernel's normal loads."""
    sim = Simulator(params, case)
    hold = sim.hold_positions().copy()
    if telescope is None:
        q = sim.q
    else:
        # the equilibrium with another telescope setpoint
        hold[3] = telescope
        q = static_equilibrium(sim.arrays, hold)[0]
    a = sim.arrays
    qdr = np.zeros(7)
    qdr[[0, 1, 2, 3, 6]] = hold
    qdd, data = np.empty(19), K.Data()
    assert K.dynamics(a.model(), data, q, np.zeros(19), np.zeros(7), 0.0, qdr, np.zeros(7), np.zeros(19), qdd)
    assert np.abs(qdd).max() < 1e-6  # at rest: the reactions are the static ones
    # reactions on link 4 at the tip, in frame (c,4) axes (z = telescope axis, outward)
    Rf, pf, Wr = data.R, data.p, data.reaction
    R4, p4 = Rf[4], pf[4]
    f_w = Wr[9, 3:6]
    m_w = Wr[9, 0:3] - np.cross(p4, f_w)
    return q, R4.T @ f_w, R4.T @ m_w, data.normal_load, np.linalg.norm(pf[4] - pf[3])


@pytest.mark.parametrize("telescope", [2.43, 3.2, 4.03])
def test_telescope_pads_carry_the_moment_about_their_midpoint(telescope):
    params = load_parameters()
    q, f4, m4, nload, z4 = held_state(params, "D1-F2-d0-F", telescope)
    assert z4 == pytest.approx(q[9], rel=1e-12)
    jib, length = params["links"]["jib_length"], params["friction"]["telescope_length"]
    span_min = params["friction"]["span"][3]
    rear = z4 - length                           # rear pad, from the jib pivot
    span = max(jib - rear, span_min)
    behind_tip = z4 - 0.5 * (jib + rear)         # pad midpoint, behind the tip along -z(c,4)
    r = np.array([0.0, 0.0, -behind_tip])
    m_c = m4 - np.cross(r, f4)                   # moment about the pad midpoint
    expected = np.hypot(f4[0], f4[1]) + 2.0 * np.hypot(m_c[0], m_c[1]) / span
    assert nload[3] == pytest.approx(expected, rel=1e-9)


def test_telescope_pad_load_grows_with_extension():
    """Same tip load, longer lever and shorter pad distance: the friction capacity grows several-fold."""
    params = load_parameters()
    n_in = held_state(params, "D1-F2-d0-F", 2.43)[3][3]
    n_out = held_state(params, "D1-F2-d0-F", 4.03)[3][3]
    assert n_out > 2.0 * n_in


def test_load_offset_loads_the_rotator_bearing():
    """d = 20 cm tilts the hanging cardan and bends the rotator bearing: its normal load rises."""
    params = load_parameters()
    n0 = held_state(params, "D1-F2-d0-F")[3]
    n20 = held_state(params, "D1-F2-d20-F")[3]
    assert n20[6] > 1.5 * n0[6]
