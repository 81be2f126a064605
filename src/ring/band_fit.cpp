#include "ring/band_fit.h"

#include "common/cpu_features.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <Eigen/Dense>
#include <immintrin.h>

#include "ring/circle_pose.h"

namespace sf {
namespace ring {

void bandEdgeCircle(const BandModel &m, double w, int side, cv::Vec3d &c, cv::Vec3d &n) {
  // Constant curvature kappa = 2 theta / w through each half of the band, bending towards d: at
  // arc length t = side w/2 the tangent has turned by side theta and the point has left the
  // straight line by (1 - cos theta) / kappa towards d. The halves' bend vectors are
  // half_bend -/+ bend_asym.
  const cv::Vec3d hb = m.half_bend + static_cast<double>(side) * m.bend_asym;
  const double th = cv::norm(hb);
  const double hw = 0.5 * w;
  double sinc, cosc; // sin(th)/th, (1-cos th)/th
  if (th < 1e-6) {
    sinc = 1.0 - th * th / 6;
    cosc = 0.5 * th;
  } else {
    sinc = std::sin(th) / th;
    cosc = (1.0 - std::cos(th)) / th;
  }
  const cv::Vec3d d = th < 1e-12 ? cv::Vec3d(0, 0, 0) : hb * (1.0 / th);
  n = std::cos(th) * m.normal + (side * std::sin(th)) * d;
  c = m.center + (side * hw * sinc) * m.normal + (hw * cosc) * d;
}

double edgeOutlineDistancePx(const CameraModel &cam, const cv::Vec3d &c, const cv::Vec3d &n,
                             double R, const cv::Point2d &p) {
  const cv::Vec3d ray((p.x - cam.cx - 0.5) / cam.fx, (p.y - cam.cy - 0.5) / cam.fy, 1.0);
  const double den = ray.dot(n);
  if (std::abs(den) < 1e-9)
    return 1e9;
  const cv::Vec3d X = (c.dot(n) / den) * ray;
  cv::Vec3d r = X - c;
  r -= r.dot(n) * n;
  const double nr = cv::norm(r), nx = cv::norm(X);
  if (nr < 1e-12 || !(X[2] > 0))
    return 1e9;
  const double mu = std::max(0.0, -r.dot(X) / (nr * nx));
  return R * (1 - std::sqrt(std::max(0.0, 1 - mu * mu))) * cam.fx / X[2];
}

namespace {

struct EdgeGeom {
  cv::Vec3d c, a, b, n; // centre, radius-scaled in-plane basis (a = R u, b = R v), normal
};

// Orthonormal in-plane basis from a fixed reference vector, so that a point's phase keeps its
// meaning while the normal moves.
EdgeGeom edgeGeom(const BandModel &m, double w, int side, double R, const cv::Vec3d &ref) {
  EdgeGeom g;
  cv::Vec3d n;
  bandEdgeCircle(m, w, side, g.c, n);
  cv::Vec3d u = ref - ref.dot(n) * n;
  u = cv::normalize(u);
  const cv::Vec3d v = n.cross(u);
  g.a = R * u;
  g.b = R * v;
  g.n = n;
  return g;
}

struct Cam {
  double fx, fy, ox, oy;
};

// Image point and its derivative wrt the phase. Returns false behind the camera.
// The phase is kept as its unit vector (cs, sn): no trigonometry in the inner loops.
inline bool imagePoint(const Cam &k, const EdgeGeom &g, double cs, double sn, double &x, double &y,
                       double *dx = nullptr, double *dy = nullptr) {
  const double X0 = g.c[0] + cs * g.a[0] + sn * g.b[0];
  const double X1 = g.c[1] + cs * g.a[1] + sn * g.b[1];
  const double X2 = g.c[2] + cs * g.a[2] + sn * g.b[2];
  if (!(X2 > 1e-6))
    return false;
  const double iz = 1.0 / X2;
  x = k.fx * X0 * iz + k.ox;
  y = k.fy * X1 * iz + k.oy;
  if (dx) {
    const double D0 = -sn * g.a[0] + cs * g.b[0], D1 = -sn * g.a[1] + cs * g.b[1],
                 D2 = -sn * g.a[2] + cs * g.b[2];
    *dx = k.fx * (D0 - X0 * iz * D2) * iz;
    *dy = k.fy * (D1 - X1 * iz * D2) * iz;
  }
  return true;
}

// Phase of the circle point seen through pixel (px, py): the pixel ray meets the circle's plane
// there. Unlike the nearest image point it cannot land on the other half of a thin ellipse.
// Returns false for a ray (nearly) in the plane.
inline bool planePhase(const Cam &k, const EdgeGeom &g, double px, double py, double &cs,
                       double &sn) {
  const cv::Vec3d ray((px - k.ox) / k.fx, (py - k.oy) / k.fy, 1.0);
  const double den = ray.dot(g.n);
  if (!(std::abs(den) > 1e-3 * cv::norm(ray)))
    return false;
  const cv::Vec3d X = (g.c.dot(g.n) / den) * ray - g.c;
  const double u = X.dot(g.a), v = X.dot(g.b), l = std::sqrt(u * u + v * v);
  if (!(l > 1e-12))
    return false;
  cs = u / l;
  sn = v / l;
  return true;
}

// Gauss-Newton steps of the foot-point search from the current foot (x, y) with tangent
// (dx, dy) and squared distance d2 of (px, py) (footResidual after its first image point).
// Returns the signed distance (cross product with the tangent).
inline double footSteps(const Cam &k, const EdgeGeom &g, double px, double py, double &cs,
                        double &sn, double x, double y, double dx, double dy, double d2, int steps,
                        double tol2) {
  for (int s = 0; s < steps; ++s) {
    const double t2 = dx * dx + dy * dy;
    if (!(t2 > 1e-18))
      return 1e9;
    // Gauss-Newton in the phase, halved while it does not get closer (near the tips of a thin
    // ellipse the full step overshoots). The rotation by ~dpsi is renormalised, so the point
    // stays exactly on the circle.
    double dpsi = std::max(-0.3, std::min(0.3, ((px - x) * dx + (py - y) * dy) / t2));
    // Stop when the step would move the foot by < sqrt(tol2) px (BandFitParams::foot_tol_px).
    if (dpsi * dpsi * t2 < tol2)
      break;
    bool moved = false;
    for (int h = 0; h < 5 && !moved; ++h, dpsi *= 0.5) {
      double c2 = cs - sn * dpsi, s2 = sn + cs * dpsi;
      const double l = 1.0 / std::sqrt(c2 * c2 + s2 * s2);
      c2 *= l;
      s2 *= l;
      double x2, y2, dx2, dy2;
      if (!imagePoint(k, g, c2, s2, x2, y2, &dx2, &dy2))
        continue;
      const double e2 = (px - x2) * (px - x2) + (py - y2) * (py - y2);
      if (e2 <= d2) {
        cs = c2, sn = s2;
        x = x2, y = y2, dx = dx2, dy = dy2, d2 = e2;
        moved = true;
      }
    }
    if (!moved)
      break;
  }
  // Signed by the side of the curve; the magnitude is the distance to the (foot) point, an upper
  // bound of the orthogonal distance when the phase has not fully converged.
  const double cr = (px - x) * dy - (py - y) * dx;
  return cr >= 0 ? std::sqrt(d2) : -std::sqrt(d2);
}

// Foot point of (px, py) on the projected circle, starting from psi (Gauss-Newton in the phase).
// Returns the signed distance (cross product with the tangent).
inline double footResidual(const Cam &k, const EdgeGeom &g, double px, double py, double &cs,
                           double &sn, int steps, double tol2) {
  double x = 0, y = 0, dx = 0, dy = 0;
  if (!imagePoint(k, g, cs, sn, x, y, &dx, &dy))
    return 1e9;
  const double d2 = (px - x) * (px - x) + (py - y) * (py - y);
  return footSteps(k, g, px, py, cs, sn, x, y, dx, dy, d2, steps, tol2);
}

// imagePoint's arithmetic on 4 phases (c, s) of one edge circle (its constants broadcast in G:
// centre, a, b by component, then fx, fy, ox, oy). Returns the lanes in front of the camera.
struct FootConstsAvx2 {
  __m256d c0, c1, c2, a0, a1, a2, b0, b1, b2, fx, fy, ox, oy;
};
__attribute__((target("avx2"), always_inline)) inline __m256d
projectAvx2(const FootConstsAvx2 &G, __m256d c, __m256d s, __m256d &x, __m256d &y, __m256d &dx,
            __m256d &dy) {
  const __m256d X0 =
      _mm256_add_pd(_mm256_add_pd(G.c0, _mm256_mul_pd(c, G.a0)), _mm256_mul_pd(s, G.b0));
  const __m256d X1 =
      _mm256_add_pd(_mm256_add_pd(G.c1, _mm256_mul_pd(c, G.a1)), _mm256_mul_pd(s, G.b1));
  const __m256d X2 =
      _mm256_add_pd(_mm256_add_pd(G.c2, _mm256_mul_pd(c, G.a2)), _mm256_mul_pd(s, G.b2));
  const __m256d front = _mm256_cmp_pd(X2, _mm256_set1_pd(1e-6), _CMP_GT_OQ);
  const __m256d iz = _mm256_div_pd(_mm256_set1_pd(1.0), X2);
  x = _mm256_add_pd(_mm256_mul_pd(_mm256_mul_pd(G.fx, X0), iz), G.ox);
  y = _mm256_add_pd(_mm256_mul_pd(_mm256_mul_pd(G.fy, X1), iz), G.oy);
  const __m256d ns = _mm256_xor_pd(s, _mm256_set1_pd(-0.0));
  const __m256d D0 = _mm256_add_pd(_mm256_mul_pd(ns, G.a0), _mm256_mul_pd(c, G.b0));
  const __m256d D1 = _mm256_add_pd(_mm256_mul_pd(ns, G.a1), _mm256_mul_pd(c, G.b1));
  const __m256d D2 = _mm256_add_pd(_mm256_mul_pd(ns, G.a2), _mm256_mul_pd(c, G.b2));
  dx = _mm256_mul_pd(
      _mm256_mul_pd(G.fx, _mm256_sub_pd(D0, _mm256_mul_pd(_mm256_mul_pd(X0, iz), D2))), iz);
  dy = _mm256_mul_pd(
      _mm256_mul_pd(G.fy, _mm256_sub_pd(D1, _mm256_mul_pd(_mm256_mul_pd(X1, iz), D2))), iz);
  return front;
}

// footResidual for the points q[0..n) of one edge, 4 at a time in AVX2 (no FMA: every operation
// is the scalar code's, in its order, so the results are bit-identical; test_band_fit). A lane
// whose full Gauss-Newton step does not get closer (the halving case, near the tips of a thin
// ellipse) or that meets a degenerate tangent or a point behind the camera is handed to the
// scalar steps from where it stands; it then continues exactly as footResidual would.
template <class Point>
__attribute__((target("avx2"))) bool footResidualsAvx2(const Cam &k, const EdgeGeom &g, Point *q,
                                                       int n, double *r, int steps, double tol2) {
  bool ok = true;
  FootConstsAvx2 G;
  G.c0 = _mm256_set1_pd(g.c[0]);
  G.c1 = _mm256_set1_pd(g.c[1]);
  G.c2 = _mm256_set1_pd(g.c[2]);
  G.a0 = _mm256_set1_pd(g.a[0]);
  G.a1 = _mm256_set1_pd(g.a[1]);
  G.a2 = _mm256_set1_pd(g.a[2]);
  G.b0 = _mm256_set1_pd(g.b[0]);
  G.b1 = _mm256_set1_pd(g.b[1]);
  G.b2 = _mm256_set1_pd(g.b[2]);
  G.fx = _mm256_set1_pd(k.fx);
  G.fy = _mm256_set1_pd(k.fy);
  G.ox = _mm256_set1_pd(k.ox);
  G.oy = _mm256_set1_pd(k.oy);
  const __m256d one = _mm256_set1_pd(1.0), tmin = _mm256_set1_pd(1e-18), lim = _mm256_set1_pd(0.3),
                nlim = _mm256_set1_pd(-0.3), vtol = _mm256_set1_pd(tol2),
                sign = _mm256_set1_pd(-0.0);
  int i = 0;
  for (; i + 4 <= n; i += 4) {
    Point *p = q + i;
    const __m256d px = _mm256_set_pd(p[3].x, p[2].x, p[1].x, p[0].x);
    const __m256d py = _mm256_set_pd(p[3].y, p[2].y, p[1].y, p[0].y);
    __m256d cs = _mm256_set_pd(p[3].cs, p[2].cs, p[1].cs, p[0].cs);
    __m256d sn = _mm256_set_pd(p[3].sn, p[2].sn, p[1].sn, p[0].sn);
    __m256d x, y, dx, dy;
    if (_mm256_movemask_pd(projectAvx2(G, cs, sn, x, y, dx, dy)) != 0xF) {
      for (int j = 0; j < 4; ++j) { // a point behind the camera: the scalar search for all four
        r[i + j] = footResidual(k, g, p[j].x, p[j].y, p[j].cs, p[j].sn, steps, tol2);
        ok = ok && !(std::abs(r[i + j]) > 1e8);
      }
      continue;
    }
    __m256d ex = _mm256_sub_pd(px, x), ey = _mm256_sub_pd(py, y);
    __m256d d2 = _mm256_add_pd(_mm256_mul_pd(ex, ex), _mm256_mul_pd(ey, ey));
    int active = 0xF, hand = 0; // lanes still stepping; lanes handed to the scalar steps
    alignas(32) double hx[4], hy[4], hdx[4], hdy[4], hd2[4], hc[4], hs[4];
    for (int s = 0; s < steps && active; ++s) {
      const __m256d t2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
      int toHand = active & ~_mm256_movemask_pd(_mm256_cmp_pd(t2, tmin, _CMP_GT_OQ));
      const __m256d num = _mm256_add_pd(_mm256_mul_pd(ex, dx), _mm256_mul_pd(ey, dy));
      const __m256d dpsi = _mm256_max_pd(_mm256_min_pd(_mm256_div_pd(num, t2), lim), nlim);
      const int done = _mm256_movemask_pd(_mm256_cmp_pd(
                           _mm256_mul_pd(_mm256_mul_pd(dpsi, dpsi), t2), vtol, _CMP_LT_OQ)) &
                       active & ~toHand;
      active &= ~done;
      const int trying = active & ~toHand;
      if (trying) {
        __m256d c2 = _mm256_sub_pd(cs, _mm256_mul_pd(sn, dpsi));
        __m256d s2 = _mm256_add_pd(sn, _mm256_mul_pd(cs, dpsi));
        const __m256d l = _mm256_div_pd(
            one, _mm256_sqrt_pd(_mm256_add_pd(_mm256_mul_pd(c2, c2), _mm256_mul_pd(s2, s2))));
        c2 = _mm256_mul_pd(c2, l);
        s2 = _mm256_mul_pd(s2, l);
        __m256d x2, y2, dx2, dy2;
        const __m256d front = projectAvx2(G, c2, s2, x2, y2, dx2, dy2);
        const __m256d ex2 = _mm256_sub_pd(px, x2), ey2 = _mm256_sub_pd(py, y2);
        const __m256d e2 = _mm256_add_pd(_mm256_mul_pd(ex2, ex2), _mm256_mul_pd(ey2, ey2));
        const int acc =
            _mm256_movemask_pd(_mm256_and_pd(front, _mm256_cmp_pd(e2, d2, _CMP_LE_OQ))) & trying;
        toHand |= trying & ~acc;
        if (acc) {
          const __m256d m = _mm256_castsi256_pd(_mm256_set_epi64x(
              (acc & 8) ? -1 : 0, (acc & 4) ? -1 : 0, (acc & 2) ? -1 : 0, (acc & 1) ? -1 : 0));
          cs = _mm256_blendv_pd(cs, c2, m);
          sn = _mm256_blendv_pd(sn, s2, m);
          x = _mm256_blendv_pd(x, x2, m);
          y = _mm256_blendv_pd(y, y2, m);
          dx = _mm256_blendv_pd(dx, dx2, m);
          dy = _mm256_blendv_pd(dy, dy2, m);
          d2 = _mm256_blendv_pd(d2, e2, m);
          ex = _mm256_blendv_pd(ex, ex2, m);
          ey = _mm256_blendv_pd(ey, ey2, m);
        }
      }
      if (toHand) {
        // Their state at the start of this step (a rejected try changed nothing).
        _mm256_store_pd(hx, x);
        _mm256_store_pd(hy, y);
        _mm256_store_pd(hdx, dx);
        _mm256_store_pd(hdy, dy);
        _mm256_store_pd(hd2, d2);
        _mm256_store_pd(hc, cs);
        _mm256_store_pd(hs, sn);
        for (int j = 0; j < 4; ++j)
          if (toHand & (1 << j)) {
            double c = hc[j], sv = hs[j];
            r[i + j] = footSteps(k, g, p[j].x, p[j].y, c, sv, hx[j], hy[j], hdx[j], hdy[j], hd2[j],
                                 steps - s, tol2);
            p[j].cs = c;
            p[j].sn = sv;
          }
        hand |= toHand;
        active &= ~toHand;
      }
    }
    alignas(32) double rc[4], rs[4], rr[4];
    const __m256d cr = _mm256_sub_pd(_mm256_mul_pd(ex, dy), _mm256_mul_pd(ey, dx));
    const __m256d dist = _mm256_sqrt_pd(d2);
    const __m256d neg = _mm256_cmp_pd(cr, _mm256_setzero_pd(), _CMP_GE_OQ);
    _mm256_store_pd(rr, _mm256_blendv_pd(_mm256_xor_pd(dist, sign), dist, neg));
    _mm256_store_pd(rc, cs);
    _mm256_store_pd(rs, sn);
    for (int j = 0; j < 4; ++j) {
      if (!(hand & (1 << j))) {
        r[i + j] = rr[j];
        p[j].cs = rc[j];
        p[j].sn = rs[j];
      }
      ok = ok && !(std::abs(r[i + j]) > 1e8);
    }
  }
  for (; i < n; ++i) {
    r[i] = footResidual(k, g, q[i].x, q[i].y, q[i].cs, q[i].sn, steps, tol2);
    ok = ok && !(std::abs(r[i]) > 1e8);
  }
  return ok;
}

// Index of the sample nearest to (px, py) (the first of equals, as a scan in index order finds
// it), over samples grouped in runs of kGroup with a bounding circle each: a run whose circle is
// farther than the best distance so far cannot hold a nearer sample, so a point visits ~20 runs
// and 1-3 runs' samples instead of all 180 samples.
constexpr double kPredictMaxResidualPx = 0.5, kPredictMaxSlidePx = 1.0;
constexpr double kSameFootPx = 0.05;
constexpr int kSamples = 180, kGroup = 10, kGroups = kSamples / kGroup;
struct SampleRing {
  double x[kSamples], y[kSamples];
  bool ok[kSamples];
  double gx[kGroups], gy[kGroups], gr[kGroups]; // run centre and radius (gr < 0: no sample)
};

void buildSampleRing(SampleRing &s) {
  for (int g = 0; g < kGroups; ++g) {
    double cx = 0, cy = 0;
    int n = 0;
    for (int j = g * kGroup; j < (g + 1) * kGroup; ++j)
      if (s.ok[j]) {
        cx += s.x[j];
        cy += s.y[j];
        ++n;
      }
    if (n == 0) {
      s.gr[g] = -1;
      continue;
    }
    cx /= n;
    cy /= n;
    double r2 = 0;
    for (int j = g * kGroup; j < (g + 1) * kGroup; ++j)
      if (s.ok[j])
        r2 = std::max(r2, (s.x[j] - cx) * (s.x[j] - cx) + (s.y[j] - cy) * (s.y[j] - cy));
    s.gx[g] = cx;
    s.gy[g] = cy;
    s.gr[g] = std::sqrt(r2) * (1 + 1e-12) + 1e-12; // rounding margin: never too small
  }
}

// hint: a sample index to start from (the previous point's, points being ordered along the
// edge), or -1.
// Squared distances of (px, py) to the run centres, 4 at a time in AVX2 (no FMA: the scalar
// expression's operations in its order, bit-identical).
__attribute__((target("avx2"))) void runDistancesAvx2(const SampleRing &s, double px, double py,
                                                      double *dc2) {
  const __m256d X = _mm256_set1_pd(px), Y = _mm256_set1_pd(py);
  int g = 0;
  for (; g + 4 <= kGroups; g += 4) {
    const __m256d ex = _mm256_sub_pd(X, _mm256_loadu_pd(s.gx + g));
    const __m256d ey = _mm256_sub_pd(Y, _mm256_loadu_pd(s.gy + g));
    _mm256_storeu_pd(dc2 + g, _mm256_add_pd(_mm256_mul_pd(ex, ex), _mm256_mul_pd(ey, ey)));
  }
  for (; g < kGroups; ++g)
    dc2[g] = (px - s.gx[g]) * (px - s.gx[g]) + (py - s.gy[g]) * (py - s.gy[g]);
}

int nearestSample(const SampleRing &s, double px, double py, int hint, bool simd) {
  double best = 1e300;
  int bj = -1;
  if (hint >= 0 && s.ok[hint]) {
    best = (px - s.x[hint]) * (px - s.x[hint]) + (py - s.y[hint]) * (py - s.y[hint]);
    bj = hint;
  }
  double sb = std::sqrt(best);
  double runD2[kGroups];
  if (simd)
    runDistancesAvx2(s, px, py, runD2);
  for (int g = 0; g < kGroups; ++g) {
    if (s.gr[g] < 0)
      continue;
    const double dc2 =
        simd ? runD2[g] : (px - s.gx[g]) * (px - s.gx[g]) + (py - s.gy[g]) * (py - s.gy[g]);
    const double reach = s.gr[g] + sb;
    if (bj >= 0 && dc2 > reach * reach * (1 + 1e-9))
      continue; // every sample of the run is farther than the best
    for (int j = g * kGroup; j < (g + 1) * kGroup; ++j) {
      if (!s.ok[j])
        continue;
      const double d = (px - s.x[j]) * (px - s.x[j]) + (py - s.y[j]) * (py - s.y[j]);
      if (d < best || (d == best && j < bj)) {
        best = d;
        bj = j;
        sb = std::sqrt(best);
      }
    }
  }
  return bj;
}

// The predicted slide of the foot phases (see fit) for the points q[0..n) of one edge, 4 at a
// time in AVX2, bit-identical to the scalar loop (no FMA, its operations in its order). tang: 8
// per point; saved: 3 per point, the residual before the try at [2]. Returns the number of
// points done (a multiple of 4).
template <class Point>
__attribute__((target("avx2"))) int slidePhasesAvx2(Point *q, const double *tang,
                                                    const double *saved, int n, const double *d,
                                                    int nj, bool asym, int side) {
  const int n4 = n & ~3;
  const __m256d absMask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffffLL));
  const __m256d maxRes = _mm256_set1_pd(kPredictMaxResidualPx),
                maxSlide = _mm256_set1_pd(kPredictMaxSlidePx), one = _mm256_set1_pd(1.0),
                zero = _mm256_setzero_pd(), sd = _mm256_set1_pd(static_cast<double>(side));
  for (int i = 0; i < n4; i += 4) {
    const double *T = tang + 8 * static_cast<size_t>(i);
    // Columns of the 4 points' slide rows (4x4 transposes of both halves).
    __m256d col[8];
    for (int h = 0; h < 2; ++h) {
      const __m256d r0 = _mm256_loadu_pd(T + 4 * h), r1 = _mm256_loadu_pd(T + 8 + 4 * h),
                    r2 = _mm256_loadu_pd(T + 16 + 4 * h), r3 = _mm256_loadu_pd(T + 24 + 4 * h);
      const __m256d t0 = _mm256_unpacklo_pd(r0, r1), t1 = _mm256_unpackhi_pd(r0, r1),
                    t2 = _mm256_unpacklo_pd(r2, r3), t3 = _mm256_unpackhi_pd(r2, r3);
      col[4 * h + 0] = _mm256_permute2f128_pd(t0, t2, 0x20);
      col[4 * h + 1] = _mm256_permute2f128_pd(t1, t3, 0x20);
      col[4 * h + 2] = _mm256_permute2f128_pd(t0, t2, 0x31);
      col[4 * h + 3] = _mm256_permute2f128_pd(t1, t3, 0x31);
    }
    __m256d dpsi = zero;
    for (int j = 0; j < nj; ++j)
      dpsi = _mm256_sub_pd(dpsi, _mm256_mul_pd(col[j], _mm256_set1_pd(d[j])));
    if (asym)
      dpsi = _mm256_sub_pd(
          dpsi, _mm256_mul_pd(sd, _mm256_add_pd(_mm256_mul_pd(col[5], _mm256_set1_pd(d[7])),
                                                _mm256_mul_pd(col[6], _mm256_set1_pd(d[8])))));
    const __m256d res = _mm256_set_pd(saved[3 * (i + 3) + 2], saved[3 * (i + 2) + 2],
                                      saved[3 * (i + 1) + 2], saved[3 * i + 2]);
    const __m256d use = _mm256_and_pd(
        _mm256_and_pd(_mm256_cmp_pd(dpsi, zero, _CMP_NEQ_UQ),
                      _mm256_cmp_pd(_mm256_and_pd(res, absMask), maxRes, _CMP_LT_OQ)),
        _mm256_cmp_pd(_mm256_mul_pd(_mm256_and_pd(dpsi, absMask), col[7]), maxSlide, _CMP_LT_OQ));
    const int m = _mm256_movemask_pd(use);
    if (!m)
      continue;
    Point *p = q + i;
    const __m256d cs = _mm256_set_pd(p[3].cs, p[2].cs, p[1].cs, p[0].cs);
    const __m256d sn = _mm256_set_pd(p[3].sn, p[2].sn, p[1].sn, p[0].sn);
    const __m256d c2 = _mm256_sub_pd(cs, _mm256_mul_pd(sn, dpsi));
    const __m256d s2 = _mm256_add_pd(sn, _mm256_mul_pd(cs, dpsi));
    const __m256d l = _mm256_div_pd(
        one, _mm256_sqrt_pd(_mm256_add_pd(_mm256_mul_pd(c2, c2), _mm256_mul_pd(s2, s2))));
    alignas(32) double oc[4], os[4];
    _mm256_store_pd(oc, _mm256_mul_pd(c2, l));
    _mm256_store_pd(os, _mm256_mul_pd(s2, l));
    for (int j = 0; j < 4; ++j)
      if (m & (1 << j)) {
        p[j].cs = oc[j];
        p[j].sn = os[j];
      }
  }
  return n4;
}

// Up to 9 parameters (the bend asymmetry's two need no lanes of their own: see fit); rows of
// the normal equations run over 8 lanes, the last lane of a point's slide row holds |tangent|.
constexpr int kMaxNP = 9, kLanes = 8;

// Per-edge derivatives of the 3-D point at fixed phase, X_j = C_j + cs A_j + sn B_j, laid out
// for vector loops over the parameters j (padded with zeros).
struct EdgeDerivs {
  alignas(32) double m[2][3][3][kLanes]; // [edge][component][C, A, B][parameter]
};

// Normal equations of one iteration in one pass over the points: each point's Jacobian row
// (the derivative of its image point at fixed phase, projected on the curve normal; at the foot
// point the phase derivative drops out) is formed and accumulated at once into the curvature
// matrix A (weights h), the gradient g (weights w) and the IRLS diagonal (weights w). The same
// derivative projected on the tangent gives how far each foot point slides along the curve per
// unit step (tang, phase per parameter): the tries start their foot-point search there.
// Rows and the update loops run over 8 lanes, so that they vectorise (AVX2 clone below).
template <int NP, class Point>
inline __attribute__((always_inline)) bool
normalEquationsImpl(const Cam &K, const EdgeGeom g0[2], const EdgeDerivs &D, const Point *pts,
                    const double *h, const double *res, int n, double A[kMaxNP][kMaxNP],
                    double gv[kMaxNP], double diag[kMaxNP], double *tang) {
  constexpr int L = kLanes;
  alignas(32) double Aa[NP][L] = {}, ga[L] = {}, da[L] = {};
  for (int i = 0; i < n; ++i) {
    const int e = pts[i].edge;
    const EdgeGeom &a = g0[e];
    const double c = pts[i].cs, s = pts[i].sn;
    const double X0 = a.c[0] + c * a.a[0] + s * a.b[0];
    const double X1 = a.c[1] + c * a.a[1] + s * a.b[1];
    const double X2 = a.c[2] + c * a.a[2] + s * a.b[2];
    if (!(X2 > 1e-6))
      return false;
    double *T = tang + L * static_cast<size_t>(i);
    const double wi = pts[i].w, hi = h[i];
    if (wi <= 0) {
      for (int j = 0; j < L; ++j)
        T[j] = 0; // outlier: its foot point is searched from where it was
      continue;
    }
    const double D0 = -s * a.a[0] + c * a.b[0], D1 = -s * a.a[1] + c * a.b[1],
                 D2 = -s * a.a[2] + c * a.b[2];
    const double iz = 1.0 / X2, x = X0 * iz, y = X1 * iz;
    const double dx = K.fx * (D0 - x * D2) * iz, dy = K.fy * (D1 - y * D2) * iz;
    const double t2 = std::max(1e-24, dx * dx + dy * dy), it2 = 1.0 / t2, itl = std::sqrt(it2);
    // r = ((p - x) x t) / |t| at the foot point: dr = -(dx_param x t) / |t|; the foot phase
    // moves by -(dx_param . t) / |t|^2.
    const double fxz = K.fx * iz, fyz = K.fy * iz;
    const double sx = -fxz * dy * itl, sy = fyz * dx * itl;
    const double tx = fxz * dx * it2, ty = fyz * dy * it2;
    const double tl = t2 * itl;
    const double *__restrict c0 = D.m[e][0][0], *__restrict a0 = D.m[e][0][1],
                             *__restrict b0 = D.m[e][0][2], *__restrict c1 = D.m[e][1][0],
                             *__restrict a1 = D.m[e][1][1], *__restrict b1 = D.m[e][1][2],
                             *__restrict c2 = D.m[e][2][0], *__restrict a2 = D.m[e][2][1],
                             *__restrict b2 = D.m[e][2][2];
    alignas(32) double J[L], Tl[L];
    for (int j = 0; j < L; ++j) {
      const double dX0 = c0[j] + c * a0[j] + s * b0[j];
      const double dX1 = c1[j] + c * a1[j] + s * b1[j];
      const double dX2 = c2[j] + c * a2[j] + s * b2[j];
      const double ex = dX0 - x * dX2, ey = dX1 - y * dX2;
      J[j] = sx * ex + sy * ey;
      Tl[j] = tx * ex + ty * ey;
    }
    std::memcpy(T, Tl, sizeof Tl);
    T[L - 1] = tl;
    const double wr = wi * res[i];
    for (int j = 0; j < L; ++j) {
      ga[j] += wr * J[j];
      da[j] += wi * J[j] * J[j];
    }
    // Upper triangle in blocks of 4 lanes: rows 0-3 all 8 columns, rows 4-6 columns 4-7.
    for (int j = 0; j < (NP < 4 ? NP : 4); ++j) {
      const double hj = hi * J[j];
      for (int k = 0; k < L; ++k)
        Aa[j][k] += hj * J[k];
    }
    for (int j = 4; j < NP; ++j) {
      const double hj = hi * J[j];
      for (int k = 4; k < L; ++k)
        Aa[j][k] += hj * J[k];
    }
  }
  for (int j = 0; j < NP; ++j) {
    gv[j] = ga[j];
    diag[j] = da[j];
    for (int k = 0; k < NP; ++k)
      A[j][k] = Aa[j][k];
  }
  return true;
}

template <int NP, class Point>
bool normalEquationsPortable(const Cam &K, const EdgeGeom g0[2], const EdgeDerivs &D,
                             const Point *pts, const double *h, const double *res, int n,
                             double A[kMaxNP][kMaxNP], double gv[kMaxNP], double diag[kMaxNP],
                             double *tang) {
  return normalEquationsImpl<NP>(K, g0, D, pts, h, res, n, A, gv, diag, tang);
}

// A, gv, diag += the sums of another run of points (A: upper triangle).
template <int NP>
inline void addNormalSums(const double As[kMaxNP][kMaxNP], const double gs[kMaxNP],
                          const double ds[kMaxNP], double A[kMaxNP][kMaxNP], double gv[kMaxNP],
                          double diag[kMaxNP]) {
  for (int j = 0; j < NP; ++j) {
    gv[j] += gs[j];
    diag[j] += ds[j];
    for (int k = j; k < NP; ++k)
      A[j][k] += As[j][k];
  }
}

// normalEquationsImpl with 4 points in the vector lanes (AVX2 + FMA) instead of the parameters,
// for points of one edge (e): the per-point projection is then done 4 at a time too, and each
// of the NP(NP + 1)/2 sums is one fused multiply-add per 4 points. The points after the last
// multiple of 4 go through normalEquationsImpl. The same sums up to rounding (test_band_fit).
template <int NP, class Point>
__attribute__((target("avx2,fma"))) bool
normalEquationsByPoints(const Cam &K, const EdgeGeom g0[2], const EdgeDerivs &D, int e,
                        const Point *pts, const double *h, const double *res, int n,
                        double A[kMaxNP][kMaxNP], double gv[kMaxNP], double diag[kMaxNP],
                        double *tang) {
  constexpr int L = kLanes;
  const EdgeGeom &a = g0[e];
  const __m256d ac0 = _mm256_set1_pd(a.c[0]), ac1 = _mm256_set1_pd(a.c[1]),
                ac2 = _mm256_set1_pd(a.c[2]), aa0 = _mm256_set1_pd(a.a[0]),
                aa1 = _mm256_set1_pd(a.a[1]), aa2 = _mm256_set1_pd(a.a[2]),
                ab0 = _mm256_set1_pd(a.b[0]), ab1 = _mm256_set1_pd(a.b[1]),
                ab2 = _mm256_set1_pd(a.b[2]);
  const __m256d fx = _mm256_set1_pd(K.fx), fy = _mm256_set1_pd(K.fy), one = _mm256_set1_pd(1.0),
                zmin = _mm256_set1_pd(1e-6), tmin = _mm256_set1_pd(1e-24),
                zero = _mm256_setzero_pd(), sign = _mm256_set1_pd(-0.0);
  __m256d aA[NP * (NP + 1) / 2], ag[NP], ad[NP];
  for (int k = 0; k < NP * (NP + 1) / 2; ++k)
    aA[k] = zero;
  for (int k = 0; k < NP; ++k)
    ag[k] = ad[k] = zero;
  const int n4 = n & ~3;
  for (int i = 0; i < n4; i += 4) {
    const Point *p = pts + i;
    const __m256d c = _mm256_set_pd(p[3].cs, p[2].cs, p[1].cs, p[0].cs);
    const __m256d s = _mm256_set_pd(p[3].sn, p[2].sn, p[1].sn, p[0].sn);
    const __m256d wi = _mm256_set_pd(p[3].w, p[2].w, p[1].w, p[0].w);
    const __m256d X0 = _mm256_fmadd_pd(s, ab0, _mm256_fmadd_pd(c, aa0, ac0));
    const __m256d X1 = _mm256_fmadd_pd(s, ab1, _mm256_fmadd_pd(c, aa1, ac1));
    const __m256d X2 = _mm256_fmadd_pd(s, ab2, _mm256_fmadd_pd(c, aa2, ac2));
    if (_mm256_movemask_pd(_mm256_cmp_pd(X2, zmin, _CMP_GT_OQ)) != 0xF)
      return false;
    // Outliers (w <= 0) add nothing and get a zero slide row.
    const __m256d live = _mm256_cmp_pd(wi, zero, _CMP_GT_OQ);
    const __m256d w = _mm256_and_pd(live, wi);
    const __m256d hi = _mm256_and_pd(live, _mm256_loadu_pd(h + i));
    const __m256d wr = _mm256_mul_pd(w, _mm256_loadu_pd(res + i));
    const __m256d ns = _mm256_xor_pd(s, sign);
    const __m256d D0 = _mm256_fmadd_pd(c, ab0, _mm256_mul_pd(ns, aa0));
    const __m256d D1 = _mm256_fmadd_pd(c, ab1, _mm256_mul_pd(ns, aa1));
    const __m256d D2 = _mm256_fmadd_pd(c, ab2, _mm256_mul_pd(ns, aa2));
    const __m256d iz = _mm256_div_pd(one, X2), x = _mm256_mul_pd(X0, iz), y = _mm256_mul_pd(X1, iz);
    const __m256d dx = _mm256_mul_pd(_mm256_mul_pd(fx, _mm256_fnmadd_pd(x, D2, D0)), iz);
    const __m256d dy = _mm256_mul_pd(_mm256_mul_pd(fy, _mm256_fnmadd_pd(y, D2, D1)), iz);
    const __m256d t2 = _mm256_max_pd(tmin, _mm256_fmadd_pd(dx, dx, _mm256_mul_pd(dy, dy)));
    const __m256d it2 = _mm256_div_pd(one, t2), itl = _mm256_sqrt_pd(it2);
    const __m256d fxz = _mm256_mul_pd(fx, iz), fyz = _mm256_mul_pd(fy, iz);
    const __m256d sx = _mm256_xor_pd(_mm256_mul_pd(_mm256_mul_pd(fxz, dy), itl), sign);
    const __m256d sy = _mm256_mul_pd(_mm256_mul_pd(fyz, dx), itl);
    const __m256d tx = _mm256_mul_pd(_mm256_mul_pd(fxz, dx), it2);
    const __m256d ty = _mm256_mul_pd(_mm256_mul_pd(fyz, dy), it2);
    const __m256d tl = _mm256_mul_pd(t2, itl);
    __m256d J[NP], T[8];
    for (int j = 0; j < NP; ++j) {
      const __m256d dX0 = _mm256_fmadd_pd(
          s, _mm256_set1_pd(D.m[e][0][2][j]),
          _mm256_fmadd_pd(c, _mm256_set1_pd(D.m[e][0][1][j]), _mm256_set1_pd(D.m[e][0][0][j])));
      const __m256d dX1 = _mm256_fmadd_pd(
          s, _mm256_set1_pd(D.m[e][1][2][j]),
          _mm256_fmadd_pd(c, _mm256_set1_pd(D.m[e][1][1][j]), _mm256_set1_pd(D.m[e][1][0][j])));
      const __m256d dX2 = _mm256_fmadd_pd(
          s, _mm256_set1_pd(D.m[e][2][2][j]),
          _mm256_fmadd_pd(c, _mm256_set1_pd(D.m[e][2][1][j]), _mm256_set1_pd(D.m[e][2][0][j])));
      const __m256d ex = _mm256_fnmadd_pd(x, dX2, dX0), ey = _mm256_fnmadd_pd(y, dX2, dX1);
      J[j] = _mm256_fmadd_pd(sx, ex, _mm256_mul_pd(sy, ey));
      T[j] = _mm256_and_pd(live, _mm256_fmadd_pd(tx, ex, _mm256_mul_pd(ty, ey)));
    }
    for (int j = NP; j < 7; ++j)
      T[j] = zero;
    T[7] = _mm256_and_pd(live, tl);
    // The 4 points' slide rows (two 4x4 transposes).
    double *Tr = tang + L * static_cast<size_t>(i);
    for (int hh = 0; hh < 2; ++hh) {
      const __m256d t0 = _mm256_unpacklo_pd(T[4 * hh], T[4 * hh + 1]),
                    t1 = _mm256_unpackhi_pd(T[4 * hh], T[4 * hh + 1]),
                    t2r = _mm256_unpacklo_pd(T[4 * hh + 2], T[4 * hh + 3]),
                    t3 = _mm256_unpackhi_pd(T[4 * hh + 2], T[4 * hh + 3]);
      _mm256_storeu_pd(Tr + 4 * hh, _mm256_permute2f128_pd(t0, t2r, 0x20));
      _mm256_storeu_pd(Tr + L + 4 * hh, _mm256_permute2f128_pd(t1, t3, 0x20));
      _mm256_storeu_pd(Tr + 2 * L + 4 * hh, _mm256_permute2f128_pd(t0, t2r, 0x31));
      _mm256_storeu_pd(Tr + 3 * L + 4 * hh, _mm256_permute2f128_pd(t1, t3, 0x31));
    }
    int q = 0;
    for (int j = 0; j < NP; ++j) {
      ag[j] = _mm256_fmadd_pd(wr, J[j], ag[j]);
      const __m256d wj = _mm256_mul_pd(w, J[j]);
      ad[j] = _mm256_fmadd_pd(wj, J[j], ad[j]);
      const __m256d hj = _mm256_mul_pd(hi, J[j]);
      for (int k = j; k < NP; ++k, ++q)
        aA[q] = _mm256_fmadd_pd(hj, J[k], aA[q]);
    }
  }
  auto hsum = [](const double *v) { return (v[0] + v[1]) + (v[2] + v[3]); };
  alignas(32) double buf[4];
  int q = 0;
  for (int j = 0; j < NP; ++j) {
    _mm256_store_pd(buf, ag[j]);
    gv[j] = hsum(buf);
    _mm256_store_pd(buf, ad[j]);
    diag[j] = hsum(buf);
    for (int k = 0; k < NP; ++k)
      A[j][k] = 0;
    for (int k = j; k < NP; ++k, ++q) {
      _mm256_store_pd(buf, aA[q]);
      A[j][k] = hsum(buf);
    }
  }
  if (n4 < n) {
    double At[kMaxNP][kMaxNP], gt[kMaxNP], dt[kMaxNP];
    if (!normalEquationsImpl<NP>(K, g0, D, pts + n4, h + n4, res + n4, n - n4, At, gt, dt,
                                 tang + L * static_cast<size_t>(n4)))
      return false;
    addNormalSums<NP>(At, gt, dt, A, gv, diag);
  }
  return true;
}

// Points sorted by edge: each edge's run by normalEquationsByPoints, the sums added.
template <int NP, class Point>
bool normalEquationsByEdge(const Cam &K, const EdgeGeom g0[2], const EdgeDerivs &D,
                           const Point *pts, const double *h, const double *res, int n,
                           double A[kMaxNP][kMaxNP], double gv[kMaxNP], double diag[kMaxNP],
                           double *tang) {
  int split = 0;
  while (split < n && pts[split].edge == pts[0].edge)
    ++split;
  if (!normalEquationsByPoints<NP>(K, g0, D, n > 0 ? pts[0].edge : 0, pts, h, res, split, A, gv,
                                   diag, tang))
    return false;
  if (split == n)
    return true;
  double A2[kMaxNP][kMaxNP], g2[kMaxNP], d2[kMaxNP];
  if (!normalEquationsByPoints<NP>(K, g0, D, pts[split].edge, pts + split, h + split, res + split,
                                   n - split, A2, g2, d2,
                                   tang + kLanes * static_cast<size_t>(split)))
    return false;
  addNormalSums<NP>(A2, g2, d2, A, gv, diag);
  return true;
}

template <class Point>
bool normalEquations(int np, bool simd, const Cam &K, const EdgeGeom g0[2], const EdgeDerivs &D,
                     const Point *pts, const double *h, const double *res, int n,
                     double A[kMaxNP][kMaxNP], double gv[kMaxNP], double diag[kMaxNP],
                     double *tang) {
  if (simd && cpuHasAvx2Fma())
    return np == 7 ? normalEquationsByEdge<7>(K, g0, D, pts, h, res, n, A, gv, diag, tang)
                   : normalEquationsByEdge<5>(K, g0, D, pts, h, res, n, A, gv, diag, tang);
  return np == 7 ? normalEquationsPortable<7>(K, g0, D, pts, h, res, n, A, gv, diag, tang)
                 : normalEquationsPortable<5>(K, g0, D, pts, h, res, n, A, gv, diag, tang);
}

double medianOf(std::vector<double> &v, size_t n) {
  if (n == 0)
    return 0;
  const size_t h = n / 2;
  std::nth_element(v.begin(), v.begin() + h, v.begin() + n);
  return v[h];
}

} // namespace

