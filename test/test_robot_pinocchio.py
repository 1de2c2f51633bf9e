"""Independent check of the dynamics: Pinocchio on our URDF against the fast kernel.

Pinocchio (PyPI ``pin``) builds its own multibody model from
:func:`crane_twin.robot.urdf.urdf_xml` and runs its own algorithms (forward
kinematics, CRBA, RNEA, ABA). On 20 seeded random states it must give the
kernel's link frames to 1e-12 m, its mass matrix M(q) and its gravity and
Coriolis/centrifugal terms to 1e-9 relative. The URDF's revolute joints are
``continuous`` (the model bounds no rotation), which Pinocchio represents by
(cos q, sin q): :func:`pin_configuration` maps our 19 coordinates onto that.
Run with ``-s`` to see the figures.
"""
import numpy as np
import pinocchio as pin
import pytest
from test_model_reference import random_states, rel  # the kernel-vs-paper test's states

from crane_twin import kernels as K
from crane_twin.model import Simulator
from crane_twin.model.arrays import DRIVEN_JOINTS
from crane_twin.robot import frames as F
from crane_twin.robot.urdf import urdf_xml

CASES = ("D1-F2-d20-F", "D0-F1-d0-E")
N_STATES = 20


def pin_model(params, case):
    model = pin.buildModelFromXML(urdf_xml(params, case))
    model.gravity.linear = np.array([0.0, 0.0, -params["gravity"]])
    return model


def pin_configuration(model, q):
    """Pinocchio's configuration vector (nq = 31) of our coordinates q (19)."""
    out = np.zeros(model.nq)
    for j in range(1, model.njoints):
        joint, k = model.joints[j], F.COORDINATE_NAMES.index(model.names[j])
        if joint.nq == 2:  # continuous: (cos q, sin q)
            out[joint.idx_q:joint.idx_q + 2] = np.cos(q[k]), np.sin(q[k])
        else:
            out[joint.idx_q] = q[k]
    return out


def velocity_order(model):
    """Index into our q̇ of each Pinocchio velocity coordinate."""
    order = np.empty(model.nv, dtype=int)
    for j in range(1, model.njoints):
        order[model.joints[j].idx_v] = F.COORDINATE_NAMES.index(model.names[j])
    return order


@pytest.mark.parametrize("case", CASES)
def test_pinocchio_agrees_with_the_kernel(params, case):
    model = pin_model(params, case)
    data = model.createData()
    assert model.nv == 19 and list(model.names)[1:] == list(F.COORDINATE_NAMES)
    order = velocity_order(model)
    assert np.array_equal(order, np.arange(19))  # so v, M, τ need no permutation below
    sim = Simulator(params, case, friction=False, damping=False)
    frame_ids = {child: model.getFrameId(child) for _, child in F.frame_tree(params, case)}
    assert all(fid < model.nframes for fid in frame_ids.values())
    Rf, pf = np.empty((9, 3, 3)), np.empty((9, 3))
    worst = dict(fk=0.0, tree=0.0, M=0.0, gravity=0.0, coriolis=0.0, aba=0.0)
    for q, qd in random_states(sim, n=N_STATES, seed=2026):
        qp = pin_configuration(model, q)
        pin.framesForwardKinematics(model, data, qp)
        # every body frame against the kernel, every frame of the tree (points, log, virtual links)
        K.frames(q, sim.arrays.lengths, Rf, pf)
        for body, name in enumerate(F.BODY_FRAMES):
            T = data.oMf[frame_ids[name]]
            worst["fk"] = max(worst["fk"], np.abs(T.translation - pf[body]).max(), np.abs(T.rotation - Rf[body]).max())
        world = F.world_transforms_many(params, case, q[None, :])
        for name, fid in frame_ids.items():
            T = data.oMf[fid]
            worst["tree"] = max(worst["tree"], np.abs(T.translation - world[name][1][0]).max(),
                                np.abs(T.rotation - world[name][0][0]).max())
        # mass matrix (CRBA fills the upper triangle)
        M = pin.crba(model, data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        worst["M"] = max(worst["M"], rel(M, sim.mass_matrix(q)))
        # the paper's e = -(h + g): gravity at rest, Coriolis/centrifugal the rest (springs off on our side)
        g_ours = -sim.bias(q, np.zeros(19), springs=False)
        g_pin = pin.computeGeneralizedGravity(model, data, qp)
        worst["gravity"] = max(worst["gravity"], rel(g_pin, g_ours))
        c_ours = -sim.bias(q, qd, springs=False) - g_ours
        c_pin = pin.rnea(model, data, qp, qd, np.zeros(19)) - g_pin
        worst["coriolis"] = max(worst["coriolis"], rel(c_pin, c_ours))
        # forward dynamics: ABA with our support spring forces as τ vs the kernel's q̈ (drive springs
        # relaxed: setpoints at q; friction and dampers off)
        springs = sim.bias(q, qd, springs=True) - sim.bias(q, qd, springs=False)
        sim.set_state(q=q, qd=qd)
        qdd_ours = sim.accelerations(drive_pos=q[6 + np.array(DRIVEN_JOINTS)], drive_vel=np.zeros(5))
        qdd_pin = pin.aba(model, data, qp, qd, springs)
        worst["aba"] = max(worst["aba"], rel(qdd_pin, qdd_ours))
    print(f"\n{case}: max over {N_STATES} states: " + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
    assert worst["fk"] < 1e-12 and worst["tree"] < 1e-12
    assert worst["M"] < 1e-9
    assert worst["gravity"] < 1e-9 and worst["coriolis"] < 1e-9
    assert worst["aba"] < 1e-9


def test_log_offset_moves_the_mass_center(params):
    """The log's mass and offset d are in link 7: Pinocchio's total CoM shifts by m_log d / m_total along x(c,7)."""
    q = Simulator(params, "D1-F2-d0-F").q
    coms = {}
    for case in ("D1-F2-d0-F", "D1-F2-d20-F"):
        model = pin_model(params, case)
        data = model.createData()
        qp = pin_configuration(model, q)
        coms[case] = pin.centerOfMass(model, data, qp)
        pin.framesForwardKinematics(model, data, qp)
        x7 = data.oMf[model.getFrameId("crane/grapple")].rotation[:, 0]
        total = pin.computeTotalMass(model)
    shift = coms["D1-F2-d20-F"] - coms["D1-F2-d0-F"]
    np.testing.assert_allclose(shift, params["load"]["mass"] * 0.2 / total * x7, rtol=0, atol=1e-12)
