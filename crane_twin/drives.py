"""Drive functions of the operating cycle's motions: the velocity-profile family and time scaling.

Each of the cycle's four motions (``slew``, the jib's ``lift`` and ``lower``,
the ``telescope``) runs rest to rest from its first to its last knot. Its
``cycle.profile.<motion>`` keys choose

- ``shape``: ``quintic``, the paper's cycle as given (rest-to-rest quintics,
  the slew two of them joined at its 90° knot), or ``s_curve``, a
  jerk-limited S-curve: piecewise-constant jerk ±J (the ``jerk`` key),
  trapezoidal acceleration, triangular velocity (no cruise), the smallest
  peak acceleration that J allows in the motion's duration T:
  ``t_j = T/4 - sqrt(T²/16 - 2D/(J T))`` of jerk, ``T/2 - 2 t_j`` of constant
  acceleration ``A = J t_j``, then the mirror image; it exists for
  ``J >= 32 D / T³`` (the triangular acceleration, t_j = T/4) and tends to
  the bang-bang profile (A = 4D/T²) as J grows; the slew's 90° knot is then
  its midpoint in time;
- ``time_scale`` s: the motion takes s times as long, from the same start
  (knot times t0 + s (t - t0); the quintic's knot rates divided by s and its
  accelerations by s²).

The S-curve is written as knots at its segment ends with their exact
position, velocity and acceleration; between knots the setpoint
interpolator's quintic Hermite reproduces a cubic exactly, so the S-curve is
followed without error. No model import here: the parameter validation
(:mod:`crane_twin.model.parameters`) and the cycle (:mod:`crane_twin.cycle`) both use it.
"""
from __future__ import annotations

import math

__all__ = ["MOTIONS", "motion_spans", "motion_distance", "s_curve_min_jerk", "s_curve_knots", "shaped_knots"]

MOTIONS = ("slew", "lift", "lower", "telescope")


def _raw_span(cyc, motion):
    key = {"slew": "slew_times", "lift": "lift_times", "lower": "lower_times", "telescope": "telescope_times"}[motion]
    times = cyc[key]
    return float(times[0]), float(times[-1])


def motion_spans(cyc) -> dict:
    """``{motion: (start, end)}`` [s] of the four motions with their time scales applied."""
    out = {}
    for motion in MOTIONS:
        t0, t1 = _raw_span(cyc, motion)
        out[motion] = (t0, t0 + cyc["profile"][motion]["time_scale"] * (t1 - t0))
    return out


def motion_distance(cyc, motion) -> float:
    """|travel| of a motion [rad | m]."""
    pair = {"slew": cyc["slew"], "lift": cyc["jib"], "lower": cyc["jib"], "telescope": cyc["telescope"]}[motion]
    return abs(float(pair[1]) - float(pair[0]))


def s_curve_min_jerk(distance, duration) -> float:
    """The smallest jerk [unit/s³] of an S-curve over ``distance`` in ``duration`` [s]: 32 D / T³."""
    return 32.0 * float(distance) / float(duration) ** 3


def s_curve_knots(t0, duration, p0, p1, jerk):
    """Knots ``[(t, pos, vel, acc)]`` of the S-curve from p0 at rest (t0) to p1 at rest (t0 + duration).

    Raises
    ------
    ValueError
        ``jerk`` below :func:`s_curve_min_jerk` (the caller validates first).
    """
    distance = abs(p1 - p0)
    sign = 1.0 if p1 >= p0 else -1.0
    T = float(duration)
    if distance == 0.0:
        return [(t0, p0, 0.0, 0.0), (t0 + T, p1, 0.0, 0.0)]
    disc = T * T / 16.0 - 2.0 * distance / (jerk * T)
    if disc < -1e-12 * T * T:
        raise ValueError(f"jerk {jerk:g} below the S-curve's minimum {s_curve_min_jerk(distance, T):g}")
    tj = T / 4.0 - math.sqrt(max(disc, 0.0))
    ta = T / 2.0 - 2.0 * tj
    segments = ((jerk, tj), (0.0, ta), (-jerk, tj), (-jerk, tj), (0.0, ta), (jerk, tj))
    knots = [(t0, p0, 0.0, 0.0)]
    t = p = v = a = 0.0
    for j, d in segments:
        if d <= 0.0:
            continue
        p += v * d + a * d * d / 2.0 + j * d ** 3 / 6.0
        v += a * d + j * d * d / 2.0
        a += j * d
        t += d
        knots.append((t0 + t, p0 + sign * p, sign * v, sign * a))
    knots[-1] = (t0 + T, p1, 0.0, 0.0)  # the closed form's end, without the sums' round-off
    return knots


def shaped_knots(cyc, motion, knots):
    """A motion's knots ``[(t, pos, vel, acc)]`` (the quintic cycle's) under its profile keys."""
    prof = cyc["profile"][motion]
    t0, s = knots[0][0], prof["time_scale"]
    if prof["shape"] == "s_curve":
        return s_curve_knots(t0, s * (knots[-1][0] - t0), knots[0][1], knots[-1][1], prof["jerk"])
    return [(t0 + s * (t - t0), p, v / s, a / (s * s)) for t, p, v, a in knots]
