// The crane's constant numbers (Model) and one evaluation's scratch (Data), as Pinocchio splits them.
//
// Spatial vectors are 6-vectors in world (Plücker) coordinates at the world origin: motion (ω, v_O),
// force (n_O, f). The base and the seat are floating bodies whose yaw-pitch-roll coordinates are written
// as chains of six virtual joints (x, y, z prismatic along the world axes, then ψ about z, θ about the
// rotated y, φ about the body x), so T(b) and T(s) are exactly the paper's matrices. Base + crane form one
// serial chain of 13 joints (chain bodies 0..4 massless, 5 = base, 6..12 = links (c,1)..(c,7)); the seat
// is a separate chain of 6 joints (body 5 = seat). The tree branches at the base: the mass matrix is
// block diagonal (13 x 13 chain, 6 x 6 seat), the seat coupled to the column only through its supports.
#pragma once

#include <vector>

namespace crane {

constexpr int NQ = 19;         // generalised coordinates
constexpr int NC = 13;         // base + crane chain
constexpr int NS = 6;          // seat chain
constexpr int NJ = 7;          // crane joints
constexpr int NBODY = 9;       // base, links 1..7, seat
constexpr int NPOINT = 4;      // output points
constexpr int NDRIVE = 5;      // driven crane joints
constexpr int DRIVEN[NDRIVE] = {0, 1, 2, 3, 6};  // in the order of crane_twin.cycle.DRIVE_NAMES
constexpr int PRISMATIC = 3;   // crane joint z(c,4), the telescope

enum class Reading { coefficient = 0, force = 1 };

// A rigid body in its own frame.
struct Body {
  double mass;        // [kg]
  double com[3];      // centre of mass [m]
  double inertia[9];  // about the CoM, row-major [kg m²]
};

// A 1-D spring-damper per world axis between a base point and its ground anchor.
struct BaseSupport {
  double point[3];      // on the base, base frame [m]
  double anchor[3];     // on the ground, world [m]
  double stiffness[3];  // [N/m]
  double damping[3];    // [N s/m]
};

// A spring-damper per column-frame axis between a seat point and its column point.
struct SeatSupport {
  double seat_point[3];    // seat frame [m]
  double column_point[3];  // column frame [m]
  double stiffness[3];
  double damping[3];
};

struct Drive {
  bool driven;
  double stiffness;  // [N m/rad | N/m]
  double damping;    // [N m s/rad | N s/m]
};

// LuGre parameters of one joint (paper eq. 2.1, Table 3) and its normal-load geometry.
struct Friction {
  bool enabled;
  double sigma0, sigma1, sigma2;  // bristle stiffness, damping, viscous
  double mu_k, mu_s, v_s;         // Stribeck curve
  double radius;                  // pin radius [m] (revolute)
  double axial;                   // axial-force factor
  double span;                    // bearing span [m] (the smallest pad distance for the telescope)
  double stiffness_cap;           // pre-sliding stiffness cap σ0·N (coefficient reading)
  double pad_front;               // telescope: front pad's distance from the jib pivot [m]
  double telescope_length;        // telescope: its length [m] (0: fixed span about the tip)
};

struct Point {
  int carrier;      // 0 column (c,1), 1 seat
  double where[3];  // in the carrier's frame [m]
};

struct Model {
  Body bodies[NBODY];
  double lengths[4];  // l(c,1), l(c,2), l(c,5), l(c,6) [m]
  std::vector<BaseSupport> base_supports;
  std::vector<SeatSupport> seat_supports;
  Drive drives[NJ];
  Friction friction[NJ];
  Point points[NPOINT];
  double gravity;     // [m/s²]
  Reading reading;
  double loop_tol;    // friction loop: relative change of the friction forces
  int loop_maxit;     // friction loop: iteration cap
};

// Spatial inertia about the world origin in compact form: the 6x6 [[Ī, m [c x]], [m [c x]^T, m 1]]
// has 10 distinct numbers; products with it take 24 multiplications instead of 36.
struct Inertia {
  double m;      // [kg]
  double h[3];   // m c, c the world CoM [kg m]
  double I[9];   // Ī about the world origin, row-major, symmetric [kg m²]
};

struct Data {
  // kinematics
  double R[NBODY][3][3];  // world frames: base (0), links 1..7, seat (8)
  double p[NBODY][3];
  double Sc[NC][6], Ss[NS][6];  // motion axes (world Plücker)
  double Vc[NC][6], Vs[NS][6];  // velocities
  double Ac[NC][6], As[NS][6];  // bias accelerations (q̈ = 0, gravity as a ground acceleration)
  Inertia inertia[NBODY];       // rows 0..7 chain bodies 5..12, row 8 seat
  Inertia composite[NC];        // composite inertias of the chain (CRBA)
  // forces
  double Fc[NC][6], Fs[NS][6];  // RNEA transmitted wrenches at q̈ = 0
  double external[3][6];        // support wrenches on base, column, seat
  double support_energy;        // [J]
  // joint space
  double M[NC][NC], Ms[NS][NS];  // mass matrix blocks
  double L[NC][NC], Ls[NS][NS];  // their Cholesky factors
  double dinv[NC], dinvs[NS];    // 1 / diag(L)
  double bias[NQ];               // C q̇ + g - s (the RNEA at q̈ = 0)
  double dA[NC][6];              // acceleration due to q̈
  double reaction[NC][6];        // joint reaction wrenches with q̈ (crane joints 6..12)
  // friction loop
  double normal_load[NJ];
  double friction[NJ];       // [N m | N]
  double mu[NJ];
  double z_stage[NJ];
  double stribeck[NJ];
  double drive_torque[NJ];
  double cache_scale[NJ], cache_mu[NJ], cache_z[NJ];  // the last LuGre call per joint
  double rhs[NQ];
  double yhead[NC], part[NC];  // forward solution of the base rows, partial sums of the crane rows
  int loop_iterations;
  double loop_change;
};

}  // namespace crane
