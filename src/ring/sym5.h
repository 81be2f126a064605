// Upper triangle of a symmetric 5x5 matrix with unrolled rank-1 updates, for the normal
// equations of the geometric ellipse fit (ellipse_fit.cpp).
#pragma once

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <Eigen/Core>
#pragma GCC diagnostic pop

namespace sf {
namespace ring {

// Upper triangle of a symmetric 5x5 matrix, row by row, with an unrolled rank-1 update: the
// per-point normal-equation updates were a third of the fit's instructions as Eigen loops.
struct Sym5 {
  double v[15] = {};
  void addOuter(const double *a, double f) {
    const double f0 = f * a[0], f1 = f * a[1], f2 = f * a[2], f3 = f * a[3], f4 = f * a[4];
    v[0] += f0 * a[0];
    v[1] += f0 * a[1];
    v[2] += f0 * a[2];
    v[3] += f0 * a[3];
    v[4] += f0 * a[4];
    v[5] += f1 * a[1];
    v[6] += f1 * a[2];
    v[7] += f1 * a[3];
    v[8] += f1 * a[4];
    v[9] += f2 * a[2];
    v[10] += f2 * a[3];
    v[11] += f2 * a[4];
    v[12] += f3 * a[3];
    v[13] += f3 * a[4];
    v[14] += f4 * a[4];
  }
  // addOuter(ax, f) then addOuter(ay, f) for ax = (1, 0, ...), ay = (0, 1, ...), without the
  // products by the constant 0 and 1 entries (which add exact zeros and copies).
  void addUnitPair(const double *ax, const double *ay, double f) {
    const double f2 = f * ax[2], f3 = f * ax[3], f4 = f * ax[4];
    const double g2 = f * ay[2], g3 = f * ay[3], g4 = f * ay[4];
    v[0] += f;
    v[2] += f2;
    v[3] += f3;
    v[4] += f4;
    v[5] += f;
    v[6] += g2;
    v[7] += g3;
    v[8] += g4;
    v[9] += f2 * ax[2];
    v[9] += g2 * ay[2];
    v[10] += f2 * ax[3];
    v[10] += g2 * ay[3];
    v[11] += f2 * ax[4];
    v[11] += g2 * ay[4];
    v[12] += f3 * ax[3];
    v[12] += g3 * ay[3];
    v[13] += f3 * ax[4];
    v[13] += g3 * ay[4];
    v[14] += f4 * ax[4];
    v[14] += g4 * ay[4];
  }
  void add(const Sym5 &o) {
    for (int k = 0; k < 15; ++k)
      v[k] += o.v[k];
  }
  Eigen::Matrix<double, 5, 5> full() const {
    Eigen::Matrix<double, 5, 5> m;
    int k = 0;
    for (int r = 0; r < 5; ++r)
      for (int c = r; c < 5; ++c, ++k)
        m(r, c) = m(c, r) = v[k];
    return m;
  }
};

} // namespace ring
} // namespace sf
