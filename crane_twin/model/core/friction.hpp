// LuGre friction (paper eq. 2.1) and the joints' normal loads from their reaction wrenches.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "model.hpp"

namespace crane {

struct LuGre {
  double force;  // friction torque [N m] or force [N]
  double mu;     // coefficient [-]
  double z;      // bristle state at the stage
  double zd;     // its rate
};

// g(v) = μk + (μs - μk) exp(-(v/v_S)^2).
inline double stribeck(double v, double mk, double ms, double vs) {
  const double x = v / vs;
  const double xx = x * x;
  // exp(-746) is below half the smallest subnormal, i.e. exactly 0.0: the same number without the call
  // (sliding joints, |v| > 27 v_S, mostly)
  if (xx > 746.0) return mk + (ms - mk) * 0.0;
  return mk + (ms - mk) * std::exp(-xx);
}

// Factor on Table 3's σ0 and σ1: 1, or in the coefficient reading min(1, cap / (σ0·N)).
//
// In the coefficient reading the bristles act on the joint with the pre-sliding stiffness σ0·N and damping
// σ1·N. A bristle cannot be stiffer than the contact it sits on (slide pads, bearing races), and RK4 at
// 1e-4 s cannot carry a pre-sliding mode far beyond ω·h ≈ 1: the cap bounds σ0·N. σ1 is scaled by the same
// factor, so the bristle time constant σ1/σ0 stays Table 3's.
inline double bristle_scale(const Friction& f, double nload, Reading reading) {
  if (reading == Reading::coefficient && nload > 0.0 && f.sigma0 * nload > f.stiffness_cap)
    return f.stiffness_cap / (f.sigma0 * nload);
  return 1.0;
}

// LuGre at a stage tau [s] into the step with the Stribeck level g already evaluated (and scaled by the
// load in the force reading).
//
// The bristle state is advanced from its step-start value z0 by the exact solution of ż = v - λ z at
// frozen velocity (λ = σ0 |v| / g): z(τ) = z_ss + (z0 - z_ss) e^{-λτ}, z_ss = sgn(v) g / σ0. This is
// unconditionally stable however stiff λ is.
inline LuGre lugre_core(double v, double z0, double tau, double g, double nload, double s0, double s1, double s2,
                        Reading reading) {
  double z, zd;
  if (v == 0.0) {
    z = z0;
    zd = 0.0;
  } else if (g <= 1e-300) {  // no load, no friction capacity: the bristles relax at once
    z = 0.0;
    zd = 0.0;
  } else {
    const double lam = s0 * std::fabs(v) / g;
    const double zss = v > 0.0 ? g / s0 : -g / s0;
    // at tau = 0 (the step's final evaluation) exp(-0) is exactly 1: skip the call
    const double decay =
        (tau == 0.0 && lam < std::numeric_limits<double>::infinity()) ? 1.0 : std::exp(-lam * tau);
    z = zss + (z0 - zss) * decay;
    zd = v - lam * z;
  }
  const double val = s0 * z + s1 * zd + s2 * v;
  if (reading == Reading::force) return {val, nload > 0.0 ? val / nload : 0.0, z, zd};
  return {val * nload, val, z, zd};
}

// LuGre friction of one joint at a stage tau [s] into the step (normal load nload [N m | N]).
inline LuGre lugre_stage(double v, double z0, double tau, double nload, const Friction& f, Reading reading) {
  double g = stribeck(v, f.mu_k, f.mu_s, f.v_s);
  if (reading == Reading::force) g = g * nload;
  const double scale = bristle_scale(f, nload, reading);
  return lugre_core(v, z0, tau, g, nload, f.sigma0 * scale, f.sigma1 * scale, f.sigma2, reading);
}

// Bristle state after a full step h at mean velocity v (the same exact update).
inline double lugre_advance(double v, double z0, double h, double nload, const Friction& f, Reading reading) {
  return lugre_stage(v, z0, h, nload, f, reading).z;
}

inline double perpendicular(double x0, double x1, double x2, double along) {
  return std::sqrt(std::max(x0 * x0 + x1 * x1 + x2 * x2 - along * along, 0.0));
}

// Normal load of crane joint i (0-based) from its reaction wrench (world, at the origin; d.reaction[6 + i]).
//
// Revolute: r (|F_perp| + a |F_axial| + 2 |M_perp| / span) [N m], M about the joint origin; prismatic:
// |F_perp| + 2 |M_perp| / span [N], M about the midpoint of the two slide pads and span their distance
// (with a telescope length > 0; else M about the tip and the fixed span).
inline double normal_load(int i, const Data& d, const Friction& f) {
  const int link = i + 1;
  const double u0 = d.R[link][0][2], u1 = d.R[link][1][2], u2 = d.R[link][2][2];
  const double* p = d.p[link];
  const double* W = d.reaction[6 + i];
  const double f0 = W[3], f1 = W[4], f2 = W[5];
  const double n0 = W[0] - (p[1] * f2 - p[2] * f1);
  const double n1 = W[1] - (p[2] * f0 - p[0] * f2);
  const double n2 = W[2] - (p[0] * f1 - p[1] * f0);
  const double fa = f0 * u0 + f1 * u1 + f2 * u2;
  const double fp = perpendicular(f0, f1, f2, fa);
  const double na = n0 * u0 + n1 * u1 + n2 * u2;
  const double mp = perpendicular(n0, n1, n2, na);
  if (i == PRISMATIC) {
    if (f.telescope_length > 0.0) {
      // Slide pads: the front pad sits in the jib mouth (pad_front from the jib pivot), the rear pad on
      // the telescope's inner end (its length behind the tip). They carry the bending moment about their
      // midpoint over their distance, which shrinks as the telescope extends (never below the span).
      const double* pj = d.p[3];
      const double d0 = p[0] - pj[0], d1 = p[1] - pj[1], d2 = p[2] - pj[2];
      const double ext = std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);  // z_c4: pivot to tip
      const double rear = ext - f.telescope_length;
      const double span = std::max(f.pad_front - rear, f.span);
      const double c = 0.5 * (f.pad_front + rear) / ext;  // pad midpoint, fraction of pivot -> tip
      const double pc0 = pj[0] + c * d0, pc1 = pj[1] + c * d1, pc2 = pj[2] + c * d2;
      const double m0 = W[0] - (pc1 * f2 - pc2 * f1);
      const double m1 = W[1] - (pc2 * f0 - pc0 * f2);
      const double m2 = W[2] - (pc0 * f1 - pc1 * f0);
      const double ma = m0 * u0 + m1 * u1 + m2 * u2;
      return fp + 2.0 * perpendicular(m0, m1, m2, ma) / span;
    }
    return fp + 2.0 * mp / f.span;
  }
  return f.radius * (fp + f.axial * std::fabs(fa) + 2.0 * mp / f.span);
}

}  // namespace crane
