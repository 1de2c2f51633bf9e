"""LuGre on the canonical single-mass tests (Canudas de Wit et al. 1995 parameters)."""
import numpy as np
import pytest

from crane_twin.kernels import lugre_advance, lugre_stage
from crane_twin.model.lugre import (
    CANUDAS_1995,
    friction_row,
    prescribed_motion_force,
    spring_pulled_mass,
    steady_state_force,
)

C = CANUDAS_1995
PRM = friction_row(C["sigma0"], C["sigma1"], C["sigma2"], C["Fc"], C["Fs"], C["vs"])
H = 1e-4


@pytest.mark.parametrize("v", [-0.05, -2e-3, 2e-4, 1e-3, 3e-3, 0.01, 0.1, 1.0])
def test_stribeck_steady_state(v):
    n = 20000  # 2 s at constant velocity
    x = v * H / 2 * np.arange(2 * n + 1)
    force = prescribed_motion_force(x, H, PRM)[-1]
    expected = steady_state_force(v, C["sigma2"], C["Fc"], C["Fs"], C["vs"])
    assert force == pytest.approx(expected, rel=1e-6)


def test_stribeck_curve_has_its_shape():
    v = np.array([1e-4, 1e-3, 3e-3, 1.0])
    f = steady_state_force(v, C["sigma2"], C["Fc"], C["Fs"], C["vs"])
    assert f[0] == pytest.approx(C["Fs"], rel=1e-2)  # static level at creep speed
    assert np.all(np.diff(f[:3]) < 0)  # Stribeck dip
    assert f[3] > f[2]  # viscous rise


def test_presliding_stiffness_is_sigma0():
    """A micro-displacement far below the sliding limit g/σ0 behaves like a spring σ0."""
    n = 1000
    t = H / 2 * np.arange(2 * n + 1)
    amplitude = 1e-9  # [m], g/σ0 = 1e-5 m
    x = amplitude * 0.5 * (1 - np.cos(np.pi * t / t[-1]))  # smooth rest-to-rest ramp
    force = prescribed_motion_force(x, H, PRM)
    assert force[-1] / amplitude == pytest.approx(C["sigma0"], rel=1e-3)
    # and returning to zero gives (almost) zero force: elastic, not sliding
    back = prescribed_motion_force(x[::-1] - x[-1], H, PRM)
    assert abs(back[-1] + force[-1]) < 1e-3 * force[-1]


def test_stick_slip_of_a_spring_pulled_mass():
    """1 kg on a 2 N/m spring pulled at 0.1 m/s: the classic stick-slip limit cycle."""
    r = spring_pulled_mass(1.0, 2.0, 0.1, 30.0, PRM)
    t, v, f = r[:, 0], r[:, 2], r[:, 3]
    late = t > 10.0
    sticking = np.abs(v[late]) < 1e-3
    slipping = v[late] > 0.2
    assert sticking.mean() > 0.2 and slipping.any()
    slips = np.sum(np.diff(slipping.astype(int)) == 1)
    assert slips >= 2  # a repeating cycle, not a single transient
    # break-away near F_S, sliding near F_C (Stribeck)
    assert f[late].max() == pytest.approx(C["Fs"], abs=0.05)
    assert f[late][slipping].min() < 1.1 * C["Fc"]
    assert np.all(np.isfinite(r))


def test_bristle_update_stable_for_stiff_relaxation():
    """λh = σ0|v|h/g far beyond RK4's limit: z stays within the bounds |z| <= g/σ0."""
    prm = friction_row(1e9, 0.0, 0.0, 0.1, 0.15, 5e-3)
    z = 0.0
    for v in (1.0, -1.0, 0.3, 1e-6, -2.0):
        for _ in range(10):
            f, mu, z, zd = lugre_stage(v, z, H, 1.0, prm, 1)
            assert abs(z) <= 0.15 / 1e9 * (1 + 1e-12)
        assert np.sign(f) == np.sign(v)


def test_coefficient_reading_scales_with_normal_load():
    prm = friction_row(1e5, 5.0, 0.0, 0.1, 0.2, 5e-3)
    z = 0.0
    for _ in range(2000):
        f_c, mu_c, z, _ = lugre_stage(0.1, z, H, 2000.0, prm, 0)
    assert mu_c == pytest.approx(0.1, rel=1e-9)
    assert f_c == pytest.approx(0.1 * 2000.0, rel=1e-9)


@pytest.mark.parametrize("nload, cap", [(2000.0, np.inf), (2000.0, 1e7), (5e4, 2e9)])
def test_coefficient_reading_presliding_stiffness_is_bounded(nload, cap):
    """Small displacement: dF/dx = σ0·N, or the cap (friction.presliding_stiffness_max) when σ0·N exceeds it;
    steady sliding still gives μk N whether the cap binds or not."""
    prm = friction_row(1e5, 5.0, 0.0, 0.1, 0.2, 5e-3)
    prm[10] = cap
    expected = min(1e5 * nload, cap)
    dx = 1e-10  # far inside pre-sliding (break-away at ~μs N / stiffness >= 2e-6)
    n = 10
    v = dx / (n * H)
    z = 0.0
    for _ in range(n):
        z = lugre_advance(v, z, H, nload, prm, 0)
    f = lugre_stage(0.0, z, 0.0, nload, prm, 0)[0]  # at rest: σ0' z only
    assert f / dx == pytest.approx(expected, rel=1e-3)
    for _ in range(5000):
        f_s, mu_s, z, _ = lugre_stage(0.1, z, H, nload, prm, 0)
    assert f_s == pytest.approx(0.1 * nload, rel=1e-9)
