"""The compiled kernel of :class:`crane_twin.setpoints.SetpointInterpolator`.

Kept apart from ``setpoints.py`` so that a process which finds the kernel
compiled ahead of time (:mod:`crane_twin.model.kernels`) imports neither
numba nor this file.
"""
from numba import njit

__all__ = ["evaluate_knots"]


@njit(cache=True, error_model="numpy")
def evaluate_knots(kt, kp, kv, ka, t_ns, pos, vel, acc):
    """Fill ``pos``, ``vel``, ``acc`` (m, n_drives) at times ``t_ns`` (m,) [ns] from knots.

    Compiled because the node samples 81 half-step times per 40-step block,
    where numpy's masks, fancy indexing and ~40 temporaries of
    :func:`quintic_hermite` cost ~0.13 ms a call against ~6 us here. The arithmetic is
    :func:`quintic_hermite`'s, term for term and in the same order (numba does
    not reassociate or fuse without fastmath), so the result is bit-identical
    to evaluating it with numpy; test/test_setpoints_compiled.py checks that.

    Parameters
    ----------
    kt : int64 (K,)
        Knot times [ns], strictly increasing; one knot means "hold".
    kp, kv, ka : (K, n_drives)
        Knot positions [rad | m], velocities [/s] and accelerations [/s²].
    t_ns : int64 (m,)
        Evaluation times [ns], any order.
    pos, vel, acc : (m, n_drives)
        Outputs.
    """
    nk = kt.shape[0]
    nd = kp.shape[1]
    first, last = kt[0], kt[nk - 1]
    for i in range(t_ns.shape[0]):
        t = t_ns[i]
        if t >= last or t <= first:
            # Outside the knots the setpoint holds the end value with zero rates; an
            # exact hit of the first or last of several knots keeps that knot's rates.
            k = nk - 1 if t >= last else 0
            rates = nk > 1 and (t == first or t == last)
            for j in range(nd):
                pos[i, j] = kp[k, j]
                vel[i, j] = kv[k, j] if rates else 0.0
                acc[i, j] = ka[k, j] if rates else 0.0
            continue
        # Segment [kt[k], kt[k+1]) holding t, as searchsorted(kt, t, "right") - 1.
        lo, hi = 0, nk - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if kt[mid] <= t:
                lo = mid
            else:
                hi = mid
        k = lo
        # Times relative to the segment start in seconds, from exact integer differences.
        h = (kt[k + 1] - kt[k]) * 1e-9
        tau = (t - kt[k]) * 1e-9
        s = tau / h  # quintic_hermite's (t - t0) / h with t0 = 0.0, exactly
        s2 = s * s
        s3 = s2 * s
        s4 = s3 * s
        s5 = s4 * s
        h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
        h1 = s - 6 * s3 + 8 * s4 - 3 * s5
        h2 = 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
        h3 = 10 * s3 - 15 * s4 + 6 * s5
        h4 = -4 * s3 + 7 * s4 - 3 * s5
        h5 = 0.5 * (s3 - 2 * s4 + s5)
        d0 = -30 * s2 + 60 * s3 - 30 * s4
        d1 = 1 - 18 * s2 + 32 * s3 - 15 * s4
        d2 = 0.5 * (2 * s - 9 * s2 + 12 * s3 - 5 * s4)
        d4 = -12 * s2 + 28 * s3 - 15 * s4
        d5 = 0.5 * (3 * s2 - 8 * s3 + 5 * s4)
        e0 = -60 * s + 180 * s2 - 120 * s3
        e1 = -36 * s + 96 * s2 - 60 * s3
        e2 = 0.5 * (2 - 18 * s + 36 * s2 - 20 * s3)
        e4 = -24 * s + 84 * s2 - 60 * s3
        e5 = 0.5 * (6 * s - 24 * s2 + 20 * s3)
        for j in range(nd):
            p0, v0, a0 = kp[k, j], kv[k, j], ka[k, j]
            p1, v1, a1 = kp[k + 1, j], kv[k + 1, j], ka[k + 1, j]
            pos[i, j] = h0 * p0 + h1 * h * v0 + h2 * h * h * a0 + h3 * p1 + h4 * h * v1 + h5 * h * h * a1
            vel[i, j] = (d0 * p0 - d0 * p1) / h + d1 * v0 + d2 * h * a0 + d4 * v1 + d5 * h * a1
            acc[i, j] = (e0 * p0 - e0 * p1) / (h * h) + (e1 * v0 + e4 * v1) / h + e2 * a0 + e5 * a1
