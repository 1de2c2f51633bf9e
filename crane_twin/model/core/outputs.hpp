// Per-step outputs: drive efforts, joint reactions in link frames, point accelerations, angular velocities
// and orientations of the output points' carriers.
#pragma once

#include <cmath>

#include "dynamics.hpp"
#include "model.hpp"
#include "spatial.hpp"

namespace crane {

// Where one step's outputs go (row s of each array of a block).
struct StepOutputs {
  double* drive;      // (5,) drive efforts [N m | N]
  double* rforce;     // (7, 3) reaction force on link i from link i-1, frame (c,i) axes [N]
  double* rmoment;    // (7, 3) its moment about frame (c,i)'s origin [N m]
  double* acc;        // (4, 3) dynamic acceleration (gravity excluded) in the carrier's axes [m/s²]
  double* angvel;     // (4, 3) carrier's angular velocity in its own axes [rad/s]
  double* quat;       // (4, 4) carrier orientation (x, y, z, w), body to world
};

// Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method), w >= 0.
inline void quaternion(const double R[3][3], double out[4]) {
  const double tr = R[0][0] + R[1][1] + R[2][2];
  double s, w, x, y, z;
  if (tr > 0.0) {
    s = std::sqrt(tr + 1.0) * 2.0;
    w = 0.25 * s;
    x = (R[2][1] - R[1][2]) / s;
    y = (R[0][2] - R[2][0]) / s;
    z = (R[1][0] - R[0][1]) / s;
  } else if (R[0][0] > R[1][1] && R[0][0] > R[2][2]) {
    s = std::sqrt(1.0 + R[0][0] - R[1][1] - R[2][2]) * 2.0;
    w = (R[2][1] - R[1][2]) / s;
    x = 0.25 * s;
    y = (R[0][1] + R[1][0]) / s;
    z = (R[0][2] + R[2][0]) / s;
  } else if (R[1][1] > R[2][2]) {
    s = std::sqrt(1.0 + R[1][1] - R[0][0] - R[2][2]) * 2.0;
    w = (R[0][2] - R[2][0]) / s;
    x = (R[0][1] + R[1][0]) / s;
    y = 0.25 * s;
    z = (R[1][2] + R[2][1]) / s;
  } else {
    s = std::sqrt(1.0 + R[2][2] - R[0][0] - R[1][1]) * 2.0;
    w = (R[1][0] - R[0][1]) / s;
    x = (R[0][2] + R[2][0]) / s;
    y = (R[1][2] + R[2][1]) / s;
    z = 0.25 * s;
  }
  if (w < 0.0) {
    x = -x;
    y = -y;
    z = -z;
    w = -w;
  }
  const double n = std::sqrt(x * x + y * y + z * z + w * w);
  out[0] = x / n;
  out[1] = y / n;
  out[2] = z / n;
  out[3] = w / n;
}

// The outputs at the evaluated state (after dynamics() with the accelerations qdd).
inline void outputs(const Model& m, Data& d, const double* qdd, const StepOutputs& o) {
  for (int k = 0; k < NDRIVE; ++k) o.drive[k] = d.drive_torque[DRIVEN[k]];
  reactions(qdd, d);
  for (int i = 0; i < NJ; ++i) {
    const int link = i + 1;
    const double* W = d.reaction[6 + i];
    const double* p = d.p[link];
    const double f0 = W[3], f1 = W[4], f2 = W[5];
    const double n0 = W[0] - (p[1] * f2 - p[2] * f1);
    const double n1 = W[1] - (p[2] * f0 - p[0] * f2);
    const double n2 = W[2] - (p[0] * f1 - p[1] * f0);
    const double(*R)[3] = d.R[link];
    for (int a = 0; a < 3; ++a) {
      o.rforce[3 * i + a] = R[0][a] * f0 + R[1][a] * f1 + R[2][a] * f2;
      o.rmoment[3 * i + a] = R[0][a] * n0 + R[1][a] * n1 + R[2][a] * n2;
    }
  }
  // seat spatial acceleration from its own chain; the column's from the chain's bias and q̈ parts
  double Aseat[6], Acol[6];
  for (int a = 0; a < 6; ++a) {
    double s = d.As[5][a];
    for (int j = 0; j < NS; ++j) s += d.Ss[j][a] * qdd[13 + j];
    Aseat[a] = s;
  }
  for (int a = 0; a < 6; ++a) Acol[a] = d.Ac[6][a] + d.dA[6][a];
  const double g = m.gravity;
  for (int k = 0; k < NPOINT; ++k) {
    const int carrier = m.points[k].carrier;
    const int fidx = carrier == 1 ? 8 : 1;
    const double* V = carrier == 1 ? d.Vs[5] : d.Vc[6];
    const double* A = carrier == 1 ? Aseat : Acol;
    const double(*R)[3] = d.R[fidx];
    double P[3], vP[3];
    for (int a = 0; a < 3; ++a) {
      P[a] = d.p[fidx][a];
      for (int b = 0; b < 3; ++b) P[a] += R[a][b] * m.points[k].where[b];
    }
    point_velocity(V, P, vP);
    // classical acceleration: a_O + α x P + ω x v_P; A carries +g (the fictitious ground acceleration)
    const double acc0 = A[3] + A[1] * P[2] - A[2] * P[1] + V[1] * vP[2] - V[2] * vP[1];
    const double acc1 = A[4] + A[2] * P[0] - A[0] * P[2] + V[2] * vP[0] - V[0] * vP[2];
    const double acc2 = A[5] + A[0] * P[1] - A[1] * P[0] + V[0] * vP[1] - V[1] * vP[0] - g;
    for (int a = 0; a < 3; ++a) o.acc[3 * k + a] = R[0][a] * acc0 + R[1][a] * acc1 + R[2][a] * acc2;
    // angular velocity and orientation belong to the carrier: computed once per carrier
    int first = k;
    for (int kk = 0; kk < k; ++kk) {
      if (m.points[kk].carrier == carrier) {
        first = kk;
        break;
      }
    }
    if (first < k) {
      for (int a = 0; a < 3; ++a) o.angvel[3 * k + a] = o.angvel[3 * first + a];
      for (int a = 0; a < 4; ++a) o.quat[4 * k + a] = o.quat[4 * first + a];
    } else {
      for (int a = 0; a < 3; ++a) o.angvel[3 * k + a] = R[0][a] * V[0] + R[1][a] * V[1] + R[2][a] * V[2];
      quaternion(R, o.quat + 4 * k);
    }
  }
}

}  // namespace crane