BandModel applyBandStep(const BandModel &m, const double *d, int np) {
  const cv::Vec3d n = m.normal;
  cv::Vec3d u = std::abs(n[0]) < 0.9 ? n.cross(cv::Vec3d(1, 0, 0)) : n.cross(cv::Vec3d(0, 1, 0));
  u = cv::normalize(u);
  const cv::Vec3d t = n.cross(u);
  BandModel o;
  o.center = m.center + cv::Vec3d(d[0], d[1], d[2]);
  o.normal = cv::normalize(n + d[3] * u + d[4] * t);
  cv::Vec3d v = m.half_bend;
  if (np >= 7)
    v += d[5] * u + d[6] * t;
  o.half_bend = v - v.dot(o.normal) * o.normal;
  cv::Vec3d a = m.bend_asym;
  if (np == 9)
    a += d[7] * u + d[8] * t;
  o.bend_asym = a - a.dot(o.normal) * o.normal;
  return o;
}

void bandPointWeights(const std::vector<cv::Point2d> *const pts[2], const bool use[2],
                      const std::vector<float> *const contrast[2], const BandFitParams &P,
                      std::vector<double> &out) {
  out.clear();
  bool weighted = (P.contrast_weight_power > 0 || P.contrast_as_weight) && contrast;
  for (int k = 0; k < 2 && weighted; ++k)
    if (use[k] && (!contrast[k] || contrast[k]->size() != pts[k]->size()))
      weighted = false;
  for (int k = 0; k < 2; ++k) {
    if (!use[k])
      continue;
    const size_t m_k = pts[k]->size();
    const size_t n_use = std::min(m_k, static_cast<size_t>(std::max(8, P.max_points_per_edge)));
    for (size_t ii = 0; ii < n_use; ++ii)
      out.push_back(
          weighted ? std::max(0.0, static_cast<double>((*contrast[k])[(ii * m_k) / n_use])) : 1.0);
  }
  if (!weighted || out.empty())
    return;
  if (P.contrast_as_weight) {
    for (double &v : out)
      v = std::clamp(v, P.min_point_weight, P.max_point_weight);
    return;
  }
  thread_local std::vector<double> tmp;
  tmp = out;
  std::nth_element(tmp.begin(), tmp.begin() + tmp.size() / 2, tmp.end());
  const double med = tmp[tmp.size() / 2]; // of the band: its edges' noise is compared too
  const bool square = P.contrast_weight_power == 2.0; // the default: no pow per point
  for (double &v : out) {
    const double x = med > 0 ? v / med : 1.0;
    v = std::clamp(square ? x * x : std::pow(x, P.contrast_weight_power), P.min_point_weight,
                   P.max_point_weight);
  }
}

