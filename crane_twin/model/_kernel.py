"""Fast path: world-frame recursive dynamics of the 19-DOF crane, compiled by numba.

Spatial vectors are 6-vectors in world (Plücker) coordinates at the world
origin: motion (ω, v_O), force (n_O, f). The base and the seat are floating
bodies whose yaw-pitch-roll coordinates are written as chains of six virtual
joints (x, y, z prismatic along the world axes, then ψ about z, θ about the
rotated y, φ about the body x), so T(b) and T(s) are exactly the paper's
matrices. Base + crane form one serial chain of 13 joints (chain bodies 0..4
massless, 5 = base, 6..12 = links (c,1)..(c,7)); the seat is a separate chain
of 6 joints (body 5 = seat). The mass matrix comes from the composite-rigid-
body algorithm, the bias (Coriolis, centrifugal, gravity, springs) from
recursive Newton-Euler with q̈ = 0, and joint reactions from the same
backward pass. Everything a step needs runs in here, over a block of steps.

Array layouts (built by ``crane_twin.model.arrays``):

bodies (9, 13)   mass, com (3, body frame), inertia about com (3x3, body frame);
                 rows: base, links 1..7, seat
lengths (4,)     l(c,1), l(c,2), l(c,5), l(c,6)
bsup (8, 12)     base point (base frame), ground anchor (world), stiffness xyz, damping xyz
ssup (4, 12)     seat point (seat frame), column point (column frame), stiffness xyz, damping xyz
drv (7, 3)       driven flag, stiffness, damping per crane joint
fric (7, 13)     enabled, sigma0, sigma1, sigma2, mu_k, mu_s, v_S, radius, axial factor, span,
                 pre-sliding stiffness cap (coefficient reading), and for the telescope
                 (row 3) the front pad's distance from the jib pivot and the telescope length
pts (4, 4)       carrier (0 column, 1 seat), point (3, carrier frame)
misc (4,)        g, reading (0 coefficient, 1 force), loop tolerance, max loop iterations
"""
import numpy as np
from numba import njit

NQ = 19
NC = 13  # base + crane chain
NS = 6  # seat chain
DRIVEN = np.array([0, 1, 2, 3, 6], dtype=np.int64)  # crane joints with a drive (order of DRIVE_NAMES)
PRISMATIC = 3  # crane joint z(c,4)


