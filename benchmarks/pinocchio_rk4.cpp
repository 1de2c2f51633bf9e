// RK4 on Pinocchio's articulated-body algorithm (ABA) for the crane's 19-joint chain, no friction: the
// comparison of benchmarks/bench_model.py. chain.hpp (generated there) builds the chain and holds the
// equilibrium configuration Q0. Prints JSON: CPU microseconds per step.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>

#include <cstdio>
#include <cstdlib>
#include <ctime>

#include "chain.hpp"

int main(int argc, char** argv) {
  const long steps = argc > 1 ? std::atol(argv[1]) : 130000;
  pinocchio::Model model;
  build_chain(model);
  pinocchio::Data data(model);
  Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(Q0, model.nq);
  Eigen::VectorXd v = Eigen::VectorXd::Zero(model.nv), tau = Eigen::VectorXd::Zero(model.nv);
  Eigen::VectorXd q2(model.nq), q3(model.nq), q4(model.nq), v2(model.nv), v3(model.nv), v4(model.nv);
  Eigen::VectorXd k1(model.nv), k2(model.nv), k3(model.nv), k4(model.nv);
  const double h = 1e-4;
  // a viscous torque in every joint keeps the free chain (no supports, no drives) from running away; the
  // ABA's cost does not depend on the torque
  auto accel = [&](const Eigen::VectorXd& qs, const Eigen::VectorXd& vs, Eigen::VectorXd& a) {
    tau = -1e3 * vs;
    a = pinocchio::aba(model, data, qs, vs, tau);
  };
  const std::clock_t start = std::clock();
  for (long s = 0; s < steps; ++s) {
    accel(q, v, k1);
    pinocchio::integrate(model, q, v * (0.5 * h), q2);
    v2 = v + 0.5 * h * k1;
    accel(q2, v2, k2);
    pinocchio::integrate(model, q, v2 * (0.5 * h), q3);
    v3 = v + 0.5 * h * k2;
    accel(q3, v3, k3);
    pinocchio::integrate(model, q, v3 * h, q4);
    v4 = v + h * k3;
    accel(q4, v4, k4);
    pinocchio::integrate(model, q, (v + 2.0 * v2 + 2.0 * v3 + v4) * (h / 6.0), q);
    v += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  const double cpu = double(std::clock() - start) / CLOCKS_PER_SEC;
  std::printf("{\"us_per_step\": %.4f, \"finite\": %s}\n", cpu / steps * 1e6, q.allFinite() ? "true" : "false");
  return 0;
}
