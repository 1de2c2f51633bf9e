// Serialized messages of one fixed layout (crane_twin.bag.encode.MessageTemplate), N at a time.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace crane {

// One column block of the varying values: rows of `width` float64, row stride and column stride in
// elements (any numpy view, no copy).
struct ValueColumns {
  const double* data;
  std::ptrdiff_t width, row_stride, col_stride;
};

// Write message `row` into dst (size bytes): the template, the stamp's (sec, nanosec) as two
// little-endian 32-bit words at each offset of stamp_at, and the row's values run after run (run k:
// runs[2k] = byte offset, runs[2k + 1] = count of float64), taken from the column blocks in order.
//
// Bytes are copied as stored (little-endian hosts only, as CDR's little-endian encapsulation that the
// templates carry); the caller has checked every offset against size. sec fits int32 for stamps
// below 2^31 s, the same bits as uint32.
inline void fill_message(unsigned char* dst, const unsigned char* tmpl, std::size_t size, const std::int64_t* stamp_at,
                         std::size_t nstamp, const std::int64_t* runs, std::size_t nrun, std::int64_t stamp_ns,
                         const ValueColumns* blocks, std::size_t nblock, std::ptrdiff_t row) {
  std::memcpy(dst, tmpl, size);
  const std::int64_t sec = stamp_ns / 1000000000;
  const std::uint32_t words[2] = {std::uint32_t(sec), std::uint32_t(stamp_ns - sec * 1000000000)};
  for (std::size_t s = 0; s < nstamp; ++s) std::memcpy(dst + stamp_at[s], words, 8);
  std::size_t b = 0;
  std::ptrdiff_t col = 0;
  for (std::size_t r = 0; r < nrun; ++r) {
    unsigned char* at = dst + runs[2 * r];
    for (std::int64_t k = 0; k < runs[2 * r + 1]; ++k) {
      while (col == blocks[b].width) {  // the next block's columns (widths checked to sum up)
        ++b;
        col = 0;
      }
      const ValueColumns& v = blocks[b];
      const double x = v.data[row * v.row_stride + col * v.col_stride];
      std::memcpy(at + 8 * k, &x, 8);
      ++col;
    }
  }
}

}  // namespace crane
