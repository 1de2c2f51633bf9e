"""The paper's own formulation (sec. 2), in plain numpy: slow, readable, a reference.

Every body's transform is the product of the paper's matrices,
T(b) = T(b)(x, y, z, ψ, θ, φ), T(c,l) = T(b) T~(c,1) ... T~(c,l), T(s); the
mass matrix and the velocity / gravity terms are the traces of eq. (2.2):

    m_ij = Σ_bodies tr{T_i H T_j^T}
    h_i  = Σ_bodies Σ_m Σ_n tr{T_i H T_mn^T} q̇_m q̇_n
    g_i  = Σ_bodies m g j3^T T_i r_C
    e    = -(h + g)

with H the pseudo-inertia matrices and T_i, T_mn the first and second
partial derivatives of T. The support terms s follow the paper's
s_k = ∓ Σ (∂e/∂q_k)^T S e + (∂ė/∂q̇_k)^T D ė with the deflections e of the
base supports (ground frame) and seat supports (column frame). This is
O(n^4) and meant for checking the fast recursive kernel, not for running.
"""
from __future__ import annotations

import numpy as np

__all__ = ["ReferenceModel", "T_base", "T_tilde", "pseudo_inertia"]


def T_base(x, y, z, psi, theta, phi):
    """The paper's T(b) / T(s): translation and yaw-pitch-roll rotation, as printed."""
    cps, sps, cth, sth, cph, sph = np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)
    return np.array([
        [cps * cth, cps * sth * sph - sps * cph, cps * sth * cph + sps * sph, x],
        [sps * cth, sps * sth * sph + cps * cph, sps * sth * cph - cps * sph, y],
        [-sth, cth * sph, cth * cph, z],
        [0.0, 0.0, 0.0, 1.0],
    ])


