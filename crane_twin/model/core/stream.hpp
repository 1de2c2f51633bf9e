// The simulator node's block: RK4 steps, then each stream's anti-alias decimator over the step outputs.
//
// What crane_twin.runtime.pipeline.TwinStream did in numpy per block (gather the kernel's per-step arrays
// into each decimator's channels, filter, decimate, sample the orientations at the Imu instants), in one
// call: in real time a 2 ms block's numpy glue cost about a fifth of the pacing thread's CPU, against
// this code's few microseconds. The arithmetic is decimate.hpp's, so the samples are bit-identical to
// crane_twin.model.decimation.Decimator's (test/test_stream_kernel.py).
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

#include "decimate.hpp"
#include "integrator.hpp"
#include "model.hpp"

namespace crane {

// One stream's decimator: the sections of decimate.hpp over `channels` channels, every factor-th output,
// its state carried from block to block (crane_twin.model.decimation.Decimator, step for step).
class StreamDecimator {
 public:
  // sos (sections x 6) and zi_unit (sections x 2, the unit step's steady state); no sections: factor 1,
  // the samples pass unfiltered.
  StreamDecimator(std::vector<double> sos, std::vector<double> zi_unit, std::ptrdiff_t channels,
                  std::ptrdiff_t factor)
      : sos_(std::move(sos)),
        zi_unit_(std::move(zi_unit)),
        sections_(int(sos_.size() / 6)),
        channels_(channels),
        factor_(factor),
        z0_(sos_.size() / 6 * channels),
        z1_(sos_.size() / 6 * channels),
        cur_(channels) {}

  std::ptrdiff_t channels() const { return channels_; }
  std::ptrdiff_t factor() const { return factor_; }

  // Row of the next block whose step is an output instant (the first output of that block, if it has one).
  std::ptrdiff_t first() const { return sections_ == 0 ? 0 : factor_ - 1 - phase_; }

  // Outputs of a block of n rows (the count process would give).
  std::ptrdiff_t outputs(std::ptrdiff_t n) const {
    const std::ptrdiff_t f = first();
    return f < n ? (n - 1 - f) / (sections_ == 0 ? 1 : factor_) + 1 : 0;
  }

  // Filter the n rows of x (n x channels, row-major) and write the decimated rows to out (row-major,
  // outputs(n) rows); the filter starts in steady state at the first row it is given.
  void process(const double* x, std::ptrdiff_t n, double* out) {
    if (n == 0) return;
    if (sections_ == 0) {
      std::copy(x, x + n * channels_, out);
      return;
    }
    if (!started_) {
      for (int s = 0; s < sections_; ++s)
        for (std::ptrdiff_t ch = 0; ch < channels_; ++ch) {
          z0_[s * channels_ + ch] = zi_unit_[2 * s] * x[ch];
          z1_[s * channels_ + ch] = zi_unit_[2 * s + 1] * x[ch];
        }
      started_ = true;
    }
    sos_decimate(sos_.data(), sections_, x, n, channels_, z0_.data(), z1_.data(), first(), factor_, out, channels_,
                 1, cur_.data());
    phase_ = (phase_ + n) % factor_;
  }

 private:
  std::vector<double> sos_, zi_unit_;
  int sections_;
  std::ptrdiff_t channels_, factor_;
  std::vector<double> z0_, z1_, cur_;
  std::ptrdiff_t phase_ = 0;  // samples taken since the last output
  bool started_ = false;
};

// Channels of the three streams, in the order of TwinStream's StreamBlock.
constexpr int ACCEL_CHANNELS = 2 * NPOINT * 3;      // acceleration, then angular velocity; point by point, x y z
constexpr int JOINT_CHANNELS = NQ + NQ + NDRIVE;     // q, qd, the drive efforts
constexpr int LOADS_CHANNELS = 2 * NJ * 3;           // force, then moment; joint by joint, x y z

// Where a block's decimated streams go; each has room for its decimator's outputs(n) rows.
struct StreamOutputs {
  double* accel;   // (m, ACCEL_CHANNELS)
  double* quat;    // (m, NPOINT, 4): the orientations at the Imu instants, sampled
  double* joint;   // (k, NQ + NQ): q, qd
  double* effort;  // (k, NQ): the drive efforts on the driven coordinates, 0 on the others
  double* loads;   // (l, LOADS_CHANNELS)
};

// The node's streams, block after block: the kernel's outputs of n steps and the three decimators.
class StreamBlocks {
 public:
  StreamBlocks(StreamDecimator accel, StreamDecimator joint, StreamDecimator loads)
      : accel_(std::move(accel)), joint_(std::move(joint)), loads_(std::move(loads)) {}