bool BandFitter::fit(const std::vector<cv::Point2d> *pts[2], const int side[2],
                     const CameraModel &cam, double R, double w, const BandModel &init,
                     const BandFitParams &P, BandFitResult &out,
                     const std::vector<float> *const contrast[2]) {
  out = BandFitResult();
  if (!cam.valid || !(R > 0) || !(w > 0) || !(cv::norm(init.normal) > 0))
    return false;
  const Cam K{cam.fx, cam.fy, cam.cx + 0.5, cam.cy + 0.5};
  BandModel m = init;
  m.normal = cv::normalize(m.normal);
  m.half_bend -= m.half_bend.dot(m.normal) * m.normal;
  m.bend_asym -= m.bend_asym.dot(m.normal) * m.normal;
  bool have[2] = {false, false};
  for (int k = 0; k < 2; ++k)
    have[k] = pts[k] && pts[k]->size() >= 6 && (side[k] == 1 || side[k] == -1);
  const bool two = have[0] && have[1];
  if (!have[0] && !have[1])
    return false;
  if (two && side[0] == side[1])
    return false;
  const int np = !(two && P.bend_prior_rad > 0) ? 5 : P.bend_asym_prior_rad > 0 ? 9 : 7;
  if (np == 5)
    m.half_bend = cv::Vec3d(0, 0, 0);
  if (np < 9)
    m.bend_asym = cv::Vec3d(0, 0, 0);
  const int L = kLanes;                              // tang_ row length
  const bool footSimd = P.simd_foot && cpuHasAvx2(); // the bit-identical AVX2 kernels
  const cv::Vec3d ref = std::abs(m.normal[0]) < 0.9 ? cv::Vec3d(1, 0, 0) : cv::Vec3d(0, 1, 0);

  // Points and their starting phases: nearest of 180 samples of the projected circle. The
  // sample phases are a fixed table (built once): no trigonometry per fit.
  static const struct PhaseTable {
    double c[kSamples], s[kSamples];
    PhaseTable() {
      for (int j = 0; j < kSamples; ++j) {
        c[j] = std::cos(2 * CV_PI * j / kSamples);
        s[j] = std::sin(2 * CV_PI * j / kSamples);
      }
    }
  } T;
  pts_.clear();
  SampleRing ring;
  for (int k = 0; k < 2; ++k) {
    if (!have[k])
      continue;
    const EdgeGeom g = edgeGeom(m, w, side[k], R, ref);
    for (int j = 0; j < kSamples; ++j)
      ring.ok[j] = imagePoint(K, g, T.c[j], T.s[j], ring.x[j], ring.y[j]);
    buildSampleRing(ring);
    // Evenly thinned to at most max_points_per_edge: neighbouring edge points are correlated
    // (smoothing, 1 px spacing), so more add cost but little information.
    const size_t m_k = pts[k]->size();
    const size_t use = std::min(m_k, static_cast<size_t>(std::max(8, P.max_points_per_edge)));
    int hint = -1;
    for (size_t ii = 0; ii < use; ++ii) {
      const cv::Point2d &p = (*pts[k])[(ii * m_k) / use];
      const int bj = nearestSample(ring, p.x, p.y, hint, footSimd);
      if (bj < 0)
        return false;
      hint = bj;
      pts_.push_back({p.x, p.y, 1.0, T.c[bj], T.s[bj], k});
    }
  }
  const int n = static_cast<int>(pts_.size());
  bandPointWeights(pts, have, contrast, P, prec_);
  if (static_cast<int>(prec_.size()) != n)
    return false;
  sqp_.resize(n);
  for (int i = 0; i < n; ++i)
    sqp_[i] = std::sqrt(prec_[i]);
  int edge_begin[3] = {0, 0, n}; // the points of edge k are [edge_begin[k], edge_begin[k + 1])
  while (edge_begin[1] < n && pts_[edge_begin[1]].edge == 0)
    ++edge_begin[1];
  res_.resize(n);
  scratch_.resize(3 * static_cast<size_t>(n));
  hess_.resize(n);
  tang_.assign(L * static_cast<size_t>(n),
               0.0); // no slide, no basin test before the first iteration

  const double tol2 = P.foot_tol_px * P.foot_tol_px;
  auto edgeGeoms = [&](const BandModel &mm, EdgeGeom g[2]) {
    for (int k = 0; k < 2; ++k)
      if (have[k])
        g[k] = edgeGeom(mm, w, side[k], R, ref);
  };
  // Residuals of all points for model mm (phases updated in place by up to `steps` GN steps).
  auto residuals = [&](const BandModel &mm, int steps, std::vector<double> &r) {
    EdgeGeom g[2];
    edgeGeoms(mm, g);
    bool ok = true;
    if (footSimd) {
      for (int k = 0; k < 2; ++k) {
        const int b = edge_begin[k];
        if (edge_begin[k + 1] > b)
          ok = footResidualsAvx2(K, g[k], pts_.data() + b, edge_begin[k + 1] - b, r.data() + b,
                                 steps, tol2) &&
               ok;
      }
      return ok;
    }
    for (int i = 0; i < n; ++i) {
      Pt &q = pts_[i];
      r[i] = footResidual(K, g[q.edge], q.x, q.y, q.cs, q.sn, steps, tol2);
      if (std::abs(r[i]) > 1e8)
        ok = false;
    }
    return ok;
  };
  // Each point's phase also from the plane (the pixel ray meets the circle's plane), kept where
  // its foot point is nearer: after a large step a point can be left on a stale branch.
  auto reseedPhases = [&](const BandModel &mm, int steps, std::vector<double> &r) {
    EdgeGeom g[2];
    edgeGeoms(mm, g);
    seeds_.clear();
    seed_idx_.clear();
    for (int i = 0; i < n; ++i) {
      Pt &q = pts_[i];
      double c2, s2;
      if (planePhase(K, g[q.edge], q.x, q.y, c2, s2)) {
        // A seed within kSameFootPx along the curve of an inlier's converged foot point lies
        // in its basin (the distance is convex there for any edge with b^2/a above that): the
        // search from it would end at the same foot. (|t| from the last normal equations; 0
        // for outliers and before the first iteration: always searched.)
        const double tl = tang_[L * static_cast<size_t>(i) + L - 1];
        const double dpsi = std::abs(q.cs * s2 - q.sn * c2); // sin of the phase difference
        if (tl > 0 && dpsi * tl < kSameFootPx && q.cs * c2 + q.sn * s2 > 0)
          continue;
        if (footSimd) { // searched below, 4 at a time
          seeds_.push_back({q.x, q.y, q.w, c2, s2, q.edge});
          seed_idx_.push_back(i);
          continue;
        }
        const double r2 = footResidual(K, g[q.edge], q.x, q.y, c2, s2, steps, tol2);
        if (std::abs(r2) < std::abs(r[i])) {
          r[i] = r2;
          q.cs = c2;
          q.sn = s2;
        }
      }
    }
    if (seeds_.empty())
      return;
    // The same searches from the seeds (edge by edge: the seeds are in point order), then the
    // same choice.
    const int ns = static_cast<int>(seeds_.size());
    seed_res_.resize(ns);
    int split = 0;
    while (split < ns && seeds_[split].edge == 0)
      ++split;
    if (split > 0)
      footResidualsAvx2(K, g[0], seeds_.data(), split, seed_res_.data(), steps, tol2);
    if (split < ns)
      footResidualsAvx2(K, g[1], seeds_.data() + split, ns - split, seed_res_.data() + split, steps,
                        tol2);
    for (int j = 0; j < ns; ++j) {
      const int i = seed_idx_[j];
      if (std::abs(seed_res_[j]) < std::abs(r[i])) {
        r[i] = seed_res_[j];
        pts_[i].cs = seeds_[j].cs;
        pts_[i].sn = seeds_[j].sn;
      }
    }
  };
  // Largest image displacement of the edge points at 8 phases between models (px).
  auto stepDisplacementPx = [&](const EdgeGeom ga[2], const BandModel &mb) {
    EdgeGeom gb[2];
    edgeGeoms(mb, gb);
    double mx = 0;
    for (int k = 0; k < 2; ++k) {
      if (!have[k])
        continue;
      for (int j = 0; j < kSamples; j += kSamples / 8) {
        double xa, ya, xb, yb;
        if (!imagePoint(K, ga[k], T.c[j], T.s[j], xa, ya) ||
            !imagePoint(K, gb[k], T.c[j], T.s[j], xb, yb))
          return 1e30;
        mx = std::max(mx, std::hypot(xb - xa, yb - ya));
      }
    }
    return mx;
  };
  auto priorCost = [&](const BandModel &mm, double sigma) {
    if (np < 7)
      return 0.0;
    const double s = sigma / P.bend_prior_rad;
    double c = P.bend_prior_weight * s * s * mm.half_bend.dot(mm.half_bend);
    if (np == 9) {
      const double sa = sigma / P.bend_asym_prior_rad;
      c += P.bend_prior_weight * sa * sa * mm.bend_asym.dot(mm.bend_asym);
    }
    return c;
  };
  if (!residuals(m, 6, res_))
    return false;
  reseedPhases(m, 6, res_);

  // Why the scale is frozen: re-estimating the Tukey scale from the residuals every iteration
  // (and comparing costs with that iteration's fixed weights) made the fit an endless slow
  // annealing: the scale shrank ~10 % per iteration, and at the 0.05 px floor, with many points
  // in Tukey's redescending zone, IRLS steps contract by only ~0.95, so 1 in 4 fits stopped at
  // the iteration cap still creeping 4-6 um per step. Now the scale follows the residuals only
  // while it shrinks by > 10 %; then it is frozen and the fit is Levenberg-Marquardt on the
  // Tukey cost itself (accepted only when that cost drops), with the Newton weights rho''
  // instead of the IRLS weights: quadratic convergence near the minimum, same fixed point.
  // Each iteration costs one pass over the points for the normal equations and one foot-point
  // pass per try: the accepted try's residuals and phases are the next iteration's (they are
  // at the same model), and a rejected try restores both.
  double lambda = 1e-3, sigma = 1e30, moved_px = 0;
  bool frozen = false;
  int it = 0;
  EdgeGeom g0[2], gp[2], gm[2];
  auto tukeyCost = [&](const std::vector<double> &r, const BandModel &mm, double cut) {
    const double c6 = cut * cut / 6;
    double c = 0;
    for (int i = 0; i < n; ++i) {
      const double u = r[i] * sqp_[i] / cut;
      if (std::abs(u) < 1) {
        const double v = 1 - u * u;
        c += c6 * (1 - v * v * v);
      } else {
        c += c6;
      }
    }
    return c + 0.5 * priorCost(mm, sigma);
  };
  for (; it < P.iterations; ++it) {
    if (!frozen) {
      for (int i = 0; i < n; ++i)
        scratch_[i] = std::abs(res_[i]) * sqp_[i];
      const double s2 = std::max(P.min_sigma_px, 1.4826 * medianOf(scratch_, n));
      frozen = s2 > 0.9 * sigma || s2 <= P.min_sigma_px;
      sigma = std::min(sigma, s2);
    }
    const double cut = P.tukey_c * sigma;
    // Gradient weights w = psi(r)/r; curvature weights rho''(r) once the scale is frozen (of
    // the weighted residual sqrt(p) r: both times p).
    for (int i = 0; i < n; ++i) {
      const double u = res_[i] * sqp_[i] / cut;
      if (std::abs(u) < 1) {
        const double v = 1 - u * u;
        pts_[i].w = prec_[i] * v * v;
        hess_[i] = prec_[i] * (frozen ? v * (1 - 5 * u * u) : v * v);
      } else {
        pts_[i].w = 0;
        hess_[i] = 0;
      }
    }
    const double cost = tukeyCost(res_, m, cut);
    // Jacobian: the 3-D point X = c + cs a + sn b is linear in the edge's centre and scaled
    // basis, so only those are differentiated (central differences, per edge, not per point);
    // the projection is differentiated analytically per point (normalEquations).
    edgeGeoms(m, g0);
    EdgeDerivs D = {};
    const int npd = std::min(np, 7); // differentiated parameters (see the asymmetry below)
    for (int j = 0; j < npd; ++j) {
      const double h = j < 3 ? 1e-4 : 1e-6;
      double d[kMaxNP] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
      d[j] = h;
      const BandModel mp = applyBandStep(m, d, np);
      d[j] = -h;
      const BandModel mm = applyBandStep(m, d, np);
      edgeGeoms(mp, gp);
      edgeGeoms(mm, gm);
      for (int k = 0; k < 2; ++k)
        if (have[k]) {
          const double s = 0.5 / h;
          for (int q = 0; q < 3; ++q) {
            D.m[k][q][0][j] = (gp[k].c[q] - gm[k].c[q]) * s;
            D.m[k][q][1][j] = (gp[k].a[q] - gm[k].a[q]) * s;
            D.m[k][q][2][j] = (gp[k].b[q] - gm[k].b[q]) * s;
          }
        }
    }
    double An[kMaxNP][kMaxNP], gn[kMaxNP], diag[kMaxNP];
    bool jok = true;
    if (np < 9) {
      jok = normalEquations(np, P.simd, K, g0, D, pts_.data(), hess_.data(), res_.data(), n, An, gn,
                            diag, tang_.data());
    } else {
      // The asymmetry moves edge k's circle exactly as side[k] times the same move of the
      // half-bend does (its bend vector is half_bend + side bend_asym): its Jacobian columns are
      // side[k] x the half-bend's. So the 9-parameter normal equations are sums over the edges
      // of each edge's 7-parameter ones, at no extra cost per point.
      for (int a = 0; a < kMaxNP; ++a) {
        gn[a] = diag[a] = 0;
        for (int b = 0; b < kMaxNP; ++b)
          An[a][b] = 0;
      }
      for (int k = 0; k < 2 && jok; ++k) {
        const int b0 = edge_begin[k], cnt = edge_begin[k + 1] - b0;
        if (cnt == 0)
          continue;
        double Ak[kMaxNP][kMaxNP], gk[kMaxNP], dk[kMaxNP];
        jok = normalEquations(7, P.simd, K, g0, D, pts_.data() + b0, hess_.data() + b0,
                              res_.data() + b0, cnt, Ak, gk, dk, tang_.data() + L * b0);
        auto sym = [&](int a, int b) { return a <= b ? Ak[a][b] : Ak[b][a]; };
        const double sk = side[k];
        for (int a = 0; a < 7; ++a) {
          gn[a] += gk[a];
          diag[a] += dk[a];
          for (int b = a; b < 7; ++b)
            An[a][b] += Ak[a][b];
          for (int q = 0; q < 2; ++q)
            An[a][7 + q] += sk * sym(a, 5 + q);
        }
        for (int q = 0; q < 2; ++q) {
          gn[7 + q] += sk * gk[5 + q];
          diag[7 + q] += dk[5 + q];
          for (int r = q; r < 2; ++r)
            An[7 + q][7 + r] += sym(5 + q, 5 + r);
        }
      }
    }
    if (!jok)
      return false;
    using Mat = Eigen::Matrix<double, kMaxNP, kMaxNP>;
    using Vec = Eigen::Matrix<double, kMaxNP, 1>;
    Mat A = Mat::Zero();
    Vec gvec = Vec::Zero();
    for (int a = 0; a < np; ++a) {
      gvec(a) = gn[a];
      for (int b = a; b < np; ++b)
        A(a, b) = A(b, a) = An[a][b];
    }
    if (np >= 7) {
      // Prior on the half-bend (and the asymmetry), in the step's tangent basis (its gradient
      // is exact: the bend components are linear in the step to first order).
      const cv::Vec3d nn = m.normal;
      cv::Vec3d u =
          std::abs(nn[0]) < 0.9 ? nn.cross(cv::Vec3d(1, 0, 0)) : nn.cross(cv::Vec3d(0, 1, 0));
      u = cv::normalize(u);
      const cv::Vec3d t = nn.cross(u);
      const double s = sigma / P.bend_prior_rad, pw = P.bend_prior_weight * s * s;
      A(5, 5) += pw;
      A(6, 6) += pw;
      gvec(5) += pw * m.half_bend.dot(u);
      gvec(6) += pw * m.half_bend.dot(t);
      if (np == 9) {
        const double sa = sigma / P.bend_asym_prior_rad, pa = P.bend_prior_weight * sa * sa;
        A(7, 7) += pa;
        A(8, 8) += pa;
        gvec(7) += pa * m.bend_asym.dot(u);
        gvec(8) += pa * m.bend_asym.dot(t);
      }
    }
    // Marquardt scaling by the diagonal of the Gauss-Newton matrix (positive even where the
    // Newton weights are negative).
    for (int k = 0; k < np; ++k)
      diag[k] = std::max(diag[k], 1e-9);
    bool improved = false, converged = false;
    for (int tries = 0; tries < 10 && !improved; ++tries) {
      Mat Ad = A;
      for (int k = 0; k < np; ++k)
        Ad(k, k) += lambda * diag[k];
      for (int k = np; k < kMaxNP; ++k)
        Ad(k, k) = 1.0; // fixed bend: zero step
      const Eigen::LDLT<Mat> ldlt(Ad);
      const Vec d = -ldlt.solve(gvec);
      if (!ldlt.isPositive() || !d.allFinite()) {
        lambda = std::max(lambda * 10, 1e-6);
        continue;
      }
      const BandModel m2 = applyBandStep(m, d.data(), np);
      for (int i = 0; i < n; ++i) {
        scratch_[3 * i] = pts_[i].cs;
        scratch_[3 * i + 1] = pts_[i].sn;
        scratch_[3 * i + 2] = res_[i];
      }
      // Each inlier's foot point slides along its curve by about -tang . d: the search starts
      // there (one Gauss-Newton step then usually suffices). Only near the curve and for small
      // slides, where the first-order prediction holds: far from a thin ellipse's tip it can
      // start a point in another basin (seen on a fit with a 1 px scale that then crept to the
      // cap along a worse valley).
      auto slideOne = [&](int i) {
        const double *T = &tang_[L * static_cast<size_t>(i)];
        double dpsi = 0;
        for (int j = 0; j < std::min(np, 7); ++j)
          dpsi -= T[j] * d(j);
        if (np == 9) // the asymmetry's slide: side x the half-bend's
          dpsi -= side[pts_[i].edge] * (T[5] * d(7) + T[6] * d(8));
        if (!P.predict_slide || dpsi == 0 ||
            !(std::abs(scratch_[3 * i + 2]) < kPredictMaxResidualPx) ||
            !(std::abs(dpsi) * T[L - 1] < kPredictMaxSlidePx))
          return;
        Pt &q = pts_[i];
        double c2 = q.cs - q.sn * dpsi, s2 = q.sn + q.cs * dpsi;
        const double l = 1.0 / std::sqrt(c2 * c2 + s2 * s2);
        q.cs = c2 * l;
        q.sn = s2 * l;
      };
      if (footSimd && P.predict_slide) { // 4 at a time per edge, the rest one by one
        const double dd[kMaxNP] = {d(0), d(1), d(2), d(3), d(4), d(5), d(6), d(7), d(8)};
        for (int k = 0; k < 2; ++k) {
          const int b = edge_begin[k], e = edge_begin[k + 1];
          const int done =
              slidePhasesAvx2(pts_.data() + b, tang_.data() + L * static_cast<size_t>(b),
                              scratch_.data() + 3 * static_cast<size_t>(b), e - b, dd,
                              std::min(np, 7), np == 9, side[k]);
          for (int i = b + done; i < e; ++i)
            slideOne(i);
        }
      } else {
        for (int i = 0; i < n; ++i)
          slideOne(i);
      }
      if (m2.center[2] > 1e-3 && residuals(m2, 6, res_)) {
        const double c2 = tukeyCost(res_, m2, cut);
        if (c2 <= cost) {
          m = m2;
          lambda = std::max(1e-9, 0.3 * lambda);
          improved = true;
          // Re-seeding the phases from the plane costs a second foot-point search per point;
          // it is done once the edges have moved by more than reseed_px since the last time
          // (replaying the benchmark's fits, re-seeding only after 1 px changed none by more
          // than 2e-6 mm; 3 px moved one wandering fit; 0.25 px leaves the margin).
          moved_px += stepDisplacementPx(g0, m);
          if (moved_px > P.reseed_px) {
            reseedPhases(m, 3, res_);
            moved_px = 0;
          }
          // Converged (scale frozen): the step is far below the accuracy goals (0.1 um,
          // 1e-6 rad) or the cost stalls.
          converged = frozen && ((d.head<3>().norm() < 1e-4 && d.tail<6>().norm() < 1e-6) ||
                                 c2 > (1 - 1e-9) * cost);
          break;
        }
      }
      for (int i = 0; i < n; ++i) {
        pts_[i].cs = scratch_[3 * i];
        pts_[i].sn = scratch_[3 * i + 1];
        res_[i] = scratch_[3 * i + 2];
      }
      lambda = std::max(lambda * 10, 1e-6);
    }
    if ((!improved && frozen) || converged) {
      ++it;
      break;
    }
    if (!improved)
      frozen = true; // no descent at this scale: settle at it
  }
  // Final phases, residuals and statistics.
  if (!residuals(m, 3, res_))
    return false;
  double ss = 0, w_in = 0, w_all = 0;
  int inl = 0;
  for (int i = 0; i < n; ++i) {
    w_all += prec_[i];
    if (std::abs(res_[i]) < P.inlier_px) {
      ss += res_[i] * res_[i];
      w_in += prec_[i];
      ++inl;
    }
  }
  if (inl < 6)
    return false;
  out.model = m;
  out.rms_px = std::sqrt(ss / inl);
  // The share of the fit's weight that the model explains (of the points, with equal weights):
  // a dim point more than inlier_px off is what the weights expect, not a sign of a wrong band.
  out.inlier_ratio = w_all > 0 ? w_in / w_all : 0.0;
  out.iterations = it;
  double cost = 0;
  for (int i = 0; i < n; ++i) {
    const double u = res_[i] * sqp_[i] / (P.tukey_c * sigma);
    cost += std::abs(u) < 1 ? prec_[i] * res_[i] * res_[i] : P.tukey_c * P.tukey_c * sigma * sigma;
  }
  out.cost = cost;
  for (int k = 0; k < 2; ++k) {
    cv::Vec3d c, nk;
    const int sk = side[k] == 1 || side[k] == -1 ? side[k] : (k == 0 ? -1 : 1);
    bandEdgeCircle(m, w, sk, c, nk);
    if (!projectCircle(cam, c, nk, R, out.edges[k]))
      return false;
  }
  out.ok = true;
  return true;
}

} // namespace ring
} // namespace sf
