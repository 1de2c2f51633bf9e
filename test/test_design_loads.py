"""Joint loads in design-study rows: the columns, their figures, and their use as objectives."""
from types import SimpleNamespace

import numpy as np
import pytest

from crane_twin.design.optimize import INDICES, parse_constraint, parse_objective
from crane_twin.design.record import INDEX_COLUMNS, LOAD_COLUMNS, load_figures
from crane_twin.design.report import check_objectives
from crane_twin.robot.frames import CRANE_JOINTS


def test_every_joint_has_peaks_and_dels_and_they_are_indices():
    for joint in CRANE_JOINTS:
        for name in (f"force_max_{joint}", f"moment_max_{joint}", f"del_m3_{joint}", f"del_m5_{joint}",
                     f"del_m3_bending_{joint}", f"del_m5_bending_{joint}"):
            assert name in LOAD_COLUMNS and name in INDEX_COLUMNS and name in INDICES
    assert parse_objective("del_m3_psi_c2:max").index == "del_m3_psi_c2"
    assert parse_constraint("del_m5_bending_psi_c1<=2e4").limit == 2e4
    assert check_objectives("sv_rms,del_m3_psi_c2") == ("sv_rms", "del_m3_psi_c2")
    with pytest.raises(Exception, match="del_m3_psi_c2"):  # the message lists the new columns
        parse_objective("del_m4_psi_c2")


def test_load_figures_of_known_histories():
    """|F| = 1e4 + 3e3 cos over 10 periods: DEL_m = 6e3 (10/2e6)^(1/m); bending from M_x, M_y only."""
    t = np.linspace(0.0, 10.0, 2001)
    n = t.size
    force = np.zeros((n, 7, 3))
    moment = np.zeros((n, 7, 3))
    force[:, :, 2] = (1e4 + 3e3 * np.cos(2 * np.pi * t))[:, None]
    moment[:, :, 0] = (4e2 * np.cos(2 * np.pi * t))[:, None]
    moment[:, :, 1] = 3e2 * np.cos(2 * np.pi * t)[:, None]
    moment[:, :, 2] = 1e5 * np.sin(2 * np.pi * 3 * t)[:, None]  # the joint's own axis: not bending
    figures = load_figures(SimpleNamespace(reaction_force=force, reaction_moment=moment))
    for m in (3, 5):
        assert figures[f"del_m{m}_psi_c2"] == pytest.approx(6e3 * (10 / 2e6) ** (1 / m), rel=1e-12)
    # |M_xy| = 500 |cos|: twice the frequency, 20 cycles of range 500
    assert figures["del_m3_bending_psi_c2"] == pytest.approx(500 * (20 / 2e6) ** (1 / 3), rel=1e-9)
    assert figures["force_max_psi_c1"] == pytest.approx(1.3e4)
    assert figures["moment_max_psi_c7"] == pytest.approx(np.sqrt(5e2 ** 2 + 1e10), rel=1e-3)