def T_tilde(link, q, lengths):
    """The paper's T~(c,link) (link = 1..7), as printed; lengths = l(c,1), l(c,2), l(c,5), l(c,6)."""
    c, s = np.cos(q), np.sin(q)
    l1, l2, l5, l6 = lengths
    if link == 1:
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    if link == 2:
        return np.array([[c, -s, 0, 0], [0, 0, -1, 0], [s, c, 0, l1], [0, 0, 0, 1.0]])
    if link == 3:
        return np.array([[c, -s, 0, l2], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    if link == 4:
        return np.array([[1, 0, 0, 0], [0, 0, -1, -q], [0, 1, 0, 0], [0, 0, 0, 1.0]])
    if link == 5:
        return np.array([[c, -s, 0, 0], [0, 0, 1, 0], [-s, -c, 0, 0], [0, 0, 0, 1.0]])
    if link == 6:
        return np.array([[c, -s, 0, l5], [0, 0, 1, 0], [-s, -c, 0, 0], [0, 0, 0, 1.0]])
    if link == 7:
        return np.array([[c, -s, 0, 0], [0, 0, 1, l6], [-s, -c, 0, 0], [0, 0, 0, 1.0]])
    raise ValueError(f"link must be 1..7, got {link}")


def pseudo_inertia(mass, com, inertia):
    """Pseudo-inertia H = ∫ r r^T dm (4x4, homogeneous r) from mass, CoM and inertia about the CoM."""
    com = np.asarray(com, float)
    Jc = 0.5 * np.trace(inertia) * np.eye(3) - inertia  # ∫ ρ ρ^T dm about the CoM
    H = np.zeros((4, 4))
    H[:3, :3] = Jc + mass * np.outer(com, com)
    H[:3, 3] = H[3, :3] = mass * com
    H[3, 3] = mass
    return H


class _Factor:
    """A factor A(q) of a product of transforms, written as C0 + C1 cos q + C2 sin q
    (revolute) or C0 + C1 q (prismatic): exact for the paper's matrices, and
    it gives the derivatives A', A'' in closed form."""

    def __init__(self, func, prismatic):
        self.prismatic = prismatic
        if prismatic:
            self.c0, self.c1 = func(0.0), func(1.0) - func(0.0)
        else:
            a, b, c = func(0.0), func(np.pi), func(0.5 * np.pi)
            self.c0 = 0.5 * (a + b)
            self.c1 = 0.5 * (a - b)
            self.c2 = c - self.c0

    def value(self, q, order):
        if self.prismatic:
            return (self.c0 + self.c1 * q, self.c1, np.zeros((4, 4)))[order]
        c, s = np.cos(q), np.sin(q)
        if order == 0:
            return self.c0 + self.c1 * c + self.c2 * s
        if order == 1:
            return -self.c1 * s + self.c2 * c
        return -self.c1 * c - self.c2 * s


def _floating_factors(offset):
    """T(b) = Tx Ty Tz Rz(ψ) Ry(θ) Rx(φ) as six one-coordinate factors (coordinates offset..offset+5)."""
    def trans(axis):
        def f(v):
            T = np.eye(4)
            T[axis, 3] = v
            return T
        return f
    return [
        (offset + 0, _Factor(trans(0), True)),
        (offset + 1, _Factor(trans(1), True)),
        (offset + 2, _Factor(trans(2), True)),
        (offset + 3, _Factor(lambda v: T_base(0, 0, 0, v, 0, 0), False)),
        (offset + 4, _Factor(lambda v: T_base(0, 0, 0, 0, v, 0), False)),
        (offset + 5, _Factor(lambda v: T_base(0, 0, 0, 0, 0, v), False)),
    ]


class ReferenceModel:
    """Paper-form M, e and s of the same model as :class:`crane_twin.model.Simulator`.

    Parameters
    ----------
    arrays : ModelArrays
        The numeric model (``Simulator(...).arrays``).
    """

    def __init__(self, arrays):
        self.arrays = arrays
        lengths = arrays.lengths
        base = _floating_factors(0)
        crane = [(5 + l, _Factor(lambda v, l=l: T_tilde(l, v, lengths), l == 4)) for l in range(1, 8)]
        # factor chains of the 9 bodies: base, links 1..7, seat
        self.chains = [base] + [base + crane[:l] for l in range(1, 8)] + [_floating_factors(13)]
        b = arrays.bodies
        self.H = [pseudo_inertia(b[k, 0], b[k, 1:4], b[k, 4:13].reshape(3, 3)) for k in range(9)]
        self.mass = b[:, 0]
        self.com = [np.append(b[k, 1:4], 1.0) for k in range(9)]
        self.g = arrays.misc[0]

    # ------------------------------------------------------------ transforms
    def _product(self, chain, q, orders):
        T = np.eye(4)
        for idx, factor in chain:
            T = T @ factor.value(q[idx], orders.get(idx, 0))
        return T

    def transform(self, body, q):
        """T of body (0 base, 1..7 links, 8 seat) at q."""
        return self._product(self.chains[body], q, {})

    def derivatives(self, body, q):
        """(T, {i: T_i}, {(m, n): T_mn}) of a body over the coordinates it depends on."""
        chain = self.chains[body]
        idxs = [idx for idx, _ in chain]
        T = self._product(chain, q, {})
        Ti = {i: self._product(chain, q, {i: 1}) for i in idxs}
        Tmn = {}
        for a, m in enumerate(idxs):
            for n in idxs[a:]:
                Tmn[(m, n)] = Tmn[(n, m)] = self._product(chain, q, {m: 2} if m == n else {m: 1, n: 1})
        return T, Ti, Tmn

    # ------------------------------------------------------------ dynamics terms
    def mass_matrix_and_e(self, q, qd):
        """Paper-form M (19x19) and e = -(h + g) (19) at q, q̇."""
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        M = np.zeros((19, 19))
        e = np.zeros(19)
        j3 = np.array([0.0, 0.0, 1.0, 0.0])
        for body in range(9):
            T, Ti, Tmn = self.derivatives(body, q)
            H = self.H[body]
            idxs = list(Ti)
            for i in idxs:
                TiH = Ti[i] @ H
                for j in idxs:
                    M[i, j] += np.trace(TiH @ Ti[j].T)
                h = 0.0
                for m in idxs:
                    for n in idxs:
                        h += np.trace(TiH @ Tmn[(m, n)].T) * qd[m] * qd[n]
                g = self.mass[body] * self.g * (j3 @ Ti[i] @ self.com[body])
                e[i] -= h + g
        return M, e

    def gradient(self, body, q):
        """(T, {i: T_i}) of a body: its transform and first partial derivatives only."""
        chain = self.chains[body]
        return self._product(chain, q, {}), {idx: self._product(chain, q, {idx: 1}) for idx, _ in chain}

    def support_deflections(self, q, qd):
        """Deflection, rate and gradient of every base and seat support at q, q̇.

        Returns
        -------
        base : list of 8 (row, e, ė, {k: ∂e/∂q_k})
            Table 1 order; e = T(b) r_b - r_g in ground axes [m], ė [m/s];
            ∂e/∂q_k = ∂ė/∂q̇_k.
        seat : list of 4 (row, e, ė, {k: ∂e/∂q_k})
            Table 2 order; e = T(c,1)^-1 T(s) r_s - r_c in column axes.
        R_column : (3, 3)
            The column's rotation (column axes to world), for the seat's forces.
        """
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        a = self.arrays
        base = []
        Tb, Tbi = self.gradient(0, q)
        for row in a.bsup:
            r = np.append(row[0:3], 1.0)
            e = (Tb @ r)[:3] - row[3:6]
            de = {k: (Tbi[k] @ r)[:3] for k in Tbi}
            base.append((row, e, sum(de[k] * qd[k] for k in de), de))
        # seat: e = (T(c,1)^-1 T(s) r_s - r_c) in column axes, depends on q_b, ψ1 and q_s
        Tc, Tci = self.gradient(1, q)
        Ts, Tsi = self.gradient(8, q)
        Tc_inv = np.linalg.inv(Tc)
        seat = []
        for row in a.ssup:
            rs = np.append(row[0:3], 1.0)
            p = Ts @ rs
            e = (Tc_inv @ p)[:3] - row[3:6]
            de = {}
            for k, Tk in Tci.items():  # ∂(T^-1)/∂q = -T^-1 T_k T^-1
                de[k] = de.get(k, 0.0) + (-(Tc_inv @ Tk @ Tc_inv) @ p)[:3]
            for k, Tk in Tsi.items():
                de[k] = de.get(k, 0.0) + (Tc_inv @ Tk @ rs)[:3]
            seat.append((row, e, sum(de[k] * qd[k] for k in de), de))
        return base, seat, Tc[:3, :3]

    def support_forces(self, q, qd):
        """Paper-form s (19): generalised forces of the base and seat spring-dampers at q, q̇."""
        base, seat, _ = self.support_deflections(q, qd)
        s = np.zeros(19)
        for row, e, edot, de in base + seat:
            for k in de:
                s[k] -= de[k] @ (row[6:9] * e) + de[k] @ (row[9:12] * edot)
        return s

    def support_point_forces(self, q, qd):
        """Force of every support at q, q̇ [N], world axes.

        Returns
        -------
        base : (8, 3)
            Force of each base support on the base (Table 1 order):
            -(S e + D ė) of its ground-frame deflection.
        seat : (4, 3)
            Force of each seat support on the seat (Table 2 order), its
            column-axes -(S e + D ė) turned to world axes; the column receives
            the opposite force at the same point.
        """
        base, seat, Rc = self.support_deflections(q, qd)
        fb = np.array([-(row[6:9] * e + row[9:12] * edot) for row, e, edot, _ in base])
        fs = np.array([-Rc @ (row[6:9] * e + row[9:12] * edot) for row, e, edot, _ in seat])
        return fb, fs

    def accelerations(self, q, qd, drive_pos, drive_vel):
        """q̈ of M q̈ = e + s + d (the drives d; friction f not included) at q, q̇."""
        from crane_twin.model.arrays import DRIVEN_JOINTS

        M, e = self.mass_matrix_and_e(q, qd)
        rhs = e + self.support_forces(q, qd)
        for k, joint in enumerate(DRIVEN_JOINTS):
            s, d = self.arrays.drv[joint, 1], self.arrays.drv[joint, 2]
            rhs[6 + joint] += s * (drive_pos[k] - q[6 + joint]) + d * (drive_vel[k] - qd[6 + joint])
        return np.linalg.solve(M, rhs)
