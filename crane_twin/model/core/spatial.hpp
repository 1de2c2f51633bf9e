// Spatial algebra in world Plücker coordinates: rotations, motion axes, compact inertias, cross products.
#pragma once

#include <cmath>

#include "model.hpp"

namespace crane {

// R = Rz(psi) Ry(theta) Rx(phi), the rotation part of the paper's T(b), T(s).
inline void euler_rotation(double psi, double theta, double phi, double R[3][3]) {
  const double cps = std::cos(psi), sps = std::sin(psi);
  const double cth = std::cos(theta), sth = std::sin(theta);
  const double cph = std::cos(phi), sph = std::sin(phi);
  R[0][0] = cps * cth;
  R[0][1] = cps * sth * sph - sps * cph;
  R[0][2] = cps * sth * cph + sps * sph;
  R[1][0] = sps * cth;
  R[1][1] = sps * sth * sph + cps * cph;
  R[1][2] = sps * sth * cph - cps * sph;
  R[2][0] = -sth;
  R[2][1] = cth * sph;
  R[2][2] = cth * cph;
}

// Motion axis of a revolute joint with unit axis u through the world point p: (u, p x u).
inline void revolute_axis(double S[6], double u0, double u1, double u2, const double p[3]) {
  S[0] = u0;
  S[1] = u1;
  S[2] = u2;
  S[3] = p[1] * u2 - p[2] * u1;
  S[4] = p[2] * u0 - p[0] * u2;
  S[5] = p[0] * u1 - p[1] * u0;
}

// World spatial inertia about the world origin of a body at frame (R, p).
inline void spatial_inertia(const Body& body, const double R[3][3], const double p[3], Inertia& out) {
  const double m = body.mass;
  const double* c = body.com;
  const double* I = body.inertia;
  const double c0 = p[0] + R[0][0] * c[0] + R[0][1] * c[1] + R[0][2] * c[2];
  const double c1 = p[1] + R[1][0] * c[0] + R[1][1] * c[1] + R[1][2] * c[2];
  const double c2 = p[2] + R[2][0] * c[0] + R[2][1] * c[1] + R[2][2] * c[2];
  out.m = m;
  out.h[0] = m * c0;
  out.h[1] = m * c1;
  out.h[2] = m * c2;
  // Rotational inertia about the CoM in world axes, R (Ic R^T): T = Ic R^T first (27 multiplications),
  // then the upper triangle of R T (18).
  const double t00 = I[0] * R[0][0] + I[1] * R[0][1] + I[2] * R[0][2];
  const double t01 = I[0] * R[1][0] + I[1] * R[1][1] + I[2] * R[1][2];
  const double t02 = I[0] * R[2][0] + I[1] * R[2][1] + I[2] * R[2][2];
  const double t10 = I[3] * R[0][0] + I[4] * R[0][1] + I[5] * R[0][2];
  const double t11 = I[3] * R[1][0] + I[4] * R[1][1] + I[5] * R[1][2];
  const double t12 = I[3] * R[2][0] + I[4] * R[2][1] + I[5] * R[2][2];
  const double t20 = I[6] * R[0][0] + I[7] * R[0][1] + I[8] * R[0][2];
  const double t21 = I[6] * R[1][0] + I[7] * R[1][1] + I[8] * R[1][2];
  const double t22 = I[6] * R[2][0] + I[7] * R[2][1] + I[8] * R[2][2];
  double* J = out.I;
  J[0] = R[0][0] * t00 + R[0][1] * t10 + R[0][2] * t20;
  J[1] = R[0][0] * t01 + R[0][1] * t11 + R[0][2] * t21;
  J[2] = R[0][0] * t02 + R[0][1] * t12 + R[0][2] * t22;
  J[4] = R[1][0] * t01 + R[1][1] * t11 + R[1][2] * t21;
  J[5] = R[1][0] * t02 + R[1][1] * t12 + R[1][2] * t22;
  J[8] = R[2][0] * t02 + R[2][1] * t12 + R[2][2] * t22;
  J[3] = J[1];
  J[6] = J[2];
  J[7] = J[5];
  const double cc = c0 * c0 + c1 * c1 + c2 * c2;
  // parallel-axis term m (|c|^2 1 - c c^T)
  J[0] += m * (cc - c0 * c0);
  J[4] += m * (cc - c1 * c1);
  J[8] += m * (cc - c2 * c2);
  J[1] -= m * c0 * c1;
  J[3] -= m * c0 * c1;
  J[2] -= m * c0 * c2;
  J[6] -= m * c0 * c2;
  J[5] -= m * c1 * c2;
  J[7] -= m * c1 * c2;
}

inline void add_inertia(const Inertia& a, const Inertia& b, Inertia& out) {
  out.m = a.m + b.m;
  for (int k = 0; k < 3; ++k) out.h[k] = a.h[k] + b.h[k];
  for (int k = 0; k < 9; ++k) out.I[k] = a.I[k] + b.I[k];
}

// out = I x for the motion vector x = (ω, v): (Ī ω + h x v, m v - h x ω).
inline void inertia_times(const Inertia& I, const double x[6], double out[6]) {
  const double m = I.m, h0 = I.h[0], h1 = I.h[1], h2 = I.h[2];
  const double* J = I.I;
  out[0] = J[0] * x[0] + J[1] * x[1] + J[2] * x[2] + (h1 * x[5] - h2 * x[4]);
  out[1] = J[3] * x[0] + J[4] * x[1] + J[5] * x[2] + (h2 * x[3] - h0 * x[5]);
  out[2] = J[6] * x[0] + J[7] * x[1] + J[8] * x[2] + (h0 * x[4] - h1 * x[3]);
  out[3] = m * x[3] - (h1 * x[2] - h2 * x[1]);
  out[4] = m * x[4] - (h2 * x[0] - h0 * x[2]);
  out[5] = m * x[5] - (h0 * x[1] - h1 * x[0]);
}

// The same product for a motion vector without angular part (0, v): (h x v, m v).
inline void inertia_times_linear(const Inertia& I, const double v[3], double out[6]) {
  const double h0 = I.h[0], h1 = I.h[1], h2 = I.h[2];
  out[0] = h1 * v[2] - h2 * v[1];
  out[1] = h2 * v[0] - h0 * v[2];
  out[2] = h0 * v[1] - h1 * v[0];
  out[3] = I.m * v[0];
  out[4] = I.m * v[1];
  out[5] = I.m * v[2];
}

// Velocity of the body point at world position P: v_O + ω x P.
inline void point_velocity(const double V[6], const double P[3], double out[3]) {
  out[0] = V[3] + V[1] * P[2] - V[2] * P[1];
  out[1] = V[4] + V[2] * P[0] - V[0] * P[2];
  out[2] = V[5] + V[0] * P[1] - V[1] * P[0];
}

// A = A_prev + (V x S) qd (the motion cross product).
inline void bias_acceleration(const double V[6], const double S[6], double qd, const double A_prev[6], double A[6]) {
  const double w0 = V[0], w1 = V[1], w2 = V[2], v0 = V[3], v1 = V[4], v2 = V[5];
  const double a0 = S[0], a1 = S[1], a2 = S[2], b0 = S[3], b1 = S[4], b2 = S[5];
  A[0] = A_prev[0] + (w1 * a2 - w2 * a1) * qd;
  A[1] = A_prev[1] + (w2 * a0 - w0 * a2) * qd;
  A[2] = A_prev[2] + (w0 * a1 - w1 * a0) * qd;
  A[3] = A_prev[3] + (v1 * a2 - v2 * a1 + w1 * b2 - w2 * b1) * qd;
  A[4] = A_prev[4] + (v2 * a0 - v0 * a2 + w2 * b0 - w0 * b2) * qd;
  A[5] = A_prev[5] + (v0 * a1 - v1 * a0 + w0 * b1 - w1 * b0) * qd;
}

// F = I A + V x* (I V), the body's inertial wrench.
inline void body_force(const Inertia& I, const double V[6], const double A[6], double F[6]) {
  const double w0 = V[0], w1 = V[1], w2 = V[2], v0 = V[3], v1 = V[4], v2 = V[5];
  double iv[6];
  inertia_times(I, V, iv);
  inertia_times(I, A, F);
  F[0] += w1 * iv[2] - w2 * iv[1] + v1 * iv[5] - v2 * iv[4];
  F[1] += w2 * iv[0] - w0 * iv[2] + v2 * iv[3] - v0 * iv[5];
  F[2] += w0 * iv[1] - w1 * iv[0] + v0 * iv[4] - v1 * iv[3];
  F[3] += w1 * iv[5] - w2 * iv[4];
  F[4] += w2 * iv[3] - w0 * iv[5];
  F[5] += w0 * iv[4] - w1 * iv[3];
}

inline double dot6(const double a[6], const double b[6]) {
  double s = 0.0;
  for (int k = 0; k < 6; ++k) s += a[k] * b[k];
  return s;
}

}  // namespace crane
