"""The URDF (crane_twin.robot.urdf) read back by an independent parser (yourdfpy)."""
from pathlib import Path

import numpy as np
import pytest
import yourdfpy

from crane_twin.cases import DEFAULT_CASE
from crane_twin.cli import main
from crane_twin.model.arrays import link7_inertia
from crane_twin.model.simulator import COORDINATE_NAMES
from crane_twin.robot import frames as F
from crane_twin.robot.urdf import UNBOUNDED_M, urdf_xml

ROOT = Path(__file__).resolve().parents[1]
CASES = ("D1-F2-d20-F", "D0-F1-d10-E")
BODY_PARAMS = ("base", "column", "boom", "jib", "telescope", "hanger", "rotator", None, "seat")


def parsed(params, case, tmp_path):
    path = tmp_path / f"{case}.urdf"
    path.write_text(urdf_xml(params, case))
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    assert robot.validate()
    return robot


@pytest.mark.parametrize("case", CASES)
def test_joints_limits_and_axes_are_the_models(params, case, tmp_path):
    robot = parsed(params, case, tmp_path)
    assert tuple(robot.actuated_joint_names) == COORDINATE_NAMES  # the /crane/joint_states names, q's order
    assert robot.base_link == "world"
    jib, stroke = params["links"]["jib_length"], params["links"]["telescope_stroke"]
    for edge in F.edges(params, case):
        if edge.joint is None:
            continue
        joint = robot.joint_map[edge.joint]
        assert (joint.parent, joint.child) == (edge.parent, edge.child)
        expected_axis = np.eye(3)[edge.axis]
        np.testing.assert_array_equal(joint.axis, expected_axis)
        if edge.kind == "revolute":  # the model bounds no rotation
            assert joint.type == "continuous" and joint.limit is None
        elif edge.joint == "z_c4":
            assert joint.type == "prismatic"
            assert (joint.limit.lower, joint.limit.upper) == (jib, jib + stroke)
        else:  # base and seat translations: unbounded in the model
            assert joint.type == "prismatic"
            assert (joint.limit.lower, joint.limit.upper) == (-UNBOUNDED_M, UNBOUNDED_M)
    fixed = {j.child for j in robot.joint_map.values() if j.type == "fixed"}
    assert fixed == F.static_frames(params, case)


@pytest.mark.parametrize("case", CASES)
def test_inertials_are_the_config(params, case, tmp_path):
    robot = parsed(params, case, tmp_path)
    for frame, key in zip(F.BODY_FRAMES, BODY_PARAMS):
        if key is None:
            mass, com, inertia = link7_inertia(params, case)  # grapple + log at its offset d
        else:
            body = params[key] if key in ("base", "seat") else params["links"][key]
            mass, com, inertia = body["mass"], body["com"], body["inertia"]
        inertial = robot.link_map[frame].inertial
        assert inertial.mass == mass
        np.testing.assert_array_equal(inertial.origin[:3, 3], com)
        np.testing.assert_array_equal(inertial.origin[:3, :3], np.eye(3))
        np.testing.assert_array_equal(inertial.inertia, inertia)
    massless = set(robot.link_map) - set(F.BODY_FRAMES)
    assert all(robot.link_map[name].inertial is None for name in massless)
    if case.endswith("-F"):
        assert link7_inertia(params, case)[0] == params["links"]["grapple"]["mass"] + params["load"]["mass"]


@pytest.mark.parametrize("case", CASES)
def test_parser_kinematics_equal_the_tree(params, case, tmp_path):
    robot = parsed(params, case, tmp_path)
    rng = np.random.default_rng(17)
    Q = rng.uniform(-2.0, 2.0, (5, 19))
    Q[:, 9] = rng.uniform(2.43, 4.63, 5)
    world = F.world_transforms_many(params, case, Q)
    for k, q in enumerate(Q):
        robot.update_cfg(np.asarray(q, float))
        for frame in world:
            T = robot.get_transform(frame, "world")
            np.testing.assert_allclose(T[:3, :3], world[frame][0][k], rtol=0, atol=1e-12)
            np.testing.assert_allclose(T[:3, 3], world[frame][1][k], rtol=0, atol=1e-12)


def test_visuals(params, tmp_path):
    robot = parsed(params, "D1-F2-d20-F", tmp_path)
    for frame in F.BODY_FRAMES + ("crane/log",):
        assert robot.link_map[frame].visuals, frame
    log = robot.link_map["crane/log"].visuals[0].geometry.cylinder
    assert (log.radius, log.length) == (0.5 * params["load"]["diameter"], params["load"]["length"])
    offset = robot.joint_map["crane_grapple__crane_log"].origin[:3, 3]
    np.testing.assert_array_equal(offset, [0.2, 0.0, params["load"]["com_depth"]])
    empty = parsed(params, "D1-F2-d20-E", tmp_path)
    assert "crane/log" not in empty.link_map


def test_shipped_urdf_is_the_default_cases(params):
    shipped = (ROOT / "urdf" / "crane.urdf").read_text()
    assert shipped == urdf_xml(params, DEFAULT_CASE), "regenerate: crane-twin urdf --out urdf/crane.urdf"
    assert '(f"share/{PACKAGE}/urdf", ["urdf/crane.urdf"])' in (ROOT / "setup.py").read_text()  # installed


def test_cli_writes_stdout_and_file(params, tmp_path, capsys):
    assert main(["urdf", "--case", "D0-F1-d10-E"]) == 0
    assert capsys.readouterr().out == urdf_xml(params, "D0-F1-d10-E")
    out = tmp_path / "sub" / "crane.urdf"
    assert main(["urdf", "--out", str(out)]) == 0
    assert out.read_text() == urdf_xml(params, DEFAULT_CASE)
    assert main(["urdf", "--case", "D9-F1-d10-E"]) == 2
    assert "D9-F1-d10-E" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("gravity: 3\n")
    assert main(["urdf", "--config", str(bad)]) == 2
    assert "bad.yaml" in capsys.readouterr().err