# ---------------------------------------------------------------- kinematics
@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def euler_rotation(psi, theta, phi, R):
    """R = Rz(psi) Ry(theta) Rx(phi), the paper's T(b), T(s) rotation part."""
    cps, sps = np.cos(psi), np.sin(psi)
    cth, sth = np.cos(theta), np.sin(theta)
    cph, sph = np.cos(phi), np.sin(phi)
    R[0, 0] = cps * cth
    R[0, 1] = cps * sth * sph - sps * cph
    R[0, 2] = cps * sth * cph + sps * sph
    R[1, 0] = sps * cth
    R[1, 1] = sps * sth * sph + cps * cph
    R[1, 2] = sps * sth * cph - cps * sph
    R[2, 0] = -sth
    R[2, 1] = cth * sph
    R[2, 2] = cth * cph


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def frames(q, lengths, Rf, pf):
    """World frames of base (0), links 1..7 (1..7) and seat (8): Rf (9,3,3), pf (9,3).

    T(c,l) = T(c,l-1) T~(c,l) written out column by column: each T~ is a fixed
    signed permutation times a rotation about its z axis (or a translation
    along it), so the product needs no general 3x3 multiplication. A test
    checks the result against the printed matrices (crane_twin.model.reference).
    """
    euler_rotation(q[3], q[4], q[5], Rf[0])
    for i in range(3):
        pf[0, i] = q[i]
    l1, l2, l5, l6 = lengths[0], lengths[1], lengths[2], lengths[3]
    for link in range(1, 8):
        P = link - 1
        c = np.cos(q[5 + link])
        s = np.sin(q[5 + link])
        for i in range(3):
            x, y, z = Rf[P, i, 0], Rf[P, i, 1], Rf[P, i, 2]
            if link == 1 or link == 3:  # Rz(q)
                Rf[link, i, 0] = c * x + s * y
                Rf[link, i, 1] = -s * x + c * y
                Rf[link, i, 2] = z
            elif link == 2:  # Rx(+90°) Rz(q)
                Rf[link, i, 0] = c * x + s * z
                Rf[link, i, 1] = -s * x + c * z
                Rf[link, i, 2] = -y
            elif link == 4:  # Rx(+90°), slide along the new z
                Rf[link, i, 0] = x
                Rf[link, i, 1] = z
                Rf[link, i, 2] = -y
            else:  # 5, 6, 7: Rx(-90°) Rz(q)
                Rf[link, i, 0] = c * x - s * z
                Rf[link, i, 1] = -s * x - c * z
                Rf[link, i, 2] = y
            base = pf[P, i]
            if link == 2:
                base += l1 * z
            elif link == 3:
                base += l2 * x
            elif link == 4:
                base -= q[9] * y
            elif link == 6:
                base += l5 * x
            elif link == 7:
                base += l6 * y
            pf[link, i] = base
    euler_rotation(q[16], q[17], q[18], Rf[8])
    for i in range(3):
        pf[8, i] = q[13 + i]


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _floating_axes(psi, R, p, S):
    """Six motion columns of a yaw-pitch-roll floating body (rows of S)."""
    for j in range(3):
        for k in range(6):
            S[j, k] = 0.0
        S[j, 3 + j] = 1.0
    # psi about world z, theta about Rz(psi) y, phi about the body x, all through p
    _set_revolute_rows(S, 3, 0.0, 0.0, 1.0, p)
    _set_revolute_rows(S, 4, -np.sin(psi), np.cos(psi), 0.0, p)
    _set_revolute_rows(S, 5, R[0, 0], R[1, 0], R[2, 0], p)


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _set_revolute_rows(S, row, u0, u1, u2, p):
    S[row, 0] = u0
    S[row, 1] = u1
    S[row, 2] = u2
    S[row, 3] = p[1] * u2 - p[2] * u1
    S[row, 4] = p[2] * u0 - p[0] * u2
    S[row, 5] = p[0] * u1 - p[1] * u0


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def motion_axes(q, Rf, pf, Sc, Ss):
    """Motion subspace columns (world Plücker) of the 13 chain joints and 6 seat joints."""
    _floating_axes(q[3], Rf[0], pf[0], Sc)
    for link in range(1, 8):
        row = 5 + link
        u0, u1, u2 = Rf[link, 0, 2], Rf[link, 1, 2], Rf[link, 2, 2]
        if link == 4:
            Sc[row, 0] = 0.0
            Sc[row, 1] = 0.0
            Sc[row, 2] = 0.0
            Sc[row, 3] = u0
            Sc[row, 4] = u1
            Sc[row, 5] = u2
        else:
            _set_revolute_rows(Sc, row, u0, u1, u2, pf[link])
    _floating_axes(q[16], Rf[8], pf[8], Ss)


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def spatial_inertia(body, R, p, I6):
    """World spatial inertia about the world origin of a body row of ``bodies``, compact.

    The 6x6 matrix [[Ī, m [c x]], [m [c x]^T, m 1]] has only 10 distinct
    numbers; I6 (13,) receives m [kg], h = m c [kg·m] (c the world CoM) and
    Ī [kg·m²] (3x3 row-major, about the world origin, symmetric). Products
    with it take 24 multiplications instead of 36 (:func:`_inertia_times`).
    """
    m = body[0]
    c0 = p[0] + R[0, 0] * body[1] + R[0, 1] * body[2] + R[0, 2] * body[3]
    c1 = p[1] + R[1, 0] * body[1] + R[1, 1] * body[2] + R[1, 2] * body[3]
    c2 = p[2] + R[2, 0] * body[1] + R[2, 1] * body[2] + R[2, 2] * body[3]
    I6[0] = m
    I6[1] = m * c0
    I6[2] = m * c1
    I6[3] = m * c2
    # Rotational inertia about the CoM in world axes, R (Ic R^T), into Ī: the
    # product T = Ic R^T first (27 multiplications), then the upper triangle of R T (18).
    t00 = body[4] * R[0, 0] + body[5] * R[0, 1] + body[6] * R[0, 2]
    t01 = body[4] * R[1, 0] + body[5] * R[1, 1] + body[6] * R[1, 2]
    t02 = body[4] * R[2, 0] + body[5] * R[2, 1] + body[6] * R[2, 2]
    t10 = body[7] * R[0, 0] + body[8] * R[0, 1] + body[9] * R[0, 2]
    t11 = body[7] * R[1, 0] + body[8] * R[1, 1] + body[9] * R[1, 2]
    t12 = body[7] * R[2, 0] + body[8] * R[2, 1] + body[9] * R[2, 2]
    t20 = body[10] * R[0, 0] + body[11] * R[0, 1] + body[12] * R[0, 2]
    t21 = body[10] * R[1, 0] + body[11] * R[1, 1] + body[12] * R[1, 2]
    t22 = body[10] * R[2, 0] + body[11] * R[2, 1] + body[12] * R[2, 2]
    I6[4] = R[0, 0] * t00 + R[0, 1] * t10 + R[0, 2] * t20
    I6[5] = R[0, 0] * t01 + R[0, 1] * t11 + R[0, 2] * t21
    I6[6] = R[0, 0] * t02 + R[0, 1] * t12 + R[0, 2] * t22
    I6[8] = R[1, 0] * t01 + R[1, 1] * t11 + R[1, 2] * t21
    I6[9] = R[1, 0] * t02 + R[1, 1] * t12 + R[1, 2] * t22
    I6[12] = R[2, 0] * t02 + R[2, 1] * t12 + R[2, 2] * t22
    I6[7] = I6[5]
    I6[10] = I6[6]
    I6[11] = I6[9]
    cc = c0 * c0 + c1 * c1 + c2 * c2
    # parallel-axis term m (|c|^2 1 - c c^T)
    I6[4] += m * (cc - c0 * c0)
    I6[8] += m * (cc - c1 * c1)
    I6[12] += m * (cc - c2 * c2)
    I6[5] -= m * c0 * c1
    I6[7] -= m * c0 * c1
    I6[6] -= m * c0 * c2
    I6[10] -= m * c0 * c2
    I6[9] -= m * c1 * c2
    I6[11] -= m * c1 * c2


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _inertia_times(I, x0, x1, x2, x3, x4, x5):
    """Spatial inertia (compact, :func:`spatial_inertia`) times the motion vector (ω, v).

    Returns (Ī ω + h x v, m v - h x ω), the 6x6 product written out.
    """
    m, h0, h1, h2 = I[0], I[1], I[2], I[3]
    n0 = I[4] * x0 + I[5] * x1 + I[6] * x2 + (h1 * x5 - h2 * x4)
    n1 = I[7] * x0 + I[8] * x1 + I[9] * x2 + (h2 * x3 - h0 * x5)
    n2 = I[10] * x0 + I[11] * x1 + I[12] * x2 + (h0 * x4 - h1 * x3)
    f0 = m * x3 - (h1 * x2 - h2 * x1)
    f1 = m * x4 - (h2 * x0 - h0 * x2)
    f2 = m * x5 - (h0 * x1 - h1 * x0)
    return n0, n1, n2, f0, f1, f2


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _point_velocity(V, P, out):
    """Velocity of the body point at world position P: v_O + ω x P."""
    out[0] = V[3] + V[1] * P[2] - V[2] * P[1]
    out[1] = V[4] + V[2] * P[0] - V[0] * P[2]
    out[2] = V[5] + V[0] * P[1] - V[1] * P[0]


