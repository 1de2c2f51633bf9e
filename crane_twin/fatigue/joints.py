"""Fatigue figures of a run's crane joints: peak loads and damage-equivalent ranges per joint.

For each crane joint j (``psi_c1`` .. ``psi_c7``) of a run's loads stream
(``reaction_force`` [N], ``reaction_moment`` [N·m], (n, 7, 3), each link's
wrench at its joint in its own frame, :mod:`crane_twin.model.loads`):
``force_max_<j>`` and ``moment_max_<j>``, the largest magnitudes, and the
damage-equivalent ranges (N_ref = 2e6, :mod:`crane_twin.fatigue.rainflow`) of
the force magnitude, ``del_m3_<j>``, ``del_m5_<j>`` [N], and of the bending
moment |M_xy|, ``del_m3_bending_<j>``, ``del_m5_bending_<j>`` [N·m]. These
are the design rows' load columns and the loads block of an in-process
study's report.
"""
from __future__ import annotations

from crane_twin.fatigue.rainflow import CycleError, count_cycles, damage_equivalent_range
from crane_twin.model.loads import bending_moment, force_magnitude
from crane_twin.robot.frames import CRANE_JOINTS

__all__ = ["LOAD_COLUMNS", "load_figures"]


def _load_columns():
    cols = []
    for joint in CRANE_JOINTS:
        cols += [f"force_max_{joint}", f"moment_max_{joint}", f"del_m3_{joint}", f"del_m5_{joint}",
                 f"del_m3_bending_{joint}", f"del_m5_bending_{joint}"]
    return tuple(cols)


#: The joint-load columns of a row (module docstring), joint by joint.
LOAD_COLUMNS = _load_columns()


def _del(history, m):
    """DEL_m [unit of history] of one load history; None when it holds no cycle (a joint at rest)."""
    try:
        return damage_equivalent_range(count_cycles(history), m)
    except CycleError:
        return None


def load_figures(result) -> dict:
    """The :data:`LOAD_COLUMNS` of a :class:`SimulationResult` (module docstring)."""
    force = force_magnitude(result.reaction_force)
    moment = force_magnitude(result.reaction_moment)
    bending = bending_moment(result.reaction_moment)
    out = {}
    for j, joint in enumerate(CRANE_JOINTS):
        out[f"force_max_{joint}"] = float(force[:, j].max())
        out[f"moment_max_{joint}"] = float(moment[:, j].max())
        for m in (3, 5):
            out[f"del_m{m}_{joint}"] = _del(force[:, j], m)
            out[f"del_m{m}_bending_{joint}"] = _del(bending[:, j], m)
    return out
