// Dense Cholesky factorisation and solves of the (small) mass-matrix blocks.
#pragma once

#include <cmath>

namespace crane {

// Lower Cholesky factor L of the leading n x n block of A and the reciprocals of its diagonal dinv
// (multiplications are cheaper than divisions in the solves); false if A is not positive definite.
template <int N>
inline bool cholesky(const double A[N][N], double L[N][N], double dinv[N]) {
  for (int j = 0; j < N; ++j) {
    double d = A[j][j];
    for (int k = 0; k < j; ++k) d -= L[j][k] * L[j][k];
    if (!(d > 0.0)) return false;
    d = std::sqrt(d);
    const double inv = 1.0 / d;
    L[j][j] = d;
    dinv[j] = inv;
    for (int i = j + 1; i < N; ++i) {
      double s = A[i][j];
      for (int k = 0; k < j; ++k) s -= L[i][k] * L[j][k];
      L[i][j] = s * inv;
    }
  }
  return true;
}

// L y = b for the first n rows.
template <int N>
inline void forward_substitute(const double L[N][N], const double dinv[N], const double* b, double* y, int n) {
  for (int i = 0; i < n; ++i) {
    double s = b[i];
    for (int k = 0; k < i; ++k) s -= L[i][k] * y[k];
    y[i] = s * dinv[i];
  }
}

// L^T x = y in place (x holds y on entry).
template <int N>
inline void back_substitute(const double L[N][N], const double dinv[N], double* x) {
  for (int i = N - 1; i >= 0; --i) {
    double s = x[i];
    for (int k = i + 1; k < N; ++k) s -= L[k][i] * x[k];
    x[i] = s * dinv[i];
  }
}

// Solve L L^T x = b.
template <int N>
inline void cho_solve(const double L[N][N], const double dinv[N], const double* b, double* x) {
  forward_substitute<N>(L, dinv, b, x, N);
  back_substitute<N>(L, dinv, x);
}

// Forward substitution L y = b of the first m rows, and part[i] = sum_{k<m} L[i][k] y[k] for m <= i < N.
// For repeated solves whose right-hand side changes only in rows >= m (cho_solve_tail): the head of y and
// these partial sums stay the same.
template <int N>
inline void forward_head(const double L[N][N], const double dinv[N], const double* b, double* y, double* part, int m) {
  forward_substitute<N>(L, dinv, b, y, m);
  for (int i = m; i < N; ++i) {
    double s = 0.0;
    for (int k = 0; k < m; ++k) s += L[i][k] * y[k];
    part[i] = s;
  }
}

// cho_solve when rows < m of b are those given to forward_head (yhead, part).
template <int N>
inline void cho_solve_tail(const double L[N][N], const double dinv[N], const double* b, const double* yhead,
                           const double* part, double* x, int m) {
  for (int i = 0; i < m; ++i) x[i] = yhead[i];
  for (int i = m; i < N; ++i) {
    double s = b[i] - part[i];
    for (int k = m; k < i; ++k) s -= L[i][k] * x[k];
    x[i] = s * dinv[i];
  }
  back_substitute<N>(L, dinv, x);
}

}  // namespace crane
