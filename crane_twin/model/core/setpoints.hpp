// Drive setpoints from trajectory knots: piecewise quintic Hermite evaluation (crane_twin.setpoints).
#pragma once

#include <cstdint>

namespace crane {

// Fill pos, vel, acc (m, nd) at times t_ns (m,) [ns] from K knots: times kt [ns] (strictly increasing;
// one knot means "hold"), positions kp, velocities kv, accelerations ka (K, nd), all row-major.
//
// Compiled because the node samples 81 half-step times per 40-step block, where numpy's masks, fancy
// indexing and ~40 temporaries cost ~0.13 ms a call. The arithmetic is crane_twin.setpoints.quintic_hermite's,
// term for term and in the same order (built without floating-point contraction), so the result is
// bit-identical to evaluating it with numpy; test/test_setpoints_compiled.py checks that.
inline void evaluate_knots(const std::int64_t* kt, std::int64_t nk, const double* kp, const double* kv,
                           const double* ka, std::int64_t nd, const std::int64_t* t_ns, std::int64_t m, double* pos,
                           double* vel, double* acc) {
  const std::int64_t first = kt[0], last = kt[nk - 1];
  for (std::int64_t i = 0; i < m; ++i) {
    const std::int64_t t = t_ns[i];
    double* P = pos + i * nd;
    double* V = vel + i * nd;
    double* A = acc + i * nd;
    if (t >= last || t <= first) {
      // Outside the knots the setpoint holds the end value with zero rates; an exact hit of the first or
      // last of several knots keeps that knot's rates.
      const std::int64_t k = t >= last ? nk - 1 : 0;
      const bool rates = nk > 1 && (t == first || t == last);
      for (std::int64_t j = 0; j < nd; ++j) {
        P[j] = kp[k * nd + j];
        V[j] = rates ? kv[k * nd + j] : 0.0;
        A[j] = rates ? ka[k * nd + j] : 0.0;
      }
      continue;
    }
    // Segment [kt[k], kt[k+1]) holding t, as searchsorted(kt, t, "right") - 1.
    std::int64_t lo = 0, hi = nk - 1;
    while (hi - lo > 1) {
      const std::int64_t mid = (lo + hi) / 2;
      if (kt[mid] <= t) lo = mid;
      else hi = mid;
    }
    const std::int64_t k = lo;
    // Times relative to the segment start in seconds, from exact integer differences.
    const double h = double(kt[k + 1] - kt[k]) * 1e-9;
    const double tau = double(t - kt[k]) * 1e-9;
    const double s = tau / h;  // quintic_hermite's (t - t0) / h with t0 = 0.0, exactly
    const double s2 = s * s, s3 = s2 * s, s4 = s3 * s, s5 = s4 * s;
    const double h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5;
    const double h1 = s - 6 * s3 + 8 * s4 - 3 * s5;
    const double h2 = 0.5 * (s2 - 3 * s3 + 3 * s4 - s5);
    const double h3 = 10 * s3 - 15 * s4 + 6 * s5;
    const double h4 = -4 * s3 + 7 * s4 - 3 * s5;
    const double h5 = 0.5 * (s3 - 2 * s4 + s5);
    const double d0 = -30 * s2 + 60 * s3 - 30 * s4;
    const double d1 = 1 - 18 * s2 + 32 * s3 - 15 * s4;
    const double d2 = 0.5 * (2 * s - 9 * s2 + 12 * s3 - 5 * s4);
    const double d4 = -12 * s2 + 28 * s3 - 15 * s4;
    const double d5 = 0.5 * (3 * s2 - 8 * s3 + 5 * s4);
    const double e0 = -60 * s + 180 * s2 - 120 * s3;
    const double e1 = -36 * s + 96 * s2 - 60 * s3;
    const double e2 = 0.5 * (2 - 18 * s + 36 * s2 - 20 * s3);
    const double e4 = -24 * s + 84 * s2 - 60 * s3;
    const double e5 = 0.5 * (6 * s - 24 * s2 + 20 * s3);
    for (std::int64_t j = 0; j < nd; ++j) {
      const double p0 = kp[k * nd + j], v0 = kv[k * nd + j], a0 = ka[k * nd + j];
      const double p1 = kp[(k + 1) * nd + j], v1 = kv[(k + 1) * nd + j], a1 = ka[(k + 1) * nd + j];
      P[j] = h0 * p0 + h1 * h * v0 + h2 * h * h * a0 + h3 * p1 + h4 * h * v1 + h5 * h * h * a1;
      V[j] = (d0 * p0 - d0 * p1) / h + d1 * v0 + d2 * h * a0 + d4 * v1 + d5 * h * a1;
      A[j] = (e0 * p0 - e0 * p1) / (h * h) + (e1 * v0 + e4 * v1) / h + e2 * a0 + e5 * a1;
    }
  }
}

}  // namespace crane
