// The anti-alias decimator's filter: cascaded second-order sections, every factor-th output kept.
#pragma once

#include <cstddef>

namespace crane {

// Run the n x c samples x (row-major) through the sections and keep the outputs of rows first,
// first + factor, ... into out (row stride out_row, column stride out_col, in elements).
//
// The arithmetic per channel is scipy's sosfilt (transposed direct form II, scipy/signal/_sosfilt.pyx)
// operation for operation, so the samples are bit-identical to it (test/test_decimation_kernel.py).
// Channels are the inner loop: they are independent, so the compiler runs several at once, and blocks
// come row-major from the simulator, so no transposed copies. z0, z1 (sections, c) are the two delay
// states of each section, updated in place; cur (c) is scratch.
inline void sos_decimate(const double* sos, int sections, const double* x, std::ptrdiff_t n, std::ptrdiff_t c,
                         double* z0, double* z1, std::ptrdiff_t first, std::ptrdiff_t factor, double* out,
                         std::ptrdiff_t out_row, std::ptrdiff_t out_col, double* cur) {
  std::ptrdiff_t k = 0;
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    for (std::ptrdiff_t ch = 0; ch < c; ++ch) cur[ch] = x[i * c + ch];
    for (int s = 0; s < sections; ++s) {
      const double b0 = sos[6 * s], b1 = sos[6 * s + 1], b2 = sos[6 * s + 2], a1 = sos[6 * s + 4],
                   a2 = sos[6 * s + 5];
      double* za = z0 + s * c;
      double* zb = z1 + s * c;
      for (std::ptrdiff_t ch = 0; ch < c; ++ch) {
        const double xc = cur[ch];
        const double xn = b0 * xc + za[ch];
        za[ch] = b1 * xc - a1 * xn + zb[ch];
        zb[ch] = b2 * xc - a2 * xn;
        cur[ch] = xn;
      }
    }
    if (i >= first && (i - first) % factor == 0) {
      for (std::ptrdiff_t ch = 0; ch < c; ++ch) out[k * out_row + ch * out_col] = cur[ch];
      ++k;
    }
  }
}

}  // namespace crane
