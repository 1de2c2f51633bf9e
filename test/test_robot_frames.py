"""The TF frame tree (crane_twin.robot.frames) against the model's own kinematics."""
import numpy as np
import pytest

from crane_twin import kernels as K
from crane_twin.model.arrays import build_arrays
from crane_twin.model.reference import ReferenceModel
from crane_twin.model.simulator import COORDINATE_NAMES, LOCATIONS
from crane_twin.robot import frames as F

CASES = ("D1-F2-d20-F", "D0-F1-d10-E")


def random_q(n, seed):
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, (n, 19))
    Q[:, 0:3] = rng.uniform(-3.0, 3.0, (n, 3))
    Q[:, 13:16] = rng.uniform(-3.0, 3.0, (n, 3))
    Q[:, 9] = rng.uniform(2.43, 4.63, n)
    return Q


def test_joint_names_are_the_simulators():
    assert F.COORDINATE_NAMES == COORDINATE_NAMES
    assert set(F.POINT_FRAMES) == set(LOCATIONS)


@pytest.mark.parametrize("case", CASES)
def test_tree_is_a_tree_rooted_at_world(params, case):
    tree = F.frame_tree(params, case)
    children = [c for _, c in tree]
    assert len(children) == len(set(children)) and F.ROOT not in children
    seen = {F.ROOT}
    for parent, child in tree:  # parents listed before their children
        assert parent in seen, (parent, child)
        seen.add(child)
    for frame, _ in F.POINT_FRAMES.values():
        assert frame in seen
    assert ("crane/grapple", "crane/log") in tree if case.endswith("-F") else "crane/log" not in seen
    assert set(F.FRAME_TREE) <= set(tree)
    # one moving edge per coordinate, named as /crane/joint_states names it, in q's order
    moving = [e.joint for e in F.edges(params, case) if e.kind != "fixed"]
    assert tuple(moving) == COORDINATE_NAMES
    static = F.static_frames(params, case)
    assert F.STATIC_FRAMES <= static
    assert static == {e.child for e in F.edges(params, case) if e.joint is None}


@pytest.mark.parametrize("case", CASES)
def test_world_frames_equal_kernel_and_paper(params, case):
    arrays = build_arrays(params, case)
    ref = ReferenceModel(arrays)
    Q = random_q(20, seed=101)
    world = F.world_transforms_many(params, case, Q)
    Rf, pf = np.empty((9, 3, 3)), np.empty((9, 3))
    worst = 0.0
    for k, q in enumerate(Q):
        K.frames(q, arrays.lengths, Rf, pf)
        for body, frame in enumerate(F.BODY_FRAMES):
            R, p = world[frame][0][k], world[frame][1][k]
            T = ref.transform(body, q)  # the paper's printed matrices
            worst = max(worst, np.abs(R - Rf[body]).max(), np.abs(p - pf[body]).max(),
                        np.abs(R - T[:3, :3]).max(), np.abs(p - T[:3, 3]).max())
        for loc, (frame, carrier) in F.POINT_FRAMES.items():
            body = F.BODY_FRAMES.index(carrier)
            R, p = world[frame][0][k], world[frame][1][k]
            expected = pf[body] + Rf[body] @ params["points"][loc]
            worst = max(worst, np.abs(R - Rf[body]).max(), np.abs(p - expected).max())
        if "crane/log" in world:
            expected = pf[7] + Rf[7] @ np.array([0.2, 0.0, params["load"]["com_depth"]])
            worst = max(worst, np.abs(world["crane/log"][1][k] - expected).max())
    assert worst < 1e-12


def test_seat_quaternion_is_the_simulators(params):
    """The Imu orientation of crane/seat (kernel quaternion) equals the tree's world rotation."""
    Q = random_q(5, seed=7)
    world = F.world_transforms_many(params, "D1-F2-d20-F", Q)
    Rf, pf, quat = np.empty((9, 3, 3)), np.empty((9, 3)), np.empty(4)
    lengths = build_arrays(params, "D1-F2-d20-F").lengths
    for k, q in enumerate(Q):
        K.frames(q, lengths, Rf, pf)
        K.quaternion(Rf[8], quat)
        R = world["crane/seat"][0][k]
        x, y, z, w = quat
        expected = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                             [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                             [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(R, expected, rtol=0, atol=1e-12)


def test_single_state_equals_vectorised_and_quaternions_are_unit(params):
    Q = random_q(3, seed=3)
    many = F.link_transforms_many(params, "D1-F2-d20-F", Q)
    for k in range(3):
        one = F.link_transforms(params, "D1-F2-d20-F", Q[k])
        assert set(one) == set(many)
        for child, (parent, t, r) in one.items():
            assert parent == many[child][0]
            assert t.shape == (3,) and r.shape == (4,)
            np.testing.assert_array_equal(t, many[child][1][k])
            np.testing.assert_array_equal(r, many[child][2][k])
            assert abs(np.linalg.norm(r) - 1.0) < 1e-14
    static = F.static_frames(params, "D1-F2-d20-F")
    for child in static:  # fixed edges do not depend on q
        assert np.ptp(many[child][1], axis=0).max() == 0 and np.ptp(many[child][2], axis=0).max() == 0


def test_bad_q_names_the_shape(params):
    with pytest.raises(ValueError, match=r"shape \(19,\)"):
        F.link_transforms(params, "D1-F2-d20-F", np.zeros(18))
    with pytest.raises(ValueError, match=r"\(n, 19\)"):
        F.link_transforms_many(params, "D1-F2-d20-F", np.zeros(19))


def test_changed_parameters_change_the_tree(params):
    """The per-(params, case) cache never serves another parameter set's numbers."""
    q = np.zeros(19)
    longer = params.replaced("links.lengths", np.array([2.5, 3.68, 0.24, 0.26]))
    for _ in range(2):
        assert F.link_transforms(params, "D1-F2-d20-F", q)["crane/boom"][1][2] == params["links"]["lengths"][0]
        assert F.link_transforms(longer, "D1-F2-d20-F", q)["crane/boom"][1][2] == 2.5
    assert "crane/log" not in F.link_transforms(params, "D1-F2-d20-E", q)
