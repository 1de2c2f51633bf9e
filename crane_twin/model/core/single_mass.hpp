// LuGre on a single mass (crane_twin.model.lugre): the canonical checks run on the crane's own friction code.
#pragma once

#include "friction.hpp"

namespace crane {

// Friction (force reading, unit normal load) at the end of each of n steps along a prescribed displacement
// x sampled at half steps (2n+1 values); out has n+1 values, out[0] = 0.
inline void prescribed_motion(const double* x, int n, double h, const Friction& f, double* out) {
  double z = 0.0;
  out[0] = 0.0;
  for (int s = 0; s < n; ++s) {
    const double v = (x[2 * s + 2] - x[2 * s]) / h;
    z = lugre_advance(v, z, h, 1.0, f, Reading::force);
    // force at the step end: z just updated, ż from the same frozen velocity
    out[s + 1] = lugre_stage(v, z, 0.0, 1.0, f, Reading::force).force;
  }
}

// Mass m [kg] on a spring k [N/m] whose end moves at v_pull [m/s], integrated like the crane: RK4 for
// (x, v), the exact frozen-velocity update of z. out (n, 4): time [s], position [m], velocity [m/s], friction [N].
inline void spring_pulled_mass(double m, double k, double v_pull, int n, double h, const Friction& f, double* out) {
  const Reading r = Reading::force;
  double x = 0.0, v = 0.0, z = 0.0;
  for (int s = 0; s < n; ++s) {
    const double t = s * h;
    const double f1 = lugre_stage(v, z, 0.0, 1.0, f, r).force;
    const double a1 = (k * (v_pull * t - x) - f1) / m;
    const double x2 = x + 0.5 * h * v, v2 = v + 0.5 * h * a1;
    const double f2 = lugre_stage(v2, z, 0.5 * h, 1.0, f, r).force;
    const double a2 = (k * (v_pull * (t + 0.5 * h) - x2) - f2) / m;
    const double x3 = x + 0.5 * h * v2, v3 = v + 0.5 * h * a2;
    const double f3 = lugre_stage(v3, z, 0.5 * h, 1.0, f, r).force;
    const double a3 = (k * (v_pull * (t + 0.5 * h) - x3) - f3) / m;
    const double x4 = x + h * v3, v4 = v + h * a3;
    const double f4 = lugre_stage(v4, z, h, 1.0, f, r).force;
    const double a4 = (k * (v_pull * (t + h) - x4) - f4) / m;
    z = lugre_advance((v + 2 * v2 + 2 * v3 + v4) / 6.0, z, h, 1.0, f, r);
    x += h / 6.0 * (v + 2 * v2 + 2 * v3 + v4);
    v += h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4);
    out[4 * s] = t + h;
    out[4 * s + 1] = x;
    out[4 * s + 2] = v;
    out[4 * s + 3] = lugre_stage(v, z, 0.0, 1.0, f, r).force;
  }
}

}  // namespace crane