# ---------------------------------------------------------------- force elements
@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def support_wrenches(Rf, pf, Vc, Vs, bsup, ssup, W):
    """External wrenches of the 8 base supports and 4 seat supports; returns their potential energy [J].

    W rows: 0 on the base (chain body 5), 1 on the column (chain body 6),
    2 on the seat. Base: 1-D spring-dampers per world axis between the base
    point and its ground anchor. Seat: per column-frame axis between the seat
    point and its column point; the force acts on the seat at the seat point
    and, with opposite sign, on the column at the same point (the exact
    virtual work of e = R_c^T (P_s - P_c), so the pair is conservative).
    """
    energy = 0.0
    for r in range(3):
        for k in range(6):
            W[r, k] = 0.0
    w0, w1, w2, v0, v1, v2 = Vc[5, 0], Vc[5, 1], Vc[5, 2], Vc[5, 3], Vc[5, 4], Vc[5, 5]
    for i in range(bsup.shape[0]):
        b0, b1, b2 = bsup[i, 0], bsup[i, 1], bsup[i, 2]
        P0 = pf[0, 0] + Rf[0, 0, 0] * b0 + Rf[0, 0, 1] * b1 + Rf[0, 0, 2] * b2
        P1 = pf[0, 1] + Rf[0, 1, 0] * b0 + Rf[0, 1, 1] * b1 + Rf[0, 1, 2] * b2
        P2 = pf[0, 2] + Rf[0, 2, 0] * b0 + Rf[0, 2, 1] * b1 + Rf[0, 2, 2] * b2
        e0, e1, e2 = P0 - bsup[i, 3], P1 - bsup[i, 4], P2 - bsup[i, 5]
        F0 = -(bsup[i, 6] * e0 + bsup[i, 9] * (v0 + w1 * P2 - w2 * P1))
        F1 = -(bsup[i, 7] * e1 + bsup[i, 10] * (v1 + w2 * P0 - w0 * P2))
        F2 = -(bsup[i, 8] * e2 + bsup[i, 11] * (v2 + w0 * P1 - w1 * P0))
        energy += 0.5 * (bsup[i, 6] * e0 * e0 + bsup[i, 7] * e1 * e1 + bsup[i, 8] * e2 * e2)
        W[0, 0] += P1 * F2 - P2 * F1
        W[0, 1] += P2 * F0 - P0 * F2
        W[0, 2] += P0 * F1 - P1 * F0
        W[0, 3] += F0
        W[0, 4] += F1
        W[0, 5] += F2
    Rc = Rf[1]
    sw0, sw1, sw2, sv0, sv1, sv2 = Vs[5, 0], Vs[5, 1], Vs[5, 2], Vs[5, 3], Vs[5, 4], Vs[5, 5]
    cw0, cw1, cw2, cv0, cv1, cv2 = Vc[6, 0], Vc[6, 1], Vc[6, 2], Vc[6, 3], Vc[6, 4], Vc[6, 5]
    for i in range(ssup.shape[0]):
        a0, a1, a2 = ssup[i, 0], ssup[i, 1], ssup[i, 2]
        c0, c1, c2 = ssup[i, 3], ssup[i, 4], ssup[i, 5]
        P0 = pf[8, 0] + Rf[8, 0, 0] * a0 + Rf[8, 0, 1] * a1 + Rf[8, 0, 2] * a2
        P1 = pf[8, 1] + Rf[8, 1, 0] * a0 + Rf[8, 1, 1] * a1 + Rf[8, 1, 2] * a2
        P2 = pf[8, 2] + Rf[8, 2, 0] * a0 + Rf[8, 2, 1] * a1 + Rf[8, 2, 2] * a2
        d0 = P0 - (pf[1, 0] + Rc[0, 0] * c0 + Rc[0, 1] * c1 + Rc[0, 2] * c2)
        d1 = P1 - (pf[1, 1] + Rc[1, 0] * c0 + Rc[1, 1] * c1 + Rc[1, 2] * c2)
        d2 = P2 - (pf[1, 2] + Rc[2, 0] * c0 + Rc[2, 1] * c1 + Rc[2, 2] * c2)
        # relative velocity of the seat point and the column point coinciding with it
        u0 = (sv0 + sw1 * P2 - sw2 * P1) - (cv0 + cw1 * P2 - cw2 * P1)
        u1 = (sv1 + sw2 * P0 - sw0 * P2) - (cv1 + cw2 * P0 - cw0 * P2)
        u2 = (sv2 + sw0 * P1 - sw1 * P0) - (cv2 + cw0 * P1 - cw1 * P0)
        e0 = Rc[0, 0] * d0 + Rc[1, 0] * d1 + Rc[2, 0] * d2
        e1 = Rc[0, 1] * d0 + Rc[1, 1] * d1 + Rc[2, 1] * d2
        e2 = Rc[0, 2] * d0 + Rc[1, 2] * d1 + Rc[2, 2] * d2
        ed0 = Rc[0, 0] * u0 + Rc[1, 0] * u1 + Rc[2, 0] * u2
        ed1 = Rc[0, 1] * u0 + Rc[1, 1] * u1 + Rc[2, 1] * u2
        ed2 = Rc[0, 2] * u0 + Rc[1, 2] * u1 + Rc[2, 2] * u2
        f0 = ssup[i, 6] * e0 + ssup[i, 9] * ed0
        f1 = ssup[i, 7] * e1 + ssup[i, 10] * ed1
        f2 = ssup[i, 8] * e2 + ssup[i, 11] * ed2
        energy += 0.5 * (ssup[i, 6] * e0 * e0 + ssup[i, 7] * e1 * e1 + ssup[i, 8] * e2 * e2)
        F0 = Rc[0, 0] * f0 + Rc[0, 1] * f1 + Rc[0, 2] * f2
        F1 = Rc[1, 0] * f0 + Rc[1, 1] * f1 + Rc[1, 2] * f2
        F2 = Rc[2, 0] * f0 + Rc[2, 1] * f1 + Rc[2, 2] * f2
        n0 = P1 * F2 - P2 * F1
        n1 = P2 * F0 - P0 * F2
        n2 = P0 * F1 - P1 * F0
        W[1, 0] += n0
        W[1, 1] += n1
        W[1, 2] += n2
        W[1, 3] += F0
        W[1, 4] += F1
        W[1, 5] += F2
        W[2, 0] -= n0
        W[2, 1] -= n1
        W[2, 2] -= n2
        W[2, 3] -= F0
        W[2, 4] -= F1
        W[2, 5] -= F2
    return energy


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def lugre_stage(v, z0, tau, nload, prm, reading):
    """LuGre friction of one joint at a stage ``tau`` [s] into the step.

    The bristle state is advanced from its step-start value ``z0`` by the
    exact solution of ż = v - λ z at frozen velocity (λ = σ0 |v| / g):
    z(τ) = z_ss + (z0 - z_ss) e^{-λτ}, z_ss = sgn(v) g / σ0. This is
    unconditionally stable however stiff λ is.

    Parameters
    ----------
    v : joint velocity [rad/s | m/s]
    z0 : bristle state at the step start
    tau : time into the step [s]
    nload : normal load [N·m for revolute (radius times force), N prismatic]
    prm : fric row (enabled, σ0, σ1, σ2, μk, μs, vS, r, axial, span)
    reading : 0 coefficient (μ dimensionless, force = μ nload), 1 force

    Returns
    -------
    (friction torque/force, coefficient μ, z(τ), ż(τ))
    """
    g = stribeck(v, prm[4], prm[5], prm[6])
    if reading == 1:
        g = g * nload
    scale = bristle_scale(prm, nload, reading)
    return lugre_core(v, z0, tau, g, nload, prm[1] * scale, prm[2] * scale, prm[3], reading)


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def bristle_scale(prm, nload, reading):
    """Factor on Table 3's σ0 and σ1: 1, or in the coefficient reading min(1, cap / (σ0·N)).

    In the coefficient reading the bristles act on the joint with the
    pre-sliding stiffness σ0·N [N·m/rad | N/m] and damping σ1·N. A bristle
    cannot be stiffer than the contact it sits on (slide pads, bearing
    races), and RK4 at 1e-4 s cannot carry a pre-sliding mode far beyond
    ω·h ≈ 1: the cap prm[10] (``friction.presliding_stiffness_max``) bounds
    σ0·N. σ1 is scaled by the same factor, so the bristle time constant
    σ1/σ0 stays Table 3's (the contact's loss factor does not change).
    """
    if reading == 0 and nload > 0.0 and prm[1] * nload > prm[10]:
        return prm[10] / (prm[1] * nload)
    return 1.0


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def stribeck(v, mk, ms, vs):
    """g(v) = μk + (μs - μk) exp(-(v/v_S)^2)."""
    x = v / vs
    xx = x * x
    if xx > 746.0:
        # exp(-746) is below half the smallest subnormal, i.e. exactly 0.0: the
        # same number without the call (sliding joints, |v| > 27 v_S, mostly)
        return mk + (ms - mk) * 0.0
    return mk + (ms - mk) * np.exp(-xx)


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def lugre_core(v, z0, tau, g, nload, s0, s1, s2, reading):
    """:func:`lugre_stage` with the Stribeck level g already evaluated (and scaled by the load in the force reading)."""
    if v == 0.0:
        z = z0
        zd = 0.0
    elif g <= 1e-300:
        # no load, no friction capacity: the bristles relax at once
        z = 0.0
        zd = 0.0
    else:
        lam = s0 * abs(v) / g
        zss = g / s0 if v > 0.0 else -g / s0
        # at tau = 0 (the step's final evaluation) exp(-0) is exactly 1: skip the call
        decay = 1.0 if tau == 0.0 and lam < np.inf else np.exp(-lam * tau)
        z = zss + (z0 - zss) * decay
        zd = v - lam * z
    val = s0 * z + s1 * zd + s2 * v
    if reading == 1:
        force = val
        mu = val / nload if nload > 0.0 else 0.0
    else:
        mu = val
        force = val * nload
    return force, mu, z, zd


