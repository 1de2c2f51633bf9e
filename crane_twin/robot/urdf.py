"""URDF of the crane for one parameter set and load case, written from the TF edge table.

Every edge of :func:`crane_twin.robot.frames.edges` becomes a joint named as
``/crane/joint_states`` names the coordinate (``x_b`` ... ``phi_s``, the
paper's order), so ``robot_state_publisher`` and Foxglove drive the model
from the joint states alone, and the frames are exactly the model's.

Inertials are ``config/crane.yaml``'s: mass, centre of mass and inertia
about it in the body's frame (the paper's frames); link 7 (``crane/grapple``)
carries grapple plus log as in the dynamics (:func:`crane_twin.model.arrays.link7_inertia`,
the log's mass at its offset d), and the log's own link ``crane/log`` is a
massless marker frame with the log's shape. The base's and the seat's six
virtual links and the measurement frames have no inertial (massless).

Limits, as the model has them: the model bounds none of its rotations, so
every revolute coordinate is a URDF ``continuous`` joint; the telescope
``z_c4`` slides over ``[links.jib_length, links.jib_length +
links.telescope_stroke]``; the base's and seat's translations are not
bounded either, but URDF requires numbers for a prismatic joint, so they get
``±UNBOUNDED_M``, far beyond any state. No effort or speed is capped in the
model (drives are springs, not actuators with a rating); URDF requires both
attributes on a prismatic joint's limit, they get ``UNBOUNDED_EFFORT`` and
``UNBOUNDED_VELOCITY``.

Visuals are boxes and cylinders sized from the lengths (thicknesses from
:data:`THICKNESS`, estimates used only for drawing).
"""
from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

from crane_twin.cases import parse_case
from crane_twin.model.arrays import link7_inertia
from crane_twin.robot.frames import BODY_FRAMES, LOG_FRAME, POINT_FRAMES, ROOT, edges

__all__ = ["urdf_xml", "joint_limits", "ROBOT_NAME", "UNBOUNDED_M", "UNBOUNDED_EFFORT", "UNBOUNDED_VELOCITY",
           "THICKNESS"]

ROBOT_NAME = "crane_twin"
UNBOUNDED_M = 1000.0  # [m] stands for "no bound" on the base's and seat's translations
UNBOUNDED_EFFORT = 1.0e9  # [N] no effort rating in the model
UNBOUNDED_VELOCITY = 1000.0  # [m/s] no speed rating in the model
#: Drawing sizes [m] the parameters do not give (cross sections, radii).
THICKNESS = {
    "column_radius": 0.25, "boom": (0.25, 0.30), "jib": (0.20, 0.25), "telescope": (0.15, 0.15),
    "hanger_radius": 0.03, "rotator_radius": 0.13, "grapple": (0.90, 0.25), "seat_cushion": 0.10,
    "backrest": (0.08, 0.60),
}
_MATERIALS = {"frame": "0.35 0.35 0.38 1", "crane": "0.95 0.70 0.10 1", "steel": "0.55 0.55 0.60 1",
              "log": "0.55 0.36 0.18 1", "seat": "0.10 0.10 0.12 1"}
_HALF_PI = 0.5 * np.pi


def _num(v) -> str:
    """Shortest text that reads back as the same float (the frames stay exact)."""
    v = float(v)
    return "0" if v == 0.0 else repr(v)


def _vec(values) -> str:
    return " ".join(_num(v) for v in values)


def joint_limits(params) -> dict:
    """Limit of each bounded joint: name -> (lower, upper, effort, velocity) [m | N | m/s]."""
    lo = float(params["links"]["jib_length"])
    hi = lo + float(params["links"]["telescope_stroke"])
    out = {name: (-UNBOUNDED_M, UNBOUNDED_M, UNBOUNDED_EFFORT, UNBOUNDED_VELOCITY)
           for name in ("x_b", "y_b", "z_b", "x_s", "y_s", "z_s")}
    out["z_c4"] = (lo, hi, UNBOUNDED_EFFORT, UNBOUNDED_VELOCITY)
    return out


def _inertials(params, case):
    """Body frame -> (mass [kg], CoM (3,) [m], inertia about the CoM (3, 3) [kg·m²])."""
    out = {BODY_FRAMES[0]: tuple(params["base"][k] for k in ("mass", "com", "inertia"))}
    for frame, name in zip(BODY_FRAMES[1:7], ("column", "boom", "jib", "telescope", "hanger", "rotator")):
        out[frame] = tuple(params["links"][name][k] for k in ("mass", "com", "inertia"))
    out[BODY_FRAMES[7]] = link7_inertia(params, case)
    out[BODY_FRAMES[8]] = tuple(params["seat"][k] for k in ("mass", "com", "inertia"))
    return out


def _box(size, xyz, material, rpy=(0.0, 0.0, 0.0)):
    return ("box", f'size="{_vec(size)}"', xyz, rpy, material)


def _cylinder(radius, length, xyz, material, rpy=(0.0, 0.0, 0.0)):
    return ("cylinder", f'radius="{_num(radius)}" length="{_num(length)}"', xyz, rpy, material)


