"""The crane drawn from a bag's TF at the cycle's key instants (the paper's Fig. 3).

Side view (world x-z) and top view (world x-y) of the crane at t = 0, 2, 5,
9 and 13 s of the record (those inside it), each instant in its own colour:
the arm as the polyline through the link frames' origins (base -> boom
pivot -> jib pivot -> telescope tip -> rotator -> grapple -> log), the
seat's measurement points joined to their carriers. Poses come from the
bag's ``/tf`` + ``/tf_static`` alone (:class:`crane_twin.bag.transforms.
TransformTree`), so the figure shows what a viewer replaying the bag shows.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from crane_twin.constants import NS
from crane_twin.report.plots import save_figure
from crane_twin.robot.frames import BODY_FRAMES, LOG_FRAME, POINT_FRAMES

#: Two instants whose arm points lie this close [m] are drawn as one pose.
SAME_POSE_M = 0.005

__all__ = ["ARM_FRAMES", "KEY_INSTANTS_S", "SAME_POSE_M", "arm_points", "plot_pose"]

#: The paper's Fig. 3 instants [s].
KEY_INSTANTS_S = (0.0, 2.0, 5.0, 9.0, 13.0)
#: Frames whose origins trace the arm (the column's coincides with the base's, the hanger's with the telescope's).
ARM_FRAMES = ("crane/base", "crane/boom", "crane/jib", "crane/telescope", "crane/rotator", "crane/grapple")
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")


def arm_points(tree, t_ns):
    """World positions [m] at ``t_ns``: the arm polyline (k, 3) and {point frame: (carrier xyz, point xyz)}."""
    frames_present = tree.frames
    arm = [f for f in ARM_FRAMES if f in frames_present]
    if LOG_FRAME in frames_present:
        arm.append(LOG_FRAME)
    line = np.array([tree.pose(f, t_ns)[1] for f in arm])
    points = {}
    for frame, carrier in POINT_FRAMES.values():
        if frame in frames_present:
            points[frame] = (tree.pose(carrier, t_ns)[1], tree.pose(frame, t_ns)[1])
    return line, points


def plot_pose(path, tree, start_ns, end_ns, instants_s=KEY_INSTANTS_S):
    """Write the side and top views; returns the instants drawn [s] (those within the record).

    Parameters
    ----------
    path : path-like
        PNG to write.
    tree : TransformTree
        From :func:`crane_twin.bag.transforms.read_transforms`.
    start_ns, end_ns : int
        First and last stamp of the moving transforms [ns].
    instants_s : sequence of float
        Times [s] after the whole second the record starts in: the twin's
        stamps are simulation time, whose first sample is at one joint
        period, so t = 0 is the cycle's start (each edge at its latest sample
        at or before the instant, its first one before that).
    """
    origin = int(start_ns) - int(start_ns) % NS
    drawn = [t for t in instants_s if origin + t * 1e9 <= end_ns] or [0.0]
    fig = Figure(figsize=(11, 5.2), dpi=100, layout="constrained")
    side, top = fig.subplots(1, 2)
    # Instants at which the arm stands where it stood at the one before (it has not moved yet:
    # t = 0 and 2 s of the cycle) are one line labelled with both, not one hidden under the other.
    poses = []
    for t in drawn:
        line, points = arm_points(tree, origin + int(round(t * 1e9)))
        if poses and np.max(np.abs(line - poses[-1][1])) < SAME_POSE_M:
            poses[-1][0].append(t)
        else:
            poses.append(([t], line, points))
    for k, (times, line, points) in enumerate(poses):
        color = _COLORS[k % len(_COLORS)]
        label = f"t = {', '.join(f'{t:g}' for t in times)} s" + (" (not moved)" if len(times) > 1 else "")
        for ax, (i, j) in ((side, (0, 2)), (top, (0, 1))):
            # earlier instants drawn wider, so an arm that has moved little still shows beneath
            ax.plot(line[:, i], line[:, j], "-o", color=color, lw=1.5 + 1.2 * (len(poses) - 1 - k), ms=3,
                    label=label, zorder=2 + k)
            ax.plot(line[-1, i], line[-1, j], "s", color=color, ms=7)  # grapple / log
            for carrier, point in points.values():
                ax.plot([carrier[i], point[i]], [carrier[j], point[j]], ":", color=color, lw=1)
                ax.plot(point[i], point[j], ".", color=color, ms=5)
    base = tree.pose(BODY_FRAMES[0], int(start_ns))[1]
    side.axhline(0.0, color="0.4", lw=0.8)  # the ground (world z = 0)
    side.plot(base[0], base[2], "k^", ms=8)
    top.plot(base[0], base[1], "k^", ms=8)
    for ax, ylabel, title in ((side, "z [m]", "side view (world x-z)"), (top, "y [m]", "top view (world x-y)")):
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.3)
        ax.set_xlabel("x [m]")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
    side.legend(fontsize=8, loc="best")
    fig.suptitle("crane pose from the bag's /tf at the cycle's key instants (paper Fig. 3)")
    save_figure(fig, path)
    return drawn
