"""Component loads: joint reactions at static equilibrium carry the weights of crane.yaml,
and the support forces computed from the recorded state balance the machine."""
import numpy as np
import pytest

from crane_twin.cases import parse_case
from crane_twin.model import Simulator, load_parameters
from crane_twin.model.loads import bending_moment, force_magnitude, support_force_history
from crane_twin.model.simulator import simulate
from crane_twin.robot.frames import CRANE_JOINTS, JOINT_LINK_FRAMES, LOAD_TOPICS
from crane_twin.runtime.inprocess import simulated_case

LINKS = ("column", "boom", "jib", "telescope", "hanger", "rotator", "grapple")
DURATION = 0.2  # s: the cycle's first motion starts at 2 s, so the run stays at rest


@pytest.fixture(scope="module")
def params():
    return load_parameters()


def carried_mass(params, case):
    """Mass [kg] each crane joint carries at rest, from crane.yaml: its link and all beyond it,
    the log in a loaded case, and the seat (held by the column through its springs) at the slew joint."""
    case = parse_case(case)
    load = params["load"]["mass"] if case.loaded else 0.0
    links = np.array([params["links"][name]["mass"] for name in LINKS])
    out = np.array([links[i:].sum() + load for i in range(7)])
    out[0] += params["seat"]["mass"]
    return out


@pytest.mark.parametrize("case", ["D1-F2-d20-F", "D0-F1-d0-E"])
def test_joint_forces_at_rest_are_the_weights_carried(params, case):
    result = simulate(params, case, duration_s=DURATION)
    weight = carried_mass(params, case) * params["gravity"]
    force = force_magnitude(result.reaction_force)
    np.testing.assert_allclose(force, np.broadcast_to(weight, force.shape), rtol=1e-6)
    # the wrench is in the link's frame: at rest the force is the weight whatever the pose,
    # turned into that frame; the slew joint's z (the column axis) is almost vertical
    assert result.reaction_force[0, 0, 2] == pytest.approx(weight[0], rel=1e-3)
    # and the base carries the whole machine, the seat supports the seat
    np.testing.assert_allclose(result.base_support_force.sum(axis=1),
                               np.broadcast_to([0.0, 0.0, Simulator(params, case).arrays.bodies[:, 0].sum()
                                                * params["gravity"]], (result.q.shape[0], 3)), rtol=1e-9, atol=1e-5)
    np.testing.assert_allclose(result.seat_support_force.sum(axis=1)[:, 2], params["seat"]["mass"] * params["gravity"],
                               rtol=1e-9)


def test_ten_kilograms_more_load_show_at_every_joint(params):
    case = "D1-F2-d20-F"
    heavier = params.replaced("load.mass", params["load"]["mass"] + 10.0)
    a = force_magnitude(simulate(params, case, duration_s=DURATION).reaction_force[-1])
    b = force_magnitude(simulate(heavier, case, duration_s=DURATION).reaction_force[-1])
    np.testing.assert_allclose(b - a, 10.0 * params["gravity"], rtol=1e-6 * b.max() / (10.0 * params["gravity"]))
    assert np.all(b - a > 9.0 * params["gravity"])


def test_support_history_equals_the_paper_form_reference(params):
    """The compiled kinematics' support forces (what simulate records) against the numpy reference."""
    sim = Simulator(params, "D1-F2-d20-F")
    rng = np.random.default_rng(17)
    q = sim.q + 0.01 * rng.standard_normal((3, 19))
    qd = 0.1 * rng.standard_normal((3, 19))
    base, seat = support_force_history(sim.arrays, q, qd)
    fast_base, fast_seat = sim.support_force_history(q, qd)
    scale = np.abs(base).max()
    np.testing.assert_allclose(fast_base, base, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(fast_seat, seat, rtol=0, atol=1e-9 * scale)
    for k in range(3):
        b, s = sim.support_forces(q[k], qd[k])
        np.testing.assert_array_equal(fast_base[k], b)
        np.testing.assert_array_equal(fast_seat[k], s)


def test_moving_cycle_loads_differ_from_rest(params):
    """The check above can fail: in motion the joint forces leave the static weights."""
    result = simulate(params, "D1-F2-d20-F", duration_s=4.0, support_forces=False)
    force = force_magnitude(result.reaction_force)
    weight = carried_mass(params, "D1-F2-d20-F") * params["gravity"]
    assert np.abs(force / weight - 1).max() > 1e-2
    assert bending_moment(result.reaction_moment).max() > 0


def test_load_topics_name_the_joints_and_link_frames():
    assert CRANE_JOINTS == ("psi_c1", "psi_c2", "psi_c3", "z_c4", "psi_c5", "psi_c6", "psi_c7")
    assert list(LOAD_TOPICS) == [f"/crane/loads/{j}" for j in CRANE_JOINTS]
    assert JOINT_LINK_FRAMES["psi_c2"] == "crane/boom" and LOAD_TOPICS["/crane/loads/psi_c7"] == "crane/grapple"


def test_in_process_study_case_gives_its_loads(params):
    """study --in-process writes DIR/<case>/loads.json from this: the run's joint loads and support peaks."""
    report, loads = simulated_case(params, "D1-F2-d20-F", 2.5)
    weight = carried_mass(params, "D1-F2-d20-F") * params["gravity"]
    assert loads["loads_rate_hz"] == 200.0 and report["run"]["in_process"] is True
    assert loads["joints"]["force_max_psi_c1"] >= weight[0] * (1 - 1e-9)  # the motion starts at 2 s
    assert loads["joints"]["del_m3_psi_c2"] > 0
    assert len(loads["base_support_force_max"]) == 8 and len(loads["seat_support_force_max"]) == 4