@njit(cache=True, error_model="numpy", _nrt=False)
def lugre_advance(v, z0, h, nload, prm, reading):
    """Bristle state after a full step h at mean velocity v (same exact update)."""
    return lugre_stage(v, z0, h, nload, prm, reading)[2]


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def normal_load(i, Wr, Rf, pf, fric):
    """Normal load of crane joint i (0-based) from its reaction wrench W (world, at origin).

    Revolute: r (|F_perp| + a |F_axial| + 2 |M_perp| / span) [N·m], M about
    the joint origin; prismatic: |F_perp| + 2 |M_perp| / span [N], M about the
    midpoint of the two slide pads and span their distance (if the telescope
    length fric[3, 12] > 0; else M about the tip and the fixed span fric[3, 9]).
    """
    link = i + 1
    u0, u1, u2 = Rf[link, 0, 2], Rf[link, 1, 2], Rf[link, 2, 2]
    p = pf[link]
    r = 6 + i
    f0, f1, f2 = Wr[r, 3], Wr[r, 4], Wr[r, 5]
    n0 = Wr[r, 0] - (p[1] * f2 - p[2] * f1)
    n1 = Wr[r, 1] - (p[2] * f0 - p[0] * f2)
    n2 = Wr[r, 2] - (p[0] * f1 - p[1] * f0)
    fa = f0 * u0 + f1 * u1 + f2 * u2
    fp = np.sqrt(max(f0 * f0 + f1 * f1 + f2 * f2 - fa * fa, 0.0))
    na = n0 * u0 + n1 * u1 + n2 * u2
    mp = np.sqrt(max(n0 * n0 + n1 * n1 + n2 * n2 - na * na, 0.0))
    prm = fric[i]
    if i == PRISMATIC:
        if prm[12] > 0.0:
            # Slide pads: the front pad sits in the jib mouth (prm[11] from the
            # jib pivot), the rear pad on the telescope's inner end (prm[12]
            # behind the tip). They carry the bending moment about their
            # midpoint over their distance, which shrinks as the telescope
            # extends (never below prm[9]).
            d0, d1, d2 = p[0] - pf[3, 0], p[1] - pf[3, 1], p[2] - pf[3, 2]
            ext = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)  # z_c4: pivot to tip
            rear = ext - prm[12]
            span = max(prm[11] - rear, prm[9])
            c = 0.5 * (prm[11] + rear) / ext  # pad midpoint, fraction of pivot -> tip
            pc0, pc1, pc2 = pf[3, 0] + c * d0, pf[3, 1] + c * d1, pf[3, 2] + c * d2
            m0 = Wr[r, 0] - (pc1 * f2 - pc2 * f1)
            m1 = Wr[r, 1] - (pc2 * f0 - pc0 * f2)
            m2 = Wr[r, 2] - (pc0 * f1 - pc1 * f0)
            ma = m0 * u0 + m1 * u1 + m2 * u2
            mpc = np.sqrt(max(m0 * m0 + m1 * m1 + m2 * m2 - ma * ma, 0.0))
            return fp + 2.0 * mpc / span
        return fp + 2.0 * mp / prm[9]
    return prm[7] * (fp + prm[8] * abs(fa) + 2.0 * mp / prm[9])


# ---------------------------------------------------------------- linear algebra
@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def cholesky(A, L, dinv, n):
    """Lower Cholesky factor L of the leading n x n block of A and the
    reciprocals of its diagonal ``dinv`` (multiplications are cheaper than
    divisions in the solves); False if A is not positive definite."""
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        d = np.sqrt(d)
        inv = 1.0 / d
        L[j, j] = d
        dinv[j] = inv
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s * inv
    return True


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _forward_substitute(L, dinv, b, y, n):
    """L y = b for the first n rows (L and ``dinv`` from :func:`cholesky`)."""
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s * dinv[i]


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _back_substitute(L, dinv, x, n):
    """L^T x = y in place (x holds y on entry)."""
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s * dinv[i]


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def cho_solve(L, dinv, b, x, n):
    """Solve L L^T x = b with the factor of :func:`cholesky`."""
    _forward_substitute(L, dinv, b, x, n)
    _back_substitute(L, dinv, x, n)


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def forward_head(L, dinv, b, y, part, m, n):
    """Forward substitution L y = b of the first m rows, and part[i] = sum_{k<m} L[i,k] y[k] for m <= i < n.

    For repeated solves whose right-hand side changes only in rows >= m
    (:func:`cho_solve_tail`): the head of y and these partial sums stay the same.
    """
    _forward_substitute(L, dinv, b, y, m)
    for i in range(m, n):
        s = 0.0
        for k in range(m):
            s += L[i, k] * y[k]
        part[i] = s


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def cho_solve_tail(L, dinv, b, yhead, part, x, m, n):
    """:func:`cho_solve` when rows < m of b are those given to :func:`forward_head` (yhead, part)."""
    for i in range(m):
        x[i] = yhead[i]
    for i in range(m, n):
        s = b[i] - part[i]
        for k in range(m, i):
            s -= L[i, k] * x[k]
        x[i] = s * dinv[i]
    _back_substitute(L, dinv, x, n)


