// The force elements: spring-dampers of the base on the ground and of the seat on the column.
#pragma once

#include "model.hpp"

namespace crane {

// External wrenches of the base and seat supports into d.external; returns their potential energy [J].
//
// Rows: 0 on the base (chain body 5), 1 on the column (chain body 6), 2 on the seat. Base: 1-D
// spring-dampers per world axis between the base point and its ground anchor. Seat: per column-frame axis
// between the seat point and its column point; the force acts on the seat at the seat point and, with
// opposite sign, on the column at the same point (the exact virtual work of e = R_c^T (P_s - P_c), so the
// pair is conservative). Needs frames and velocities (d.R, d.p, d.Vc, d.Vs).
inline double support_wrenches(const Model& m, Data& d) {
  double energy = 0.0;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 6; ++k) d.external[r][k] = 0.0;
  const double(*R)[3] = d.R[0];
  const double* p = d.p[0];
  const double* V = d.Vc[5];
  const double w0 = V[0], w1 = V[1], w2 = V[2], v0 = V[3], v1 = V[4], v2 = V[5];
  double* W = d.external[0];
  for (const BaseSupport& s : m.base_supports) {
    const double b0 = s.point[0], b1 = s.point[1], b2 = s.point[2];
    const double P0 = p[0] + R[0][0] * b0 + R[0][1] * b1 + R[0][2] * b2;
    const double P1 = p[1] + R[1][0] * b0 + R[1][1] * b1 + R[1][2] * b2;
    const double P2 = p[2] + R[2][0] * b0 + R[2][1] * b1 + R[2][2] * b2;
    const double e0 = P0 - s.anchor[0], e1 = P1 - s.anchor[1], e2 = P2 - s.anchor[2];
    const double F0 = -(s.stiffness[0] * e0 + s.damping[0] * (v0 + w1 * P2 - w2 * P1));
    const double F1 = -(s.stiffness[1] * e1 + s.damping[1] * (v1 + w2 * P0 - w0 * P2));
    const double F2 = -(s.stiffness[2] * e2 + s.damping[2] * (v2 + w0 * P1 - w1 * P0));
    energy += 0.5 * (s.stiffness[0] * e0 * e0 + s.stiffness[1] * e1 * e1 + s.stiffness[2] * e2 * e2);
    W[0] += P1 * F2 - P2 * F1;
    W[1] += P2 * F0 - P0 * F2;
    W[2] += P0 * F1 - P1 * F0;
    W[3] += F0;
    W[4] += F1;
    W[5] += F2;
  }
  const double(*Rc)[3] = d.R[1];
  const double* pc = d.p[1];
  const double(*Rs)[3] = d.R[8];
  const double* ps = d.p[8];
  const double* VS = d.Vs[5];
  const double* VC = d.Vc[6];
  const double sw0 = VS[0], sw1 = VS[1], sw2 = VS[2], sv0 = VS[3], sv1 = VS[4], sv2 = VS[5];
  const double cw0 = VC[0], cw1 = VC[1], cw2 = VC[2], cv0 = VC[3], cv1 = VC[4], cv2 = VC[5];
  double* Wc = d.external[1];
  double* Ws = d.external[2];
  for (const SeatSupport& s : m.seat_supports) {
    const double a0 = s.seat_point[0], a1 = s.seat_point[1], a2 = s.seat_point[2];
    const double c0 = s.column_point[0], c1 = s.column_point[1], c2 = s.column_point[2];
    const double P0 = ps[0] + Rs[0][0] * a0 + Rs[0][1] * a1 + Rs[0][2] * a2;
    const double P1 = ps[1] + Rs[1][0] * a0 + Rs[1][1] * a1 + Rs[1][2] * a2;
    const double P2 = ps[2] + Rs[2][0] * a0 + Rs[2][1] * a1 + Rs[2][2] * a2;
    const double d0 = P0 - (pc[0] + Rc[0][0] * c0 + Rc[0][1] * c1 + Rc[0][2] * c2);
    const double d1 = P1 - (pc[1] + Rc[1][0] * c0 + Rc[1][1] * c1 + Rc[1][2] * c2);
    const double d2 = P2 - (pc[2] + Rc[2][0] * c0 + Rc[2][1] * c1 + Rc[2][2] * c2);
    // relative velocity of the seat point and the column point coinciding with it
    const double u0 = (sv0 + sw1 * P2 - sw2 * P1) - (cv0 + cw1 * P2 - cw2 * P1);
    const double u1 = (sv1 + sw2 * P0 - sw0 * P2) - (cv1 + cw2 * P0 - cw0 * P2);
    const double u2 = (sv2 + sw0 * P1 - sw1 * P0) - (cv2 + cw0 * P1 - cw1 * P0);
    const double e0 = Rc[0][0] * d0 + Rc[1][0] * d1 + Rc[2][0] * d2;
    const double e1 = Rc[0][1] * d0 + Rc[1][1] * d1 + Rc[2][1] * d2;
    const double e2 = Rc[0][2] * d0 + Rc[1][2] * d1 + Rc[2][2] * d2;
    const double ed0 = Rc[0][0] * u0 + Rc[1][0] * u1 + Rc[2][0] * u2;
    const double ed1 = Rc[0][1] * u0 + Rc[1][1] * u1 + Rc[2][1] * u2;
    const double ed2 = Rc[0][2] * u0 + Rc[1][2] * u1 + Rc[2][2] * u2;
    const double f0 = s.stiffness[0] * e0 + s.damping[0] * ed0;
    const double f1 = s.stiffness[1] * e1 + s.damping[1] * ed1;
    const double f2 = s.stiffness[2] * e2 + s.damping[2] * ed2;
    energy += 0.5 * (s.stiffness[0] * e0 * e0 + s.stiffness[1] * e1 * e1 + s.stiffness[2] * e2 * e2);
    const double F0 = Rc[0][0] * f0 + Rc[0][1] * f1 + Rc[0][2] * f2;
    const double F1 = Rc[1][0] * f0 + Rc[1][1] * f1 + Rc[1][2] * f2;
    const double F2 = Rc[2][0] * f0 + Rc[2][1] * f1 + Rc[2][2] * f2;
    const double n0 = P1 * F2 - P2 * F1;
    const double n1 = P2 * F0 - P0 * F2;
    const double n2 = P0 * F1 - P1 * F0;
    Wc[0] += n0;
    Wc[1] += n1;
    Wc[2] += n2;
    Wc[3] += F0;
    Wc[4] += F1;
    Wc[5] += F2;
    Ws[0] -= n0;
    Ws[1] -= n1;
    Ws[2] -= n2;
    Ws[3] -= F0;
    Ws[4] -= F1;
    Ws[5] -= F2;
  }
  return energy;
}

}  // namespace crane