def _visuals(params, case):
    """Link -> list of shapes (kind, size attributes, origin xyz, origin rpy, material)."""
    links, t = params["links"], THICKNESS
    l1, l2, l5, l6 = (float(v) for v in links["lengths"])
    jib = float(links["jib_length"])
    sup = params["base"]["support_points"]
    low = float(sup[:, 2].min())
    span = sup.max(axis=0) - sup.min(axis=0)
    centre = 0.5 * (sup.max(axis=0) + sup.min(axis=0))
    tele = float(params["friction"]["telescope_length"]) or jib  # the beam; 0 there means "not given"
    grapple_h = 2.0 * abs(float(links["grapple"]["com"][2]))  # CoM at mid-height of the grapple
    seat_pts = params["seat"]["seat_points"]
    seat_span = seat_pts.max(axis=0) - seat_pts.min(axis=0)
    back = params["points"]["backrest"]
    b = BODY_FRAMES
    out = {
        b[0]: [_box((span[0], span[1], -low), (centre[0], centre[1], 0.5 * low), "frame")],
        b[1]: [_cylinder(t["column_radius"], l1, (0.0, 0.0, 0.5 * l1), "crane")],
        b[2]: [_box((l2, *t["boom"]), (0.5 * l2, 0.0, 0.0), "crane")],
        b[3]: [_box((t["jib"][0], jib, t["jib"][1]), (0.0, -0.5 * jib, 0.0), "crane")],
        b[4]: [_box((*t["telescope"], tele), (0.0, 0.0, -0.5 * tele), "steel")],
        b[5]: [_cylinder(t["hanger_radius"], l5, (0.5 * l5, 0.0, 0.0), "steel", (0.0, _HALF_PI, 0.0))],
        b[6]: [_cylinder(t["rotator_radius"], l6, (0.0, 0.5 * l6, 0.0), "steel", (_HALF_PI, 0.0, 0.0))],
        b[7]: [_box((t["grapple"][0], t["grapple"][1], grapple_h), (0.0, 0.0, 0.5 * grapple_h), "steel")],
        b[8]: [_box((seat_span[0], seat_span[1], t["seat_cushion"]), (0.0, 0.0, 0.0), "seat"),
               _box((t["backrest"][0], seat_span[1], t["backrest"][1]), (float(back[0]), 0.0, float(back[2])), "seat")],
    }
    if parse_case(case).loaded:
        load = params["load"]
        out[LOG_FRAME] = [_cylinder(0.5 * load["diameter"], load["length"], (0.0, 0.0, 0.0), "log", (0.0, _HALF_PI, 0.0))]
    return out


def _link_xml(name, inertial, shapes):
    lines = [f"  <link name={quoteattr(name)}>"]
    if inertial is not None:
        mass, com, inertia = inertial
        I = np.asarray(inertia, float)
        lines += [
            "    <inertial>",
            f'      <origin xyz="{_vec(com)}" rpy="0 0 0"/>',
            f'      <mass value="{_num(mass)}"/>',
            f'      <inertia ixx="{_num(I[0, 0])}" ixy="{_num(I[0, 1])}" ixz="{_num(I[0, 2])}" '
            f'iyy="{_num(I[1, 1])}" iyz="{_num(I[1, 2])}" izz="{_num(I[2, 2])}"/>',
            "    </inertial>",
        ]
    for kind, size, xyz, rpy, material in shapes:
        lines += [
            "    <visual>",
            f'      <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>',
            f"      <geometry><{kind} {size}/></geometry>",
            f'      <material name="{material}"/>',
            "    </visual>",
        ]
    if len(lines) == 1:
        return [f"  <link name={quoteattr(name)}/>"]
    return lines + ["  </link>"]


def _joint_xml(edge, limits):
    name = edge.joint if edge.joint is not None else f"{edge.parent}__{edge.child}".replace("/", "_")
    kind = "continuous" if edge.kind == "revolute" else edge.kind
    lines = [
        f"  <joint name={quoteattr(name)} type=\"{kind}\">",
        f"    <parent link={quoteattr(edge.parent)}/>",
        f"    <child link={quoteattr(edge.child)}/>",
        f'    <origin xyz="{_vec(edge.xyz)}" rpy="{_vec(edge.rpy)}"/>',
    ]
    if edge.kind != "fixed":
        axis = [0.0, 0.0, 0.0]
        axis[edge.axis] = 1.0
        lines.append(f'    <axis xyz="{_vec(axis)}"/>')
    if edge.kind == "prismatic":
        lo, hi, effort, velocity = limits[edge.joint]
        lines.append(f'    <limit lower="{_num(lo)}" upper="{_num(hi)}" effort="{_num(effort)}" velocity="{_num(velocity)}"/>')
    return lines + ["  </joint>"]


def urdf_xml(params, case) -> str:
    """URDF text of the crane for ``params`` and the load case ``case``.

    Parameters
    ----------
    params : CraneParameters
        Geometry, inertials, measurement points, load.
    case : str or LoadCase
        Loaded cases add the log (mass in link 7, shape on ``crane/log`` at the offset d).

    Returns
    -------
    str
        A complete URDF document (UTF-8 text, trailing newline).
    """
    case = parse_case(case)
    tree = edges(params, case)
    inertials = _inertials(params, case)
    visuals = _visuals(params, case)
    limits = joint_limits(params)
    out = [
        '<?xml version="1.0"?>',
        f"<!-- crane_twin: the 19-coordinate forest crane, load case {case.name}; generated by "
        "`crane-twin urdf` (crane_twin.robot.urdf) from the parameter file. Joint names are the "
        "coordinates of /crane/joint_states; the measurement frames "
        + ", ".join(frame for frame, _ in POINT_FRAMES.values()) + " are the Imu frame ids. -->",
        f"<robot name={quoteattr(ROBOT_NAME)}>",
    ]
    out += [f"  <material name=\"{name}\"><color rgba=\"{rgba}\"/></material>" for name, rgba in _MATERIALS.items()]
    out += _link_xml(ROOT, None, [])
    for edge in tree:
        out += _link_xml(edge.child, inertials.get(edge.child), visuals.get(edge.child, []))
    for edge in tree:
        out += _joint_xml(edge, limits)
    out.append("</robot>")
    return "\n".join(out) + "\n"