# ---------------------------------------------------------------- dynamics
@njit(cache=True, error_model="numpy")
def make_work():
    """Preallocated scratch arrays for ``dynamics`` (one set per simulator)."""
    return (
        np.empty((9, 3, 3)),  # 0 Rf
        np.empty((9, 3)),  # 1 pf
        np.empty((NC, 6)),  # 2 Sc
        np.empty((NS, 6)),  # 3 Ss
        np.empty((NC, 6)),  # 4 Vc
        np.empty((NS, 6)),  # 5 Vs
        np.empty((NC, 6)),  # 6 Ac (bias acceleration, gravity included)
        np.empty((NS, 6)),  # 7 As
        np.zeros((9, 13)),  # 8 spatial inertias (compact: m, h, Ī): rows 0..7 chain bodies 5..12, row 8 seat
        np.empty((NC, 6)),  # 9 Fc (RNEA transmitted wrench, q̈ = 0)
        np.empty((NS, 6)),  # 10 Fs
        np.empty((NC, NC)),  # 11 M chain
        np.empty((NS, NS)),  # 12 M seat
        np.empty((NC, NC)),  # 13 L chain
        np.empty((NS, NS)),  # 14 L seat
        np.empty(NQ),  # 15 bias
        np.empty((NC, 6)),  # 16 dA (acceleration due to q̈)
        np.empty((NC, 6)),  # 17 reaction wrench with q̈
        np.empty(7),  # 18 normal loads
        np.empty(7),  # 19 friction force
        np.empty(7),  # 20 friction coefficient
        np.empty(7),  # 21 z at stage
        np.empty(NQ),  # 22 rhs
        np.empty(3),  # 23 potential energy parts (gravity, springs, drives)
        np.empty((NC, 13)),  # 24 composite inertia (compact, as 8)
        np.empty((3, 6)),  # 25 external wrenches base, column, seat
        np.empty(7),  # 26 drive torque
        np.empty(2),  # 27 loop stats: iterations, last relative change
        np.empty(6),  # 28 scratch 6-vector
        np.empty(NC),  # 29 scratch solution
        np.empty(7),  # 30 previous friction
        np.empty(NC),  # 31 1/diag of L chain
        np.empty(NS),  # 32 1/diag of L seat
        np.empty(7),  # 33 Stribeck levels g(v) of the evaluation
        np.empty((4, 6)),  # 34 outputs scratch: seat and column accelerations, point, point velocity
        np.empty((9, NQ)),  # 35 RK4 stage buffers q2 qd2 q3 qd3 q4 qd4 a2 a3 a4
        np.empty((4, 7)),  # 36 normal loads of the four stages
        np.empty((2, 7)),  # 37 drive setpoint and rate per crane joint
        np.empty((3, 7)),  # 38 friction loop cache per joint: bristle scale, coefficient μ, z at the stage
        np.empty((2, NC)),  # 39 chain solve: forward solution of the base rows, partial sums of the crane rows
    )


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _crm_acc(V, S, j, qdj, A, g):
    """A[j] = A[j-1] + (V[j] x S[j]) qd_j; A[-1] = (0, 0, 0, 0, 0, g)."""
    w0, w1, w2, v0, v1, v2 = V[j, 0], V[j, 1], V[j, 2], V[j, 3], V[j, 4], V[j, 5]
    a0, a1, a2, b0, b1, b2 = S[j, 0], S[j, 1], S[j, 2], S[j, 3], S[j, 4], S[j, 5]
    if j > 0:
        p0, p1, p2, p3, p4, p5 = A[j - 1, 0], A[j - 1, 1], A[j - 1, 2], A[j - 1, 3], A[j - 1, 4], A[j - 1, 5]
    else:
        p0, p1, p2, p3, p4, p5 = 0.0, 0.0, 0.0, 0.0, 0.0, g
    A[j, 0] = p0 + (w1 * a2 - w2 * a1) * qdj
    A[j, 1] = p1 + (w2 * a0 - w0 * a2) * qdj
    A[j, 2] = p2 + (w0 * a1 - w1 * a0) * qdj
    A[j, 3] = p3 + (v1 * a2 - v2 * a1 + w1 * b2 - w2 * b1) * qdj
    A[j, 4] = p4 + (v2 * a0 - v0 * a2 + w2 * b0 - w0 * b2) * qdj
    A[j, 5] = p5 + (v0 * a1 - v1 * a0 + w0 * b1 - w1 * b0) * qdj


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _body_force(I6, b, V, A, j, F):
    """F[j] = I A[j] + V[j] x* (I V[j]) for spatial inertia I6[b] (compact)."""
    w0, w1, w2, v0, v1, v2 = V[j, 0], V[j, 1], V[j, 2], V[j, 3], V[j, 4], V[j, 5]
    i0, i1, i2, i3, i4, i5 = _inertia_times(I6[b], w0, w1, w2, v0, v1, v2)
    F[j, 0], F[j, 1], F[j, 2], F[j, 3], F[j, 4], F[j, 5] = _inertia_times(I6[b], A[j, 0], A[j, 1], A[j, 2], A[j, 3],
                                                                          A[j, 4], A[j, 5])
    F[j, 0] += w1 * i2 - w2 * i1 + v1 * i5 - v2 * i4
    F[j, 1] += w2 * i0 - w0 * i2 + v2 * i3 - v0 * i5
    F[j, 2] += w0 * i1 - w1 * i0 + v0 * i4 - v1 * i3
    F[j, 3] += w1 * i5 - w2 * i4
    F[j, 4] += w2 * i3 - w0 * i5
    F[j, 5] += w0 * i4 - w1 * i3


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _kinematics_and_bias(q, qd, bodies, lengths, bsup, ssup, g, w):
    """Frames, axes, velocities, bias accelerations, inertias, spring wrenches, RNEA bias, CRBA."""
    Rf, pf, Sc, Ss, Vc, Vs, Ac, As, I6, Fc, Fs, M, Ms = w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8], w[9], w[10], w[11], w[12]
    bias, Icomp, Wext = w[15], w[24], w[25]
    frames(q, lengths, Rf, pf)
    motion_axes(q, Rf, pf, Sc, Ss)
    # forward pass: velocities and bias accelerations (q̈ = 0; the ground accelerates at +g)
    for j in range(NC):
        qdj = qd[j]
        for k in range(6):
            Vc[j, k] = (Vc[j - 1, k] if j > 0 else 0.0) + Sc[j, k] * qdj
        _crm_acc(Vc, Sc, j, qdj, Ac, g)
    for j in range(NS):
        qdj = qd[13 + j]
        for k in range(6):
            Vs[j, k] = (Vs[j - 1, k] if j > 0 else 0.0) + Ss[j, k] * qdj
        _crm_acc(Vs, Ss, j, qdj, As, g)
    for b in range(8):
        spatial_inertia(bodies[b], Rf[b], pf[b], I6[b])
    spatial_inertia(bodies[8], Rf[8], pf[8], I6[8])
    e_spring = support_wrenches(Rf, pf, Vc, Vs, bsup, ssup, Wext)
    # body forces I A + V x* I V - F_ext, then the backward pass
    for j in range(5):
        for a in range(6):
            Fc[j, a] = 0.0
    for j in range(5, NC):
        _body_force(I6, j - 5, Vc, Ac, j, Fc)
    for a in range(6):
        Fc[5, a] -= Wext[0, a]
        Fc[6, a] -= Wext[1, a]
    for j in range(NC - 2, -1, -1):
        for a in range(6):
            Fc[j, a] += Fc[j + 1, a]
    for j in range(NC):
        s = 0.0
        for a in range(6):
            s += Sc[j, a] * Fc[j, a]
        bias[j] = s
    # seat: one body at the end of its virtual chain
    _body_force(I6, 8, Vs, As, 5, Fs)
    for a in range(6):
        Fs[5, a] -= Wext[2, a]
    for j in range(NS - 2, -1, -1):
        for a in range(6):
            Fs[j, a] = Fs[j + 1, a]
    for j in range(NS):
        s = 0.0
        for a in range(6):
            s += Ss[j, a] * Fs[j, a]
        bias[13 + j] = s
    # CRBA (chain): composite inertias, M_ij = S_i . Ic_j S_j for i <= j; the
    # virtual base joints 0..4 carry the composite of the base (chain body 5).
    for a in range(13):
        Icomp[NC - 1, a] = I6[7, a]
    for j in range(NC - 2, 4, -1):
        for a in range(13):
            Icomp[j, a] = Icomp[j + 1, a] + I6[j - 5, a]
    F = w[28]
    for j in range(NC):
        jj = j if j >= 5 else 5
        Ij = Icomp[jj]
        if j < 3 or j == 9:
            # prismatic (base x, y, z, telescope): the motion column has no angular part,
            # I (0, v) = (h x v, m v)
            x3, x4, x5 = Sc[j, 3], Sc[j, 4], Sc[j, 5]
            h0, h1, h2 = Ij[1], Ij[2], Ij[3]
            F[0] = h1 * x5 - h2 * x4
            F[1] = h2 * x3 - h0 * x5
            F[2] = h0 * x4 - h1 * x3
            F[3] = Ij[0] * x3
            F[4] = Ij[0] * x4
            F[5] = Ij[0] * x5
        else:
            F[0], F[1], F[2], F[3], F[4], F[5] = _inertia_times(Ij, Sc[j, 0], Sc[j, 1], Sc[j, 2], Sc[j, 3], Sc[j, 4],
                                                                Sc[j, 5])
        for i in range(j + 1):
            if i < 3:
                s = F[3 + i]  # S_i = (0, e_i)
            elif i == 9:
                s = Sc[i, 3] * F[3] + Sc[i, 4] * F[4] + Sc[i, 5] * F[5]
            else:
                s = 0.0
                for a in range(6):
                    s += Sc[i, a] * F[a]
            M[i, j] = s
            M[j, i] = s
    for j in range(NS):
        F[0], F[1], F[2], F[3], F[4], F[5] = _inertia_times(I6[8], Ss[j, 0], Ss[j, 1], Ss[j, 2], Ss[j, 3], Ss[j, 4],
                                                            Ss[j, 5])
        for i in range(j + 1):
            s = 0.0
            for a in range(6):
                s += Ss[i, a] * F[a]
            Ms[i, j] = s
            Ms[j, i] = s
    return e_spring


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _reactions(qdd, w):
    """Reaction wrenches through each chain joint at accelerations qdd (linear in qdd)."""
    Sc, I6, Fc, dA, Wr = w[2], w[8], w[9], w[16], w[17]
    for j in range(NC):
        for a in range(6):
            dA[j, a] = (dA[j - 1, a] if j > 0 else 0.0) + Sc[j, a] * qdd[j]
    acc = w[28]
    for a in range(6):
        acc[a] = 0.0
    # only the crane joints' reactions are used (friction, outputs)
    for j in range(NC - 1, 5, -1):
        t0, t1, t2, t3, t4, t5 = _inertia_times(I6[j - 5], dA[j, 0], dA[j, 1], dA[j, 2], dA[j, 3], dA[j, 4], dA[j, 5])
        acc[0] += t0
        acc[1] += t1
        acc[2] += t2
        acc[3] += t3
        acc[4] += t4
        acc[5] += t5
        for a in range(6):
            Wr[j, a] = Fc[j, a] + acc[a]


