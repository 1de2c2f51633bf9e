// Forward kinematics: the world frames of the nine bodies and the motion axes of the 19 joints.
#pragma once

#include <cmath>

#include "model.hpp"
#include "spatial.hpp"

namespace crane {

// World frames of base (0), links 1..7 (1..7) and seat (8).
//
// T(c,l) = T(c,l-1) T~(c,l) written out column by column: each T~ is a fixed signed permutation times a
// rotation about its z axis (or a translation along it), so the product needs no general 3x3
// multiplication. A test checks the result against the printed matrices (crane_twin.model.reference).
inline void frames(const double* q, const double lengths[4], double R[NBODY][3][3], double p[NBODY][3]) {
  euler_rotation(q[3], q[4], q[5], R[0]);
  for (int i = 0; i < 3; ++i) p[0][i] = q[i];
  const double l1 = lengths[0], l2 = lengths[1], l5 = lengths[2], l6 = lengths[3];
  for (int link = 1; link < 8; ++link) {
    const int P = link - 1;
    const double c = std::cos(q[5 + link]);
    const double s = std::sin(q[5 + link]);
    for (int i = 0; i < 3; ++i) {
      const double x = R[P][i][0], y = R[P][i][1], z = R[P][i][2];
      if (link == 1 || link == 3) {  // Rz(q)
        R[link][i][0] = c * x + s * y;
        R[link][i][1] = -s * x + c * y;
        R[link][i][2] = z;
      } else if (link == 2) {  // Rx(+90°) Rz(q)
        R[link][i][0] = c * x + s * z;
        R[link][i][1] = -s * x + c * z;
        R[link][i][2] = -y;
      } else if (link == 4) {  // Rx(+90°), slide along the new z
        R[link][i][0] = x;
        R[link][i][1] = z;
        R[link][i][2] = -y;
      } else {  // 5, 6, 7: Rx(-90°) Rz(q)
        R[link][i][0] = c * x - s * z;
        R[link][i][1] = -s * x - c * z;
        R[link][i][2] = y;
      }
      double base = p[P][i];
      if (link == 2) base += l1 * z;
      else if (link == 3) base += l2 * x;
      else if (link == 4) base -= q[9] * y;
      else if (link == 6) base += l5 * x;
      else if (link == 7) base += l6 * y;
      p[link][i] = base;
    }
  }
  euler_rotation(q[16], q[17], q[18], R[8]);
  for (int i = 0; i < 3; ++i) p[8][i] = q[13 + i];
}

// Six motion axes of a yaw-pitch-roll floating body at (R, p): x, y, z along the world axes, then psi about
// the world z, theta about Rz(psi) y and phi about the body x, all through p.
inline void floating_axes(double psi, const double R[3][3], const double p[3], double S[6][6]) {
  for (int j = 0; j < 3; ++j) {
    for (int k = 0; k < 6; ++k) S[j][k] = 0.0;
    S[j][3 + j] = 1.0;
  }
  revolute_axis(S[3], 0.0, 0.0, 1.0, p);
  revolute_axis(S[4], -std::sin(psi), std::cos(psi), 0.0, p);
  revolute_axis(S[5], R[0][0], R[1][0], R[2][0], p);
}

// Motion axes (world Plücker) of the 13 chain joints and the 6 seat joints, after frames().
inline void motion_axes(const double* q, Data& d) {
  floating_axes(q[3], d.R[0], d.p[0], d.Sc);
  for (int link = 1; link < 8; ++link) {
    double* S = d.Sc[5 + link];
    const double u0 = d.R[link][0][2], u1 = d.R[link][1][2], u2 = d.R[link][2][2];
    if (link == 4) {
      S[0] = 0.0;
      S[1] = 0.0;
      S[2] = 0.0;
      S[3] = u0;
      S[4] = u1;
      S[5] = u2;
    } else {
      revolute_axis(S, u0, u1, u2, d.p[link]);
    }
  }
  floating_axes(q[16], d.R[8], d.p[8], d.Ss);
}

}  // namespace crane
