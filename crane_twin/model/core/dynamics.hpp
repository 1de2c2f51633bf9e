// Joint-space dynamics: RNEA bias, CRBA mass matrix, joint reactions, the friction-reaction loop, energy.
#pragma once

#include <algorithm>
#include <cmath>

#include "friction.hpp"
#include "kinematics.hpp"
#include "linalg.hpp"
#include "model.hpp"
#include "spatial.hpp"
#include "supports.hpp"

namespace crane {

// Frames, axes, velocities, bias accelerations, inertias, spring wrenches, the RNEA bias (q̈ = 0) and
// the CRBA mass matrix; returns the supports' potential energy [J].
inline double kinematics_and_bias(const Model& m, Data& d, const double* q, const double* qd) {
  frames(q, m.lengths, d.R, d.p);
  motion_axes(q, d);
  // forward pass: velocities and bias accelerations (q̈ = 0; the ground accelerates at +g)
  const double zero6[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  const double ground[6] = {0.0, 0.0, 0.0, 0.0, 0.0, m.gravity};
  for (int j = 0; j < NC; ++j) {
    const double* Vp = j > 0 ? d.Vc[j - 1] : zero6;
    for (int k = 0; k < 6; ++k) d.Vc[j][k] = Vp[k] + d.Sc[j][k] * qd[j];
    bias_acceleration(d.Vc[j], d.Sc[j], qd[j], j > 0 ? d.Ac[j - 1] : ground, d.Ac[j]);
  }
  for (int j = 0; j < NS; ++j) {
    const double* Vp = j > 0 ? d.Vs[j - 1] : zero6;
    for (int k = 0; k < 6; ++k) d.Vs[j][k] = Vp[k] + d.Ss[j][k] * qd[13 + j];
    bias_acceleration(d.Vs[j], d.Ss[j], qd[13 + j], j > 0 ? d.As[j - 1] : ground, d.As[j]);
  }
  for (int b = 0; b < NBODY; ++b) spatial_inertia(m.bodies[b], d.R[b], d.p[b], d.inertia[b]);
  const double e_spring = support_wrenches(m, d);
  // body forces I A + V x* I V - F_ext, then the backward pass
  for (int j = 0; j < 5; ++j)
    for (int a = 0; a < 6; ++a) d.Fc[j][a] = 0.0;
  for (int j = 5; j < NC; ++j) body_force(d.inertia[j - 5], d.Vc[j], d.Ac[j], d.Fc[j]);
  for (int a = 0; a < 6; ++a) {
    d.Fc[5][a] -= d.external[0][a];
    d.Fc[6][a] -= d.external[1][a];
  }
  for (int j = NC - 2; j >= 0; --j)
    for (int a = 0; a < 6; ++a) d.Fc[j][a] += d.Fc[j + 1][a];
  for (int j = 0; j < NC; ++j) d.bias[j] = dot6(d.Sc[j], d.Fc[j]);
  // seat: one body at the end of its virtual chain
  body_force(d.inertia[8], d.Vs[5], d.As[5], d.Fs[5]);
  for (int a = 0; a < 6; ++a) d.Fs[5][a] -= d.external[2][a];
  for (int j = NS - 2; j >= 0; --j)
    for (int a = 0; a < 6; ++a) d.Fs[j][a] = d.Fs[j + 1][a];
  for (int j = 0; j < NS; ++j) d.bias[13 + j] = dot6(d.Ss[j], d.Fs[j]);
  // CRBA (chain): composite inertias, M_ij = S_i . Ic_j S_j for i <= j; the virtual base joints 0..4
  // carry the composite of the base (chain body 5).
  d.composite[NC - 1] = d.inertia[7];
  for (int j = NC - 2; j > 4; --j) add_inertia(d.composite[j + 1], d.inertia[j - 5], d.composite[j]);
  double F[6];
  for (int j = 0; j < NC; ++j) {
    const Inertia& Ij = d.composite[j >= 5 ? j : 5];
    if (j < 3 || j == 9) {
      // prismatic (base x, y, z, telescope): the motion axis has no angular part, I (0, v) = (h x v, m v)
      inertia_times_linear(Ij, d.Sc[j] + 3, F);
    } else {
      inertia_times(Ij, d.Sc[j], F);
    }
    for (int i = 0; i <= j; ++i) {
      double s;
      if (i < 3) {
        s = F[3 + i];  // S_i = (0, e_i)
      } else if (i == 9) {
        s = d.Sc[i][3] * F[3] + d.Sc[i][4] * F[4] + d.Sc[i][5] * F[5];
      } else {
        s = dot6(d.Sc[i], F);
      }
      d.M[i][j] = s;
      d.M[j][i] = s;
    }
  }
  for (int j = 0; j < NS; ++j) {
    inertia_times(d.inertia[8], d.Ss[j], F);
    for (int i = 0; i <= j; ++i) {
      const double s = dot6(d.Ss[i], F);
      d.Ms[i][j] = s;
      d.Ms[j][i] = s;
    }
  }
  d.support_energy = e_spring;
  return e_spring;
}

// Reaction wrenches through the crane joints (chain rows 6..12) at accelerations qdd (linear in qdd).
inline void reactions(const double* qdd, Data& d) {
  for (int j = 0; j < NC; ++j)
    for (int a = 0; a < 6; ++a) d.dA[j][a] = (j > 0 ? d.dA[j - 1][a] : 0.0) + d.Sc[j][a] * qdd[j];
  double acc[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  double t[6];
  for (int j = NC - 1; j > 5; --j) {
    inertia_times(d.inertia[j - 5], d.dA[j], t);
    for (int a = 0; a < 6; ++a) acc[a] += t[a];
    for (int a = 0; a < 6; ++a) d.reaction[j][a] = d.Fc[j][a] + acc[a];
  }
}

// Generalised accelerations qdd (19) at a stage; false if M is not positive definite.
//
// z0 is the bristle state at the step start and tau the stage time into the step; qdr, qddr (7) the drive
// setpoints and rates per crane joint. The friction-reaction algebraic loop is solved by fixed-point
// iteration started from guess (the previous evaluation's qdd): friction from the reactions of the
// current qdd, then qdd from the friction, until the friction changes by less than the tolerance
// (relative) or the iteration cap. d.loop_iterations and d.loop_change receive the count and the last
// relative change.
inline bool dynamics(const Model& m, Data& d, const double* q, const double* qd, const double* z0, double tau,
                     const double* qdr, const double* qddr, const double* guess, double* qdd) {
  const Reading reading = m.reading;
  kinematics_and_bias(m, d, q, qd);
  if (!cholesky<NC>(d.M, d.L, d.dinv)) return false;
  if (!cholesky<NS>(d.Ms, d.Ls, d.dinvs)) return false;
  for (int i = 0; i < NJ; ++i) {
    d.drive_torque[i] = 0.0;
    const Drive& dr = m.drives[i];
    if (dr.driven) d.drive_torque[i] = dr.stiffness * (qdr[i] - q[6 + i]) + dr.damping * (qddr[i] - qd[6 + i]);
  }
  bool any_friction = false;
  for (int i = 0; i < NJ; ++i) {
    d.friction[i] = 0.0;
    d.mu[i] = 0.0;
    d.z_stage[i] = z0[i];
    d.normal_load[i] = 0.0;
    if (m.friction[i].enabled) any_friction = true;
  }
  for (int i = 0; i < NJ; ++i) {
    const Friction& f = m.friction[i];
    d.stribeck[i] = stribeck(qd[6 + i], f.mu_k, f.mu_s, f.v_s);
  }
  for (int k = 0; k < NC; ++k) qdd[k] = guess[k];
  int it = 0;
  double change = 0.0;
  double xnew[NC];
  double tf_prev[NJ];
  // Only the crane rows (6..12) of the right-hand side change between the passes (drive and friction
  // torques): the forward substitution of the base rows 0..5 and their share of the crane rows are done once.
  for (int k = 0; k < NC; ++k) d.rhs[k] = -d.bias[k];
  forward_head<NC>(d.L, d.dinv, d.rhs, d.yhead, d.part, 6);
  // In the coefficient reading the normal load enters μ only through the bristle scale (g does not depend
  // on it): while a joint's scale stays the same between passes, so do z, ż and μ, and a pass only needs
  // t_f = μ N. The cache holds the scale of the last lugre_core call (-1: none yet in this evaluation).
  for (int i = 0; i < NJ; ++i) d.cache_scale[i] = -1.0;
  while (true) {
    if (any_friction) {
      reactions(qdd, d);
      for (int i = 0; i < NJ; ++i) {
        tf_prev[i] = d.friction[i];
        const Friction& f = m.friction[i];
        if (!f.enabled) continue;
        d.normal_load[i] = normal_load(i, d, f);
        const double sc = bristle_scale(f, d.normal_load[i], reading);
        if (reading == Reading::coefficient && sc == d.cache_scale[i]) {
          d.mu[i] = d.cache_mu[i];
          d.z_stage[i] = d.cache_z[i];
          d.friction[i] = d.mu[i] * d.normal_load[i];
        } else {
          const double gi = reading == Reading::force ? d.stribeck[i] * d.normal_load[i] : d.stribeck[i];
          const LuGre r = lugre_core(qd[6 + i], z0[i], tau, gi, d.normal_load[i], f.sigma0 * sc, f.sigma1 * sc,
                                     f.sigma2, reading);
          d.friction[i] = r.force;
          d.mu[i] = r.mu;
          d.z_stage[i] = r.z;
          d.cache_scale[i] = sc;
          d.cache_mu[i] = r.mu;
          d.cache_z[i] = r.z;
        }
      }
    }
    for (int k = 0; k < NC; ++k) d.rhs[k] = -d.bias[k];
    for (int i = 0; i < NJ; ++i) d.rhs[6 + i] += d.drive_torque[i] - d.friction[i];
    cho_solve_tail<NC>(d.L, d.dinv, d.rhs, d.yhead, d.part, xnew, 6);
    for (int k = 0; k < NC; ++k) qdd[k] = xnew[k];
    if (!any_friction) break;
    if (it > 0) {
      double num = 0.0, den = 1.0;
      for (int i = 0; i < NJ; ++i) {
        num = std::max(num, std::fabs(d.friction[i] - tf_prev[i]));
        den = std::max(den, std::fabs(d.friction[i]));
      }
      change = num / den;
      if (change <= m.loop_tol) break;
    }
    ++it;
    if (it >= m.loop_maxit) break;
  }
  d.loop_iterations = it;
  d.loop_change = change;
  for (int k = 0; k < NS; ++k) d.rhs[13 + k] = -d.bias[13 + k];
  cho_solve<NS>(d.Ls, d.dinvs, d.rhs + 13, qdd + 13);
  return true;
}

// Total mechanical energy [J]: kinetic + gravity + support springs + drive springs (measured from qdr).
inline double energy(const Model& m, Data& d, const double* q, const double* qd, const double* qdr) {
  const double e_spring = kinematics_and_bias(m, d, q, qd);
  double kin = 0.0, grav = 0.0, n[6];
  for (int b = 0; b < NBODY; ++b) {
    const double* V = b == 8 ? d.Vs[5] : d.Vc[5 + b];
    inertia_times(d.inertia[b], V, n);
    kin += 0.5 * (V[0] * n[0] + V[1] * n[1] + V[2] * n[2] + V[3] * n[3] + V[4] * n[4] + V[5] * n[5]);
    double cz = d.p[b][2];
    for (int k = 0; k < 3; ++k) cz += d.R[b][2][k] * m.bodies[b].com[k];
    grav += m.bodies[b].mass * m.gravity * cz;
  }
  double edrv = 0.0;
  for (int i = 0; i < NJ; ++i) {
    if (m.drives[i].driven) {
      const double e = qdr[i] - q[6 + i];
      edrv += 0.5 * m.drives[i].stiffness * e * e;
    }
  }
  return kin + grav + e_spring + edrv;
}

}  // namespace crane