@njit(cache=True, error_model="numpy", _nrt=False)
def dynamics(q, qd, z0, tau, qdr, qddr, bodies, lengths, bsup, ssup, drv, fric, misc, guess, qdd, w):
    """Generalised accelerations qdd (19) at a stage; returns False if M is not positive definite.

    ``z0`` is the bristle state at the step start and ``tau`` the stage time
    into the step. The friction-reaction algebraic loop is solved by fixed-
    point iteration started from ``guess`` (the previous evaluation's qdd):
    friction from the reactions of the current qdd, then qdd from the
    friction, until the friction changes by less than the tolerance
    (misc[2], relative) or misc[3] iterations. w[27] receives the iteration
    count and the last relative change.
    """
    g, reading, tol, maxit = misc[0], int(misc[1]), misc[2], int(misc[3])
    _kinematics_and_bias(q, qd, bodies, lengths, bsup, ssup, g, w)
    Rf, pf, M, Ms, L, Ls, bias, Wr = w[0], w[1], w[11], w[12], w[13], w[14], w[15], w[17]
    nload, tf, mu, zst, rhs, tdrv, stats = w[18], w[19], w[20], w[21], w[22], w[26], w[27]
    if not cholesky(M, L, w[31], NC):
        return False
    if not cholesky(Ms, Ls, w[32], NS):
        return False
    for i in range(7):
        tdrv[i] = 0.0
        if drv[i, 0] > 0.0:
            tdrv[i] = drv[i, 1] * (qdr[i] - q[6 + i]) + drv[i, 2] * (qddr[i] - qd[6 + i])
    any_friction = False
    for i in range(7):
        tf[i] = 0.0
        mu[i] = 0.0
        zst[i] = z0[i]
        nload[i] = 0.0
        if fric[i, 0] > 0.0:
            any_friction = True
    gst = w[33]
    for i in range(7):
        gst[i] = stribeck(qd[6 + i], fric[i, 4], fric[i, 5], fric[i, 6])
    for k in range(NC):
        qdd[k] = guess[k]
    it = 0
    change = 0.0
    xnew = w[29]
    # Only the crane rows (6..12) of the right-hand side change between the
    # passes (drive and friction torques): the forward substitution of the
    # base rows 0..5 and their share of the crane rows are done once.
    for k in range(NC):
        rhs[k] = -bias[k]
    fh = w[39]
    forward_head(L, w[31], rhs, fh[0], fh[1], 6, NC)
    tf_prev = w[30]
    # In the coefficient reading the normal load enters μ only through the
    # bristle scale (g does not depend on it): while a joint's scale stays the
    # same between passes, so do z, ż and μ (the same operations on the same
    # numbers), and a pass only needs t_f = μ N. The cache holds the scale
    # of the last lugre_core call (-1: none yet in this evaluation).
    fcache = w[38]
    for i in range(7):
        fcache[0, i] = -1.0
    while True:
        if any_friction:
            _reactions(qdd, w)
            for i in range(7):
                tf_prev[i] = tf[i]
                if fric[i, 0] > 0.0:
                    nload[i] = normal_load(i, Wr, Rf, pf, fric)
                    sc = bristle_scale(fric[i], nload[i], reading)
                    if reading == 0 and sc == fcache[0, i]:
                        mu[i] = fcache[1, i]
                        zst[i] = fcache[2, i]
                        tf[i] = mu[i] * nload[i]
                    else:
                        gi = gst[i] * nload[i] if reading == 1 else gst[i]
                        tf[i], mu[i], zst[i], _ = lugre_core(qd[6 + i], z0[i], tau, gi, nload[i], fric[i, 1] * sc,
                                                             fric[i, 2] * sc, fric[i, 3], reading)
                        fcache[0, i] = sc
                        fcache[1, i] = mu[i]
                        fcache[2, i] = zst[i]
        for k in range(NC):
            rhs[k] = -bias[k]
        for i in range(7):
            rhs[6 + i] += tdrv[i] - tf[i]
        cho_solve_tail(L, w[31], rhs, fh[0], fh[1], xnew, 6, NC)
        for k in range(NC):
            qdd[k] = xnew[k]
        if not any_friction:
            break
        if it > 0:
            num = 0.0
            den = 1.0
            for i in range(7):
                num = max(num, abs(tf[i] - tf_prev[i]))
                den = max(den, abs(tf[i]))
            change = num / den
            if change <= tol:
                break
        it += 1
        if it >= maxit:
            break
    stats[0] = it
    stats[1] = change
    for k in range(NS):
        rhs[13 + k] = -bias[13 + k]
    cho_solve(Ls, w[32], rhs[13:], xnew, NS)
    for k in range(NS):
        qdd[13 + k] = xnew[k]
    return True