  const StreamDecimator& accel() const { return accel_; }
  const StreamDecimator& joint() const { return joint_; }
  const StreamDecimator& loads() const { return loads_; }

  // Integrate n steps (advance_block) and decimate its outputs into o; on an integration failure nothing
  // is decimated (the run ends there).
  Status advance(const Model& m, Data& d, double* state, const double* dpos, const double* dvel, int n, double h,
                 Stats stats, const StreamOutputs& o) {
    resize(n);
    const BlockOutputs b{q_.data(),      qd_.data(),   drive_.data(), friction_.data(), mu_.data(),
                         rforce_.data(), rmoment_.data(), acc_.data(),  angvel_.data(),   quat_.data()};
    const Status status = advance_block(m, d, state, dpos, dvel, n, h, b, stats);
    if (status != OK) return status;
    // Orientation at the acceleration instants: the rows the acceleration decimator outputs.
    const std::ptrdiff_t first = accel_.first(), stride = accel_.factor();
    for (std::ptrdiff_t i = first, r = 0; i < n; i += stride, ++r)
      std::copy(&quat_[16 * i], &quat_[16 * i] + 16, o.quat + 16 * r);
    for (int s = 0; s < n; ++s) {
      double* a = &rows_[std::size_t(ACCEL_CHANNELS) * s];
      std::copy(&acc_[12 * s], &acc_[12 * s] + 12, a);
      std::copy(&angvel_[12 * s], &angvel_[12 * s] + 12, a + 12);
    }
    accel_.process(rows_.data(), n, o.accel);
    const std::ptrdiff_t k = joint_.outputs(n);
    for (int s = 0; s < n; ++s) {
      double* a = &rows_[std::size_t(JOINT_CHANNELS) * s];
      std::copy(&q_[NQ * s], &q_[NQ * s] + NQ, a);
      std::copy(&qd_[NQ * s], &qd_[NQ * s] + NQ, a + NQ);
      std::copy(&drive_[NDRIVE * s], &drive_[NDRIVE * s] + NDRIVE, a + 2 * NQ);
    }
    joined_.resize(std::size_t(JOINT_CHANNELS) * k);
    joint_.process(rows_.data(), n, joined_.data());
    for (std::ptrdiff_t r = 0; r < k; ++r) {
      const double* a = &joined_[std::size_t(JOINT_CHANNELS) * r];
      std::copy(a, a + 2 * NQ, o.joint + 2 * NQ * r);
      double* e = o.effort + NQ * r;
      std::fill(e, e + NQ, 0.0);
      for (int i = 0; i < NDRIVE; ++i) e[6 + DRIVEN[i]] = a[2 * NQ + i];
    }
    for (int s = 0; s < n; ++s) {
      double* a = &rows_[std::size_t(LOADS_CHANNELS) * s];
      std::copy(&rforce_[21 * s], &rforce_[21 * s] + 21, a);
      std::copy(&rmoment_[21 * s], &rmoment_[21 * s] + 21, a + 21);
    }
    loads_.process(rows_.data(), n, o.loads);
    return OK;
  }

 private:
  void resize(int n) {
    const std::size_t r = std::size_t(n);
    if (q_.size() >= r * NQ) return;
    q_.resize(r * NQ), qd_.resize(r * NQ), drive_.resize(r * NDRIVE), friction_.resize(r * NJ), mu_.resize(r * NJ);
    rforce_.resize(r * NJ * 3), rmoment_.resize(r * NJ * 3), acc_.resize(r * NPOINT * 3);
    angvel_.resize(r * NPOINT * 3), quat_.resize(r * NPOINT * 4);
    rows_.resize(r * std::max({ACCEL_CHANNELS, JOINT_CHANNELS, LOADS_CHANNELS}));
  }

  StreamDecimator accel_, joint_, loads_;
  // The kernel's per-step outputs of the current block, then one stream's channels at a time.
  std::vector<double> q_, qd_, drive_, friction_, mu_, rforce_, rmoment_, acc_, angvel_, quat_, rows_, joined_;
};

}  // namespace crane
