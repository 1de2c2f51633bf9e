// RK4 over a block of steps, LuGre bristles advanced exactly at the step's mean velocity and load.
#pragma once

#include <algorithm>
#include <cmath>

#include "dynamics.hpp"
#include "friction.hpp"
#include "model.hpp"
#include "outputs.hpp"

namespace crane {

// The integrator's state between blocks, one contiguous array of STATE_SIZE numbers.
constexpr int Q = 0, QD = 19, Z = 38, QDD = 45, GUESS = 64, NLOAD = 83, STATE_SIZE = 90;

// A block's output arrays, n rows each.
struct BlockOutputs {
  double* q;        // (n, 19)
  double* qd;       // (n, 19)
  double* drive;    // (n, 5)
  double* friction; // (n, 7)
  double* mu;       // (n, 7)
  double* rforce;   // (n, 7, 3)
  double* rmoment;  // (n, 7, 3)
  double* acc;      // (n, 4, 3)
  double* angvel;   // (n, 4, 3)
  double* quat;     // (n, 4, 4)
};

// Loop statistics: max loop iterations, max relative loop change, evaluations, total loop iterations.
struct Stats {
  double* v;  // (4,)
  void record(const Data& d) {
    v[0] = std::max(v[0], double(d.loop_iterations));
    v[1] = std::max(v[1], d.loop_change);
    v[3] += d.loop_iterations;
  }
};

enum Status { OK = 0, DIVERGED = 1, NOT_SPD = 2 };

inline void drive_vectors(const double* dpos, const double* dvel, int k, double* qdr, double* qddr) {
  for (int i = 0; i < NDRIVE; ++i) {
    qdr[DRIVEN[i]] = dpos[NDRIVE * k + i];
    qddr[DRIVEN[i]] = dvel[NDRIVE * k + i];
  }
}

// Integrate n RK4 steps of size h [s]; dpos, dvel (2n+1, 5) are drive setpoints at half steps.
//
// state holds q, qd, z, the cached qdd at the current state (valid: the previous step's final evaluation
// with the same drive input), the loop guess and the normal loads. The final evaluation of each step gives
// both that step's outputs and the next step's first RK4 stage.
inline Status advance_block(const Model& m, Data& d, double* state, const double* dpos, const double* dvel, int n,
                            double h, const BlockOutputs& o, Stats stats) {
  double* q = state + Q;
  double* qd = state + QD;
  double* z = state + Z;
  double* k1 = state + QDD;
  double* guess = state + GUESS;
  double qdr[NJ] = {}, qddr[NJ] = {};
  double q2[NQ], qd2[NQ], q3[NQ], qd3[NQ], q4[NQ], qd4[NQ], a2[NQ], a3[NQ], a4[NQ];
  double nl[4][NJ];
  const double half = 0.5 * h;
  for (int s = 0; s < n; ++s) {
    // stage 1: the cached evaluation at the step start
    for (int i = 0; i < NJ; ++i) nl[0][i] = state[NLOAD + i];
    // stages 2..4: the state q + c dq, qd + c dqd, evaluated tau into the step from the loop guess g
    auto stage = [&](double c, const double* dq, const double* dqd, double* qs, double* qds, double tau,
                     const double* g, double* a, double* loads) {
      for (int k = 0; k < NQ; ++k) {
        qs[k] = q[k] + c * dq[k];
        qds[k] = qd[k] + c * dqd[k];
      }
      if (!dynamics(m, d, qs, qds, z, tau, qdr, qddr, g, a)) return false;
      stats.record(d);
      std::copy(d.normal_load, d.normal_load + NJ, loads);
      return true;
    };
    drive_vectors(dpos, dvel, 2 * s + 1, qdr, qddr);
    if (!stage(half, qd, k1, q2, qd2, half, guess, a2, nl[1])) return NOT_SPD;
    if (!stage(half, qd2, a2, q3, qd3, half, a2, a3, nl[2])) return NOT_SPD;
    drive_vectors(dpos, dvel, 2 * s + 2, qdr, qddr);
    if (!stage(h, qd3, a3, q4, qd4, h, a3, a4, nl[3])) return NOT_SPD;
    // bristle states: exact update at the step's mean velocity (and mean normal load)
    for (int i = 0; i < NJ; ++i) {
      if (!m.friction[i].enabled) continue;
      const double vbar = (qd[6 + i] + 2.0 * qd2[6 + i] + 2.0 * qd3[6 + i] + qd4[6 + i]) / 6.0;
      const double nbar = (nl[0][i] + 2.0 * nl[1][i] + 2.0 * nl[2][i] + nl[3][i]) / 6.0;
      z[i] = lugre_advance(vbar, z[i], h, nbar, m.friction[i], m.reading);
    }
    for (int k = 0; k < NQ; ++k) {
      q[k] = q[k] + h / 6.0 * (qd[k] + 2.0 * qd2[k] + 2.0 * qd3[k] + qd4[k]);
      qd[k] = qd[k] + h / 6.0 * (k1[k] + 2.0 * a2[k] + 2.0 * a3[k] + a4[k]);
    }
    for (int k = 0; k < NQ; ++k)
      if (!(std::isfinite(q[k]) && std::isfinite(qd[k])) || std::fabs(qd[k]) > 1e3) return DIVERGED;
    // final evaluation: outputs of this step and stage 1 of the next
    if (!dynamics(m, d, q, qd, z, 0.0, qdr, qddr, a4, k1)) return NOT_SPD;
    stats.record(d);
    stats.v[2] += 4;
    for (int k = 0; k < NQ; ++k) guess[k] = k1[k];
    for (int i = 0; i < NJ; ++i) state[NLOAD + i] = d.normal_load[i];
    std::copy(q, q + NQ, o.q + NQ * s);
    std::copy(qd, qd + NQ, o.qd + NQ * s);
    outputs(m, d, k1, {o.drive + NDRIVE * s, o.rforce + 21 * s, o.rmoment + 21 * s, o.acc + 12 * s,
                       o.angvel + 12 * s, o.quat + 16 * s});
    std::copy(d.friction, d.friction + NJ, o.friction + NJ * s);
    std::copy(d.mu, d.mu + NJ, o.mu + NJ * s);
  }
  return OK;
}

// Fill the cached qdd (and normal loads) of state at its current q, qd, z and drive input (dpos0, dvel0 (5,)).
inline bool evaluate_state(const Model& m, Data& d, double* state, const double* dpos0, const double* dvel0) {
  double qdr[NJ] = {}, qddr[NJ] = {}, qdd[NQ];
  drive_vectors(dpos0, dvel0, 0, qdr, qddr);
  const bool ok = dynamics(m, d, state + Q, state + QD, state + Z, 0.0, qdr, qddr, state + GUESS, qdd);
  std::copy(qdd, qdd + NQ, state + QDD);
  std::copy(qdd, qdd + NQ, state + GUESS);
  std::copy(d.normal_load, d.normal_load + NJ, state + NLOAD);
  return ok;
}

}  // namespace crane