@njit(cache=True, error_model="numpy")
def energy(q, qd, qdr, bodies, lengths, bsup, ssup, drv, g, w):
    """Total mechanical energy [J]: kinetic + gravity + support springs + drive springs."""
    e_spring = _kinematics_and_bias(q, qd, bodies, lengths, bsup, ssup, g, w)
    Rf, pf, Vc, Vs, I6 = w[0], w[1], w[4], w[5], w[8]
    kin = 0.0
    grav = 0.0
    for b in range(9):
        V = Vs[5] if b == 8 else Vc[5 + b]
        n0, n1, n2, f0, f1, f2 = _inertia_times(I6[b], V[0], V[1], V[2], V[3], V[4], V[5])
        kin += 0.5 * (V[0] * n0 + V[1] * n1 + V[2] * n2 + V[3] * f0 + V[4] * f1 + V[5] * f2)
        cz = pf[b, 2]
        for k in range(3):
            cz += Rf[b, 2, k] * bodies[b, 1 + k]
        grav += bodies[b, 0] * g * cz
    edrv = 0.0
    for i in range(7):
        if drv[i, 0] > 0.0:
            d = qdr[i] - q[6 + i]
            edrv += 0.5 * drv[i, 1] * d * d
    return kin + grav + e_spring + edrv


# ---------------------------------------------------------------- outputs
@njit(cache=True, error_model="numpy", _nrt=False)
def quaternion(R, out):
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method), w >= 0."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = np.sqrt(tr + 1.0) * 2.0
        w_ = 0.25 * s
        x = (R[2, 1] - R[1, 2]) / s
        y = (R[0, 2] - R[2, 0]) / s
        z = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2.0
        w_ = (R[2, 1] - R[1, 2]) / s
        x = 0.25 * s
        y = (R[0, 1] + R[1, 0]) / s
        z = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2.0
        w_ = (R[0, 2] - R[2, 0]) / s
        x = (R[0, 1] + R[1, 0]) / s
        y = 0.25 * s
        z = (R[1, 2] + R[2, 1]) / s
    else:
        s = np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2.0
        w_ = (R[1, 0] - R[0, 1]) / s
        x = (R[0, 2] + R[2, 0]) / s
        y = (R[1, 2] + R[2, 1]) / s
        z = 0.25 * s
    if w_ < 0.0:
        x, y, z, w_ = -x, -y, -z, -w_
    n = np.sqrt(x * x + y * y + z * z + w_ * w_)
    out[0] = x / n
    out[1] = y / n
    out[2] = z / n
    out[3] = w_ / n


@njit(cache=True, error_model="numpy", _nrt=False)
def outputs(qdd, pts, g, w, o_drv, o_rf, o_rm, o_acc, o_angvel, o_quat):
    """Per-step outputs at the evaluated state (after ``dynamics``).

    o_drv (5,) drive efforts; o_rf, o_rm (7,3) reaction force [N] and moment
    [N·m] on link i from link i-1, at frame (c,i)'s origin in frame (c,i)
    axes; o_acc (4,3) dynamic acceleration (gravity excluded) [m/s²] of the
    four points in their carrier's axes; o_angvel (4,3) carrier's angular
    velocity in its own axes [rad/s]; o_quat (4,4) carrier orientation (x,y,z,w).
    """
    Rf, pf, Ss, Vc, Vs, Ac, As, Wr, tdrv = w[0], w[1], w[3], w[4], w[5], w[6], w[7], w[17], w[26]
    for k in range(5):
        o_drv[k] = tdrv[DRIVEN[k]]
    _reactions(qdd, w)
    dA = w[16]
    for i in range(7):
        link = i + 1
        W = Wr[6 + i]
        p = pf[link]
        f0, f1, f2 = W[3], W[4], W[5]
        n0 = W[0] - (p[1] * f2 - p[2] * f1)
        n1 = W[1] - (p[2] * f0 - p[0] * f2)
        n2 = W[2] - (p[0] * f1 - p[1] * f0)
        for a in range(3):
            o_rf[i, a] = Rf[link, 0, a] * f0 + Rf[link, 1, a] * f1 + Rf[link, 2, a] * f2
            o_rm[i, a] = Rf[link, 0, a] * n0 + Rf[link, 1, a] * n1 + Rf[link, 2, a] * n2
    # seat spatial acceleration from its own chain
    sc = w[34]
    Aseat = sc[0]
    for a in range(6):
        s = As[5, a]
        for j in range(NS):
            s += Ss[j, a] * qdd[13 + j]
        Aseat[a] = s
    Acol = sc[1]
    for a in range(6):
        Acol[a] = Ac[6, a] + dA[6, a]
    P = sc[2]
    vP = sc[3]
    for k in range(4):
        carrier = int(pts[k, 0])
        fidx = 8 if carrier == 1 else 1
        V = Vs[5] if carrier == 1 else Vc[6]
        A = Aseat if carrier == 1 else Acol
        R = Rf[fidx]
        for a in range(3):
            P[a] = pf[fidx, a]
            for b in range(3):
                P[a] += R[a, b] * pts[k, 1 + b]
        _point_velocity(V, P, vP)
        # classical acceleration: a_O + α x P + ω x v_P; A carries +g (fictitious ground acceleration)
        acc0 = A[3] + A[1] * P[2] - A[2] * P[1] + V[1] * vP[2] - V[2] * vP[1]
        acc1 = A[4] + A[2] * P[0] - A[0] * P[2] + V[2] * vP[0] - V[0] * vP[2]
        acc2 = A[5] + A[0] * P[1] - A[1] * P[0] + V[0] * vP[1] - V[1] * vP[0] - g
        for a in range(3):
            o_acc[k, a] = R[0, a] * acc0 + R[1, a] * acc1 + R[2, a] * acc2
        # angular velocity and orientation belong to the carrier: computed once per carrier
        first = k
        for kk in range(k):
            if int(pts[kk, 0]) == carrier:
                first = kk
                break
        if first < k:
            for a in range(3):
                o_angvel[k, a] = o_angvel[first, a]
            for a in range(4):
                o_quat[k, a] = o_quat[first, a]
        else:
            for a in range(3):
                o_angvel[k, a] = R[0, a] * V[0] + R[1, a] * V[1] + R[2, a] * V[2]
            quaternion(R, o_quat[k])


