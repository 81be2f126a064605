#include "ring/ellipse.h"

#include <algorithm>
#include <cmath>

#include <immintrin.h>

#include "common/cpu_features.h"

namespace sf {
namespace ring {

bool Ellipse::valid() const {
  return std::isfinite(cx) && std::isfinite(cy) && std::isfinite(a) && std::isfinite(b) &&
         std::isfinite(theta) && a > 0 && b > 0;
}

cv::Point2d Ellipse::point(double phi) const {
  const double c = std::cos(theta), s = std::sin(theta);
  const double x = a * std::cos(phi), y = b * std::sin(phi);
  return {cx + c * x - s * y, cy + s * x + c * y};
}

cv::Point2d Ellipse::normal(double phi) const {
  const double c = std::cos(theta), s = std::sin(theta);
  const double nx = b * std::cos(phi), ny = a * std::sin(phi);
  const double l = std::hypot(nx, ny);
  return {(c * nx - s * ny) / l, (s * nx + c * ny) / l};
}

double Ellipse::phaseOf(const cv::Point2d &p) const {
  const double c = std::cos(theta), s = std::sin(theta);
  const double dx = p.x - cx, dy = p.y - cy;
  const double u = c * dx + s * dy, v = -s * dx + c * dy;
  return std::atan2(v / b, u / a);
}

Conic Ellipse::conic() const {
  const double c = std::cos(theta), s = std::sin(theta);
  const double ia2 = 1.0 / (a * a), ib2 = 1.0 / (b * b);
  const double A = c * c * ia2 + s * s * ib2;
  const double B = 2 * c * s * (ia2 - ib2);
  const double C = s * s * ia2 + c * c * ib2;
  const double D = -2 * A * cx - B * cy;
  const double E = -B * cx - 2 * C * cy;
  const double F = A * cx * cx + B * cx * cy + C * cy * cy - 1.0;
  return {A, B, C, D, E, F};
}

Ellipse Ellipse::normalised() const {
  Ellipse e = *this;
  if (e.b > e.a) {
    std::swap(e.a, e.b);
    e.theta += CV_PI / 2;
  }
  e.theta = std::remainder(e.theta, CV_PI);
  if (e.theta <= -CV_PI / 2)
    e.theta += CV_PI;
  return e;
}

bool conicToEllipse(const Conic &q, Ellipse &e) {
  double A = q[0], B = q[1], C = q[2], D = q[3], E = q[4], F = q[5];
  const double disc = B * B - 4 * A * C;
  if (!(disc < 0))
    return false;
  // Centre: gradient zero.
  const double cx = (2 * C * D - B * E) / disc;
  const double cy = (2 * A * E - B * D) / disc;
  // Value at the centre; the ellipse is (p-c)^T M (p-c) = -F0.
  const double F0 = A * cx * cx + B * cx * cy + C * cy * cy + D * cx + E * cy + F;
  if (!std::isfinite(F0) || F0 == 0)
    return false;
  if (F0 > 0) {
    A = -A;
    B = -B;
    C = -C;
  }
  const double k = std::abs(F0);
  // M = [[A, B/2], [B/2, C]] / k must be positive definite.
  const double m00 = A / k, m01 = B / (2 * k), m11 = C / k;
  const double tr = m00 + m11, det = m00 * m11 - m01 * m01;
  if (!(tr > 0 && det > 0))
    return false;
  const double d = std::sqrt(std::max(0.0, tr * tr / 4 - det));
  const double l1 = tr / 2 - d, l2 = tr / 2 + d; // l1 <= l2: major axis belongs to l1
  if (!(l1 > 0))
    return false;
  e.cx = cx;
  e.cy = cy;
  e.a = 1.0 / std::sqrt(l1);
  e.b = 1.0 / std::sqrt(l2);
  // Eigenvector of l1.
  double vx, vy;
  if (std::abs(m01) > 1e-300) {
    vx = l1 - m11;
    vy = m01;
  } else if (m00 <= m11) {
    vx = 1;
    vy = 0;
  } else {
    vx = 0;
    vy = 1;
  }
  e.theta = std::atan2(vy, vx);
  e = e.normalised();
  return e.valid();
}

double EllipseDistance::operator()(const cv::Point2d &p, double *cos_phi, double *sin_phi) const {
  // Eberly's robust method: in the ellipse frame (first quadrant, a >= b) the foot point solves
  // (a u / (s + a^2))^2 + (b v / (s + b^2))^2 = 1 (scaled here), found by bisection, which is
  // safe for points inside the ellipse where Newton on the angle converges to wrong roots.
  const double dx = p.x - e_.cx, dy = p.y - e_.cy;
  double u = c_ * dx + s_ * dy, v = -s_ * dx + c_ * dy;
  double a = e_.a, b = e_.b;
  const bool swapped = b > a;
  if (swapped) {
    std::swap(a, b);
    std::swap(u, v);
  }
  const double y0 = std::abs(u);
  // A point within rounding of the major axis is taken as on it: there the root lies within
  // ~1e-16 of s = -1 and x1 = y1 / (s + 1) was garbage (feet off the ellipse, distances wrong by
  // pixels for points inside the ellipse on its axis, test_ellipse_fit).
  const double y1 = std::abs(v) < 1e-10 * b ? 0.0 : std::abs(v);
  double x0, x1;
  if (y1 > 0) {
    if (y0 > 0) {
      const double z0 = y0 / a, z1 = y1 / b, g = z0 * z0 + z1 * z1 - 1;
      if (g != 0) {
        const double r0 = (a / b) * (a / b), n0 = r0 * z0;
        double s0 = z1 - 1, s1 = g < 0 ? 0 : std::hypot(n0, z1) - 1;
        // Newton inside the bracket: G is convex and decreasing on (-1, inf), so Newton from
        // a point left of the root (G >= 0) climbs monotonically onto it, quadratically near
        // it; from the right its first step lands left of it. It starts at s = 0 (the root of
        // a point on the ellipse, so ~3 steps for the near points that every fit evaluates,
        // where the left end of the bracket took ~6-9), or at the nearer end of the bracket
        // when 0 is outside it. A step that leaves the bracket (rounding) falls back to
        // bisection.
        double sm = std::clamp(0.0, s0, s1);
        for (int it = 0; it < 100; ++it) {
          const double q0 = n0 / (sm + r0), q1 = z1 / (sm + 1);
          const double gg = q0 * q0 + q1 * q1 - 1;
          if (gg > 0)
            s0 = sm;
          else if (gg < 0)
            s1 = sm;
          else
            break;
          const double dg = -2 * (q0 * q0 / (sm + r0) + q1 * q1 / (sm + 1));
          double sn = dg < 0 ? sm - gg / dg : 0.5 * (s0 + s1);
          if (!(sn > s0 && sn < s1))
            sn = 0.5 * (s0 + s1);
          if (std::abs(sn - sm) <= 1e-15 * (1 + std::abs(sm)) || sn == s0 || sn == s1)
            break;
          sm = sn;
        }
        x0 = r0 * y0 / (sm + r0);
        x1 = y1 / (sm + 1);
      } else {
        x0 = y0;
        x1 = y1;
      }
    } else {
      x0 = 0;
      x1 = b;
    }
  } else {
    const double numer = a * y0, denom = a * a - b * b;
    if (numer < denom) {
      const double xd = numer / denom;
      x0 = a * xd;
      x1 = b * std::sqrt(std::max(0.0, 1 - xd * xd));
    } else {
      x0 = a;
      x1 = 0;
    }
  }
  const double ex = x0 - y0, ey = x1 - y1;
  const double dist = std::sqrt(ex * ex + ey * ey);
  const bool outside = (y0 * y0) / (a * a) + (y1 * y1) / (b * b) > 1.0;
  if (cos_phi && sin_phi) {
    // The foot's phase as a unit vector (cos, sin) = (fu / a, fv / b), normalised.
    double fu = u < 0 ? -x0 : x0, fv = v < 0 ? -x1 : x1;
    if (swapped)
      std::swap(fu, fv);
    const double cu = fu / e_.a, sv = fv / e_.b, l = std::sqrt(cu * cu + sv * sv);
    *cos_phi = l > 0 ? cu / l : 1;
    *sin_phi = l > 0 ? sv / l : 0;
  }
  return outside ? dist : -dist;
}

namespace {

// EllipseDistance::operator() on 4 points (see there) in AVX2 without FMA: the same operations in
// the same order, so bit-identical. Returns false (nothing written) when a point needs one of
// the special cases (on an axis of the ellipse frame, or exactly on the ellipse).
__attribute__((target("avx2"))) bool distance4Avx2(const cv::Point2d *p, double cx, double cy,
                                                   double c, double s, double ea, double eb,
                                                   double *d, double *cos_phi, double *sin_phi) {
  double a = ea, b = eb;
  const bool swapped = b > a;
  if (swapped)
    std::swap(a, b);
  const __m256d p01 = _mm256_loadu_pd(&p[0].x), p23 = _mm256_loadu_pd(&p[2].x);
  const __m256d px = _mm256_permute4x64_pd(_mm256_unpacklo_pd(p01, p23), 0xD8);
  const __m256d py = _mm256_permute4x64_pd(_mm256_unpackhi_pd(p01, p23), 0xD8);
  const __m256d dx = _mm256_sub_pd(px, _mm256_set1_pd(cx)),
                dy = _mm256_sub_pd(py, _mm256_set1_pd(cy));
  const __m256d C = _mm256_set1_pd(c), S = _mm256_set1_pd(s), NS = _mm256_set1_pd(-s);
  __m256d u = _mm256_add_pd(_mm256_mul_pd(C, dx), _mm256_mul_pd(S, dy));
  __m256d v = _mm256_add_pd(_mm256_mul_pd(NS, dx), _mm256_mul_pd(C, dy));
  if (swapped)
    std::swap(u, v);
  const __m256d absMask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffffLL));
  const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0), A = _mm256_set1_pd(a),
                B = _mm256_set1_pd(b);
  const __m256d y0 = _mm256_and_pd(u, absMask);
  const __m256d av = _mm256_and_pd(v, absMask);
  const __m256d y1 =
      _mm256_andnot_pd(_mm256_cmp_pd(av, _mm256_mul_pd(_mm256_set1_pd(1e-10), B), _CMP_LT_OQ), av);
  const __m256d z0 = _mm256_div_pd(y0, A), z1 = _mm256_div_pd(y1, B);
  const __m256d g = _mm256_sub_pd(_mm256_add_pd(_mm256_mul_pd(z0, z0), _mm256_mul_pd(z1, z1)), one);
  const __m256d regular = _mm256_and_pd(
      _mm256_and_pd(_mm256_cmp_pd(y1, zero, _CMP_GT_OQ), _mm256_cmp_pd(y0, zero, _CMP_GT_OQ)),
      _mm256_cmp_pd(g, zero, _CMP_NEQ_UQ));
  if (_mm256_movemask_pd(regular) != 0xF)
    return false;
  const double ab = a / b, r0s = ab * ab;
  const __m256d r0 = _mm256_set1_pd(r0s), n0 = _mm256_mul_pd(r0, z0);
  __m256d s0 = _mm256_sub_pd(z1, one);
  alignas(32) double hn[4], hz[4], hh[4];
  _mm256_store_pd(hn, n0);
  _mm256_store_pd(hz, z1);
  for (int j = 0; j < 4; ++j)
    hh[j] = std::hypot(hn[j], hz[j]) - 1;
  __m256d s1 = _mm256_blendv_pd(_mm256_load_pd(hh), zero, _mm256_cmp_pd(g, zero, _CMP_LT_OQ));
  // std::clamp(0, s0, s1): 0 < s0 ? s0 : s1 < 0 ? s1 : 0.
  __m256d sm = _mm256_blendv_pd(_mm256_blendv_pd(zero, s1, _mm256_cmp_pd(s1, zero, _CMP_LT_OQ)), s0,
                                _mm256_cmp_pd(zero, s0, _CMP_LT_OQ));
  const __m256d half = _mm256_set1_pd(0.5), m2 = _mm256_set1_pd(-2.0), eps = _mm256_set1_pd(1e-15);
  __m256d active = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
  for (int it = 0; it < 100 && _mm256_movemask_pd(active); ++it) {
    const __m256d d0 = _mm256_add_pd(sm, r0), d1 = _mm256_add_pd(sm, one);
    const __m256d q0 = _mm256_div_pd(n0, d0), q1 = _mm256_div_pd(z1, d1);
    const __m256d q00 = _mm256_mul_pd(q0, q0), q11 = _mm256_mul_pd(q1, q1);
    const __m256d gg = _mm256_sub_pd(_mm256_add_pd(q00, q11), one);
    const __m256d gt = _mm256_and_pd(active, _mm256_cmp_pd(gg, zero, _CMP_GT_OQ));
    const __m256d lt = _mm256_and_pd(active, _mm256_cmp_pd(gg, zero, _CMP_LT_OQ));
    s0 = _mm256_blendv_pd(s0, sm, gt);
    s1 = _mm256_blendv_pd(s1, sm, lt);
    active = _mm256_or_pd(gt, lt); // gg == 0 (or NaN): at the root
    const __m256d dg =
        _mm256_mul_pd(m2, _mm256_add_pd(_mm256_div_pd(q00, d0), _mm256_div_pd(q11, d1)));
    const __m256d mid = _mm256_mul_pd(half, _mm256_add_pd(s0, s1));
    __m256d sn = _mm256_blendv_pd(mid, _mm256_sub_pd(sm, _mm256_div_pd(gg, dg)),
                                  _mm256_cmp_pd(dg, zero, _CMP_LT_OQ));
    sn = _mm256_blendv_pd(
        mid, sn,
        _mm256_and_pd(_mm256_cmp_pd(sn, s0, _CMP_GT_OQ), _mm256_cmp_pd(sn, s1, _CMP_LT_OQ)));
    const __m256d stop = _mm256_or_pd(
        _mm256_cmp_pd(_mm256_and_pd(_mm256_sub_pd(sn, sm), absMask),
                      _mm256_mul_pd(eps, _mm256_add_pd(one, _mm256_and_pd(sm, absMask))),
                      _CMP_LE_OQ),
        _mm256_or_pd(_mm256_cmp_pd(sn, s0, _CMP_EQ_OQ), _mm256_cmp_pd(sn, s1, _CMP_EQ_OQ)));
    active = _mm256_andnot_pd(stop, active);
    sm = _mm256_blendv_pd(sm, sn, active);
  }
  const __m256d x0 = _mm256_div_pd(_mm256_mul_pd(r0, y0), _mm256_add_pd(sm, r0));
  const __m256d x1 = _mm256_div_pd(y1, _mm256_add_pd(sm, one));
  const __m256d ex = _mm256_sub_pd(x0, y0), ey = _mm256_sub_pd(x1, y1);
  const __m256d dist = _mm256_sqrt_pd(_mm256_add_pd(_mm256_mul_pd(ex, ex), _mm256_mul_pd(ey, ey)));
  const __m256d outside =
      _mm256_cmp_pd(_mm256_add_pd(_mm256_div_pd(_mm256_mul_pd(y0, y0), _mm256_set1_pd(a * a)),
                                  _mm256_div_pd(_mm256_mul_pd(y1, y1), _mm256_set1_pd(b * b))),
                    one, _CMP_GT_OQ);
  const __m256d sign = _mm256_set1_pd(-0.0);
  _mm256_storeu_pd(d, _mm256_blendv_pd(_mm256_xor_pd(dist, sign), dist, outside));
  if (cos_phi && sin_phi) {
    __m256d fu = _mm256_blendv_pd(x0, _mm256_xor_pd(x0, sign), _mm256_cmp_pd(u, zero, _CMP_LT_OQ));
    __m256d fv = _mm256_blendv_pd(x1, _mm256_xor_pd(x1, sign), _mm256_cmp_pd(v, zero, _CMP_LT_OQ));
    if (swapped)
      std::swap(fu, fv);
    const __m256d cu = _mm256_div_pd(fu, _mm256_set1_pd(ea)),
                  sv = _mm256_div_pd(fv, _mm256_set1_pd(eb));
    const __m256d l = _mm256_sqrt_pd(_mm256_add_pd(_mm256_mul_pd(cu, cu), _mm256_mul_pd(sv, sv)));
    const __m256d pos = _mm256_cmp_pd(l, zero, _CMP_GT_OQ);
    _mm256_storeu_pd(cos_phi, _mm256_blendv_pd(one, _mm256_div_pd(cu, l), pos));
    _mm256_storeu_pd(sin_phi, _mm256_blendv_pd(zero, _mm256_div_pd(sv, l), pos));
  }
  return true;
}

} // namespace

void EllipseDistance::many(const cv::Point2d *p, int n, double *d, double *cos_phi, double *sin_phi,
                           bool simd) const {
  const bool phase = cos_phi && sin_phi;
  int i = 0;
  if (simd && cpuHasAvx2())
    for (; i + 4 <= n; i += 4)
      if (!distance4Avx2(p + i, e_.cx, e_.cy, c_, s_, e_.a, e_.b, d + i,
                         phase ? cos_phi + i : nullptr, phase ? sin_phi + i : nullptr))
        for (int j = i; j < i + 4; ++j)
          d[j] = (*this)(p[j], phase ? cos_phi + j : nullptr, phase ? sin_phi + j : nullptr);
  for (; i < n; ++i)
    d[i] = (*this)(p[i], phase ? cos_phi + i : nullptr, phase ? sin_phi + i : nullptr);
}

double orthogonalDistance(const Ellipse &e, const cv::Point2d &p, double *phase) {
  double cp, sp;
  const double d = EllipseDistance(e)(p, phase ? &cp : nullptr, phase ? &sp : nullptr);
  if (phase)
    *phase = std::atan2(sp, cp);
  return d;
}

} // namespace ring
} // namespace sf
