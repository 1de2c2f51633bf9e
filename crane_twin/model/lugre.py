"""LuGre friction (paper eq. 2.1) on a single mass: the canonical checks.

The crane core and these helpers share ``lugre_stage`` of ``core/friction.hpp``
(the exact frozen-velocity update of the bristle state), so the single-mass
tests exercise the very code the crane runs; the single-mass loops are
``core/single_mass.hpp``. Parameters are given as a
``fric`` row ``(enabled, σ0, σ1, σ2, μk, μs, v_S, r, axial, span, cap, 0, 0)`` with the
force reading and a unit normal load, i.e. μk = F_C and μs = F_S in newtons.
"""
from __future__ import annotations

import numpy as np

from crane_twin import kernels

__all__ = ["friction_row", "stribeck_force", "steady_state_force", "prescribed_motion_force", "spring_pulled_mass",
           "CANUDAS_1995"]

#: Canudas de Wit et al. (1995) single-mass parameters: σ0 [N/m], σ1 [N·s/m], σ2 [N·s/m], F_C, F_S [N], v_S [m/s].
CANUDAS_1995 = {"sigma0": 1e5, "sigma1": np.sqrt(1e5), "sigma2": 0.4, "Fc": 1.0, "Fs": 1.5, "vs": 1e-3}


def friction_row(sigma0, sigma1, sigma2, Fc, Fs, vs):
    """A kernel ``fric`` row for a single mass (force reading, unit normal load)."""
    return np.array([1.0, sigma0, sigma1, sigma2, Fc, Fs, vs, 1.0, 0.0, 1.0, np.inf, 0.0, 0.0])


def stribeck_force(v, Fc, Fs, vs):
    """g(v) = F_C + (F_S - F_C) exp(-(v/v_S)^2) [N]."""
    return Fc + (Fs - Fc) * np.exp(-(np.asarray(v) / vs) ** 2)


def steady_state_force(v, sigma2, Fc, Fs, vs):
    """Steady sliding friction F_ss(v) = sgn(v) g(v) + σ2 v [N]."""
    v = np.asarray(v, float)
    return np.sign(v) * stribeck_force(v, Fc, Fs, vs) + sigma2 * v


def prescribed_motion_force(x_half_steps, h, prm):
    """Friction force [N] at the end of each step for a prescribed displacement [m] sampled at half steps."""
    return kernels.prescribed_motion(np.ascontiguousarray(x_half_steps, float), float(h), np.ascontiguousarray(prm, float))


def spring_pulled_mass(m, k, v_pull, duration, prm, h=1e-4):
    """Mass m [kg] on a spring k [N/m] whose end moves at v_pull [m/s], with LuGre friction.

    Integrated like the crane: RK4 for (x, v), exact frozen-velocity update of z.

    Returns
    -------
    array (n, 4): time [s], position [m], velocity [m/s], friction force [N].
    """
    n = int(round(duration / h))
    return kernels.spring_pulled_mass(float(m), float(k), float(v_pull), n, float(h), np.ascontiguousarray(prm, float))