# ---------------------------------------------------------------- stepping
@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _drive_vectors(dpos, dvel, k, qdr, qddr):
    for i in range(5):
        qdr[DRIVEN[i]] = dpos[k, i]
        qddr[DRIVEN[i]] = dvel[k, i]


@njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _record_stage(w, o_stats, nl, stage):
    """After an RK4 stage: the friction loop's statistics (passes, largest
    change) and the stage's normal loads, kept for the step's mean bristle update."""
    o_stats[0] = max(o_stats[0], w[27][0])
    o_stats[1] = max(o_stats[1], w[27][1])
    o_stats[3] += w[27][0]
    for i in range(7):
        nl[stage, i] = w[18][i]


@njit(cache=True, error_model="numpy", _nrt=False)
def advance_block(state, dpos, dvel, h, bodies, lengths, bsup, ssup, drv, fric, pts, misc, w,
                  o_q, o_qd, o_drv, o_f, o_mu, o_rf, o_rm, o_acc, o_angvel, o_quat, o_stats):
    """Integrate n = len(o_q) RK4 steps of size h [s]; returns 0 ok, 1 diverged, 2 M not SPD.

    ``state`` (19+19+7+19+19) is q, qd, z, cached qdd at the current state
    (valid: the previous step's final evaluation with the same drive input),
    and the loop guess. dpos, dvel (2n+1, 5) are drive setpoints at half steps.
    The final evaluation of each step gives both that step's outputs and the
    next step's first RK4 stage. o_stats (4,): max loop iterations, max
    relative loop change, evaluations, total loop iterations.
    """
    n = o_q.shape[0]
    q = state[0:19]
    qd = state[19:38]
    z = state[38:45]
    k1 = state[45:64]
    guess = state[64:83]
    g = misc[0]
    reading = int(misc[1])
    # all scratch comes from the workspace: this function runs without numba's
    # reference counting (_nrt=False), whose atomic increments otherwise cost
    # about a third of the run time
    dr = w[37]
    qdr = dr[0]
    qddr = dr[1]
    for i in range(7):
        qdr[i] = 0.0
        qddr[i] = 0.0
    sb = w[35]
    q2, qd2, q3, qd3, q4, qd4, a2, a3, a4 = sb[0], sb[1], sb[2], sb[3], sb[4], sb[5], sb[6], sb[7], sb[8]
    nl = w[36]
    half = 0.5 * h
    for s in range(n):
        # stage 1: cached evaluation at the step start (normal loads recomputed cheaply)
        for i in range(7):
            nl[0, i] = state[83 + i]
        for k in range(NQ):
            q2[k] = q[k] + half * qd[k]
            qd2[k] = qd[k] + half * k1[k]
        _drive_vectors(dpos, dvel, 2 * s + 1, qdr, qddr)
        if not dynamics(q2, qd2, z, half, qdr, qddr, bodies, lengths, bsup, ssup, drv, fric, misc, guess, a2, w):
            return 2
        _record_stage(w, o_stats, nl, 1)
        for k in range(NQ):
            q3[k] = q[k] + half * qd2[k]
            qd3[k] = qd[k] + half * a2[k]
        if not dynamics(q3, qd3, z, half, qdr, qddr, bodies, lengths, bsup, ssup, drv, fric, misc, a2, a3, w):
            return 2
        _record_stage(w, o_stats, nl, 2)
        for k in range(NQ):
            q4[k] = q[k] + h * qd3[k]
            qd4[k] = qd[k] + h * a3[k]
        _drive_vectors(dpos, dvel, 2 * s + 2, qdr, qddr)
        if not dynamics(q4, qd4, z, h, qdr, qddr, bodies, lengths, bsup, ssup, drv, fric, misc, a3, a4, w):
            return 2
        _record_stage(w, o_stats, nl, 3)
        # bristle states: exact update at the step's mean velocity (and mean normal load)
        for i in range(7):
            if fric[i, 0] > 0.0:
                vbar = (qd[6 + i] + 2.0 * qd2[6 + i] + 2.0 * qd3[6 + i] + qd4[6 + i]) / 6.0
                nbar = (nl[0, i] + 2.0 * nl[1, i] + 2.0 * nl[2, i] + nl[3, i]) / 6.0
                z[i] = lugre_advance(vbar, z[i], h, nbar, fric[i], reading)
        for k in range(NQ):
            q[k] = q[k] + h / 6.0 * (qd[k] + 2.0 * qd2[k] + 2.0 * qd3[k] + qd4[k])
            qd[k] = qd[k] + h / 6.0 * (k1[k] + 2.0 * a2[k] + 2.0 * a3[k] + a4[k])
        for k in range(NQ):
            if not (np.isfinite(q[k]) and np.isfinite(qd[k])) or abs(qd[k]) > 1e3:
                return 1
        # final evaluation: outputs of this step and stage 1 of the next
        if not dynamics(q, qd, z, 0.0, qdr, qddr, bodies, lengths, bsup, ssup, drv, fric, misc, a4, k1, w):
            return 2
        o_stats[0] = max(o_stats[0], w[27][0])
        o_stats[1] = max(o_stats[1], w[27][1])
        o_stats[3] += w[27][0]
        o_stats[2] += 4
        for k in range(NQ):
            guess[k] = k1[k]
        for i in range(7):
            state[83 + i] = w[18][i]
        for k in range(NQ):
            o_q[s, k] = q[k]
            o_qd[s, k] = qd[k]
        outputs(k1, pts, g, w, o_drv[s], o_rf[s], o_rm[s], o_acc[s], o_angvel[s], o_quat[s])
        for i in range(7):
            o_f[s, i] = w[19][i]
            o_mu[s, i] = w[20][i]
    return 0


@njit(cache=True, error_model="numpy")
def evaluate_state(state, dpos0, dvel0, bodies, lengths, bsup, ssup, drv, fric, misc, w):
    """Fill the cached qdd (and normal loads) of ``state`` at its current q, qd, z and drive input."""
    qdr = np.zeros(7)
    qddr = np.zeros(7)
    for i in range(5):
        qdr[DRIVEN[i]] = dpos0[i]
        qddr[DRIVEN[i]] = dvel0[i]
    qdd = np.empty(NQ)
    ok = dynamics(state[0:19], state[19:38], state[38:45], 0.0, qdr, qddr, bodies, lengths, bsup, ssup, drv, fric, misc,
                  state[64:83], qdd, w)
    for k in range(NQ):
        state[45 + k] = qdd[k]
        state[64 + k] = qdd[k]
    for i in range(7):
        state[83 + i] = w[18][i]
    return ok
