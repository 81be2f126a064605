#include "ring/ellipse_fit.h"
#include "ring/sym5.h"

#include "common/cpu_features.h"

#include <algorithm>
#include <climits>
#include <cmath>

// GCC 12 reports false maybe-uninitialized warnings inside Eigen's fixed-size eigen solvers.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <Eigen/Dense>
#include <immintrin.h>

namespace sf {
namespace ring {

namespace {

// P = M^-1 N by a Cholesky factorisation of M written out for 5x5 (Eigen's LDLT solve of a
// matrix right-hand side cost more than the iterations it saves). False when a pivot is not
// positive (M singular to rounding: the caller's LDLT path decides then).
bool inverseTimes(const Eigen::Matrix<double, 5, 5> &M, const Eigen::Matrix<double, 5, 5> &N,
                  Eigen::Matrix<double, 5, 5> &P) {
  double L[5][5] = {}, id[5];
  for (int j = 0; j < 5; ++j) {
    double d = M(j, j);
    for (int k = 0; k < j; ++k)
      d -= L[j][k] * L[j][k];
    if (!(d > 1e-300))
      return false;
    L[j][j] = std::sqrt(d);
    id[j] = 1.0 / L[j][j];
    for (int i = j + 1; i < 5; ++i) {
      double v = M(i, j);
      for (int k = 0; k < j; ++k)
        v -= L[i][k] * L[j][k];
      L[i][j] = v * id[j];
    }
  }
  for (int c = 0; c < 5; ++c) {
    double y[5];
    for (int i = 0; i < 5; ++i) {
      double v = N(i, c);
      for (int k = 0; k < i; ++k)
        v -= L[i][k] * y[k];
      y[i] = v * id[i];
    }
    for (int i = 4; i >= 0; --i) {
      double v = y[i];
      for (int k = i + 1; k < 5; ++k)
        v -= L[k][i] * P(k, c);
      P(i, c) = v * id[i];
    }
  }
  return P.allFinite();
}

} // namespace

bool smallestGeneralizedEigenvector(const Eigen::Matrix<double, 5, 5> &M,
                                    const Eigen::Matrix<double, 5, 5> &N,
                                    Eigen::Matrix<double, 5, 1> &t, bool allow_fast, bool squared) {
  // Inverse iteration t <- M^-1 N t converges to the eigenvector of the smallest eigenvalue at
  // the rate lambda1 / lambda2: a few 5x5 solves instead of the full generalized eigensolver
  // (most of a small fit's instructions). It stops when the direction settles to 1e-13; where
  // it does not (near-equal smallest eigenvalues, singular M), the full solver decides.
  // squared: on RANSAC's samples of integer contour points lambda1 / lambda2 is not small (28
  // iterations on average, speed7), so the iteration runs with Q = (M^-1 N)^8 (three squarings
  // of the 5x5 matrix, each scaled to keep it finite) until Q's direction settles, and the
  // settle test of the plain iteration (one step of M^-1 N) then decides as before. Budget: 120
  // steps of M^-1 N in powers of 8, then 4 plain steps (the plain iteration's 60 steps left 2 %
  // of RANSAC's samples to the full solver, 30x the cost of the iteration; the same vector to
  // 1e-9 where both settle: TaubinInverseIterationMatchesEigensolver).

  // Normalises u (sign towards v) into v; false when it broke down. settled: the direction
  // moved by < 1e-13.
  auto advance = [](Eigen::Matrix<double, 5, 1> u, Eigen::Matrix<double, 5, 1> &v, bool &settled) {
    const double un = u.norm();
    if (!(un > 0) || !std::isfinite(un))
      return false;
    u /= un;
    if (u.dot(v) < 0)
      u = -u;
    settled = (u - v).lpNorm<Eigen::Infinity>() < 1e-13;
    v = u;
    return true;
  };
  Eigen::Matrix<double, 5, 1> v;
  v << 1, 0, 1, 0, 0; // a circle about the centroid: near an arc's conic
  bool settled = false;
  Eigen::Matrix<double, 5, 5> P;
  if (allow_fast && squared && inverseTimes(M, N, P)) {
    Eigen::Matrix<double, 5, 5> Q = P;
    for (int k = 0; k < 3 && Q.allFinite(); ++k) {
      Q = (Q * Q).eval();
      Q /= Q.cwiseAbs().maxCoeff();
    }
    if (Q.allFinite()) {
      int steps = 0; // in steps of M^-1 N
      bool ok = true, q_settled = false;
      for (; ok && !q_settled && steps + 8 <= 120; steps += 8) {
        ok = advance(Q * v, v, q_settled);
        q_settled = q_settled && steps > 0;
      }
      for (; ok && !settled && steps < 124; ++steps)
        ok = advance(P * v, v, settled);
      settled = settled && ok;
    }
  } else if (allow_fast) {
    const Eigen::LDLT<Eigen::Matrix<double, 5, 5>> ldlt(M);
    if (ldlt.info() == Eigen::Success) {
      bool ok = true;
      for (int it = 0; ok && !settled && it < 60; ++it) {
        ok = advance(ldlt.solve(N * v), v, settled);
        settled = settled && it > 0;
      }
      settled = settled && ok;
    }
  }
  // Inverse iteration finds the smallest |lambda|; the pencil's eigenvalues are >= 0 (M and N
  // are positive semi-definite), so that is the smallest one.
  if (settled) {
    t = v;
    return true;
  }
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::Matrix<double, 5, 5>> ges(M, N);
  if (ges.info() != Eigen::Success)
    return false;
  t = ges.eigenvectors().col(0);
  return true;
}

bool fitEllipseTaubin(const cv::Point2d *pts, int n, const double *w, Ellipse &out) {
  if (n < 5)
    return false;
  // Normalise (centroid, RMS radius sqrt(2)) for conditioning.
  double sw = 0, mx = 0, my = 0;
  for (int i = 0; i < n; ++i) {
    const double wi = w ? w[i] : 1.0;
    sw += wi;
    mx += wi * pts[i].x;
    my += wi * pts[i].y;
  }
  if (!(sw > 0))
    return false;
  mx /= sw;
  my /= sw;
  double r2 = 0;
  for (int i = 0; i < n; ++i) {
    const double wi = w ? w[i] : 1.0;
    r2 += wi * ((pts[i].x - mx) * (pts[i].x - mx) + (pts[i].y - my) * (pts[i].y - my));
  }
  r2 /= sw;
  if (!(r2 > 1e-18))
    return false;
  const double s = std::sqrt(r2 / 2.0);
  // Covariance of z = (x^2, xy, y^2, x, y) and Taubin's gradient matrix N. The upper triangle
  // of E[z z^T] is accumulated by hand (the same products and sums as Eigen's full 5x5 update,
  // in half the work: RANSAC fits a few hundred small samples per frame).
  Eigen::Matrix<double, 5, 1> mean = Eigen::Matrix<double, 5, 1>::Zero();
  double m[15] = {};
  double sxx = 0, sxy = 0, syy = 0, sx = 0, sy = 0;
  for (int i = 0; i < n; ++i) {
    const double wi = w ? w[i] : 1.0;
    const double x = (pts[i].x - mx) / s, y = (pts[i].y - my) / s;
    const double z[5] = {x * x, x * y, y * y, x, y};
    int k = 0;
    for (int r = 0; r < 5; ++r) {
      const double f = wi * z[r];
      mean(r) += f;
      for (int c = r; c < 5; ++c, ++k)
        m[k] += f * z[c];
    }
    sxx += wi * x * x;
    sxy += wi * x * y;
    syy += wi * y * y;
    sx += wi * x;
    sy += wi * y;
  }
  mean /= sw;
  Eigen::Matrix<double, 5, 5> M;
  for (int r = 0, k = 0; r < 5; ++r)
    for (int c = r; c < 5; ++c, ++k)
      M(r, c) = M(c, r) = m[k] / sw - mean(r) * mean(c);
  sxx /= sw;
  sxy /= sw;
  syy /= sw;
  sx /= sw;
  sy /= sw;
  Eigen::Matrix<double, 5, 5> N;
  N << 4 * sxx, 2 * sxy, 0, 2 * sx, 0,     //
      2 * sxy, sxx + syy, 2 * sxy, sy, sx, //
      0, 2 * sxy, 4 * syy, 0, 2 * sy,      //
      2 * sx, sy, 0, 1, 0,                 //
      0, sx, 2 * sy, 0, 1;
  Eigen::Matrix<double, 5, 1> t;
  if (!smallestGeneralizedEigenvector(M, N, t))
    return false;
  const double F = -mean.dot(t);
  Ellipse en;
  if (!conicToEllipse({t(0), t(1), t(2), t(3), t(4), F}, en))
    return false;
  out.cx = en.cx * s + mx;
  out.cy = en.cy * s + my;
  out.a = en.a * s;
  out.b = en.b * s;
  out.theta = en.theta;
  return out.valid();
}

bool fitEllipseTaubin(const std::vector<cv::Point2d> &pts, Ellipse &out) {
  return fitEllipseTaubin(pts.data(), static_cast<int>(pts.size()), nullptr, out);
}

namespace {

// Truncated squared Sampson cost of all points; *inliers (optional) counts those below t2.
double msacCost(const std::vector<cv::Point2d> &pts, const Conic &q, double t2,
                int *inliers = nullptr) {
  double cost = 0;
  int in = 0;
  for (const auto &p : pts) {
    const double d = sampsonDistance(q, p.x, p.y);
    cost += std::min(d * d, t2);
    in += d * d < t2;
  }
  if (inliers)
    *inliers = in;
  return cost;
}

// Hypotheses needed to draw one all-inlier sample of k points with probability `confidence`
// when a fraction w of the points are inliers (the standard RANSAC bound).
int hypothesesNeeded(double w, int k, double confidence) {
  const double all_in = std::pow(std::clamp(w, 0.0, 1.0), k);
  if (all_in >= 1)
    return 1;
  if (!(all_in > 0))
    return INT_MAX;
  const double need = std::ceil(std::log(1 - confidence) / std::log1p(-all_in));
  return need < INT_MAX ? std::max(1, static_cast<int>(need)) : INT_MAX;
}

// Keeps e (truncated Sampson cost c) among the p.alternatives + 1 best distinct hypotheses in
// out.alternatives (sorted by cost): a hypothesis within p.alternative_separation of a kept one
// replaces it only when it scores better; the list holds one more than asked for, the winner.
void keepDistinct(const Ellipse &e, double c, const RansacParams &p, RansacResult &out) {
  auto &alt = out.alternatives;
  auto &cost = out.alternative_cost;
  const size_t cap = static_cast<size_t>(std::max(0, p.alternatives)) + 1;
  auto near = [&p](const Ellipse &u, const Ellipse &v) {
    const double tol = p.alternative_separation * std::max(u.a, v.a);
    return std::hypot(u.cx - v.cx, u.cy - v.cy) <= tol && std::abs(u.a - v.a) <= tol &&
           std::abs(u.b - v.b) <= tol;
  };
  for (size_t i = 0; i < alt.size(); ++i)
    if (near(alt[i], e)) {
      if (!(c < cost[i]))
        return;
      alt.erase(alt.begin() + static_cast<long>(i));
      cost.erase(cost.begin() + static_cast<long>(i));
      break;
    }
  size_t at = 0;
  while (at < alt.size() && cost[at] <= c)
    ++at;
  if (at >= cap)
    return;
  alt.insert(alt.begin() + static_cast<long>(at), e);
  cost.insert(cost.begin() + static_cast<long>(at), c);
  if (alt.size() > cap) {
    alt.pop_back();
    cost.pop_back();
  }
}

// One round of ransacEllipse (below).
bool ransacRound(const std::vector<cv::Point2d> &pts, const RansacParams &p, std::mt19937 &rng,
                 RansacResult &out);

} // namespace

bool ransacEllipse(const std::vector<cv::Point2d> &pts, const RansacParams &p, std::mt19937 &rng,
                   RansacResult &out) {
  if (ransacRound(pts, p, rng, out))
    return true;
  // No hypothesis was an acceptable ellipse: rounds with larger samples (retry_sample_fraction,
  // then twice that), each drawn only while the previous one had none.
  RansacParams q = p;
  int drawn = out.hypotheses;
  for (int round = 0; round < 2 && out.valid_hypotheses == 0 && out.hypotheses > 0; ++round) {
    const double f = std::min(1.0, p.retry_sample_fraction * (round + 1));
    if (!(f > q.sample_fraction))
      break;
    q.sample_fraction = f;
    const bool ok = ransacRound(pts, q, rng, out);
    drawn += out.hypotheses;
    out.hypotheses = drawn;
    if (ok)
      return true;
  }
  return false;
}

namespace {

bool ransacRound(const std::vector<cv::Point2d> &pts, const RansacParams &p, std::mt19937 &rng,
                 RansacResult &out) {
  out.reset();
  const int n = static_cast<int>(pts.size());
  const int k =
      std::min(n, std::max(p.min_sample, static_cast<int>(std::lround(p.sample_fraction * n))));
  if (n < std::max(5, p.min_sample))
    return false;
  const double t2 = p.inlier_threshold * p.inlier_threshold;
  thread_local std::vector<cv::Point2d> sample, in; // per edge: no fresh vectors
  sample.resize(k);
  double best = 1e300;
  Ellipse bestE;
  const int min_span = std::max(k, static_cast<int>(std::ceil(p.min_span_fraction * n)));
  // Adaptive stopping: the hypothesis count follows the best hypothesis' inlier ratio so far,
  // capped by `iterations`. The samples of the skipped hypotheses are still drawn (a few
  // random numbers each), so that the caller's generator ends in the same state and the next
  // edge's hypotheses do not depend on where this one stopped.
  const bool adaptive = p.confidence > 0 && p.confidence < 1;
  const int iterations = std::max(1, p.iterations);
  int needed = iterations;
  for (int it = 0; it < iterations; ++it) {
    // A random sub-arc, sampled in k strata: spread points condition the fit, and sub-arcs
    // let some hypotheses leave out a contiguous run of outliers (band corners, highlights).
    const int span = min_span + static_cast<int>(rng() % static_cast<unsigned>(n - min_span + 1));
    const int start = static_cast<int>(rng() % static_cast<unsigned>(n - span + 1));
    for (int j = 0; j < k; ++j) {
      const int lo = start + (j * span) / k, hi = start + ((j + 1) * span) / k;
      sample[j] =
          pts[lo + (hi > lo ? static_cast<int>(rng() % static_cast<unsigned>(hi - lo)) : 0)];
    }
    if (it >= needed)
      continue;
    Ellipse e;
    ++out.hypotheses;
    if (!fitEllipseTaubin(sample.data(), k, nullptr, e) || !p.limits.accept(e))
      continue;
    ++out.valid_hypotheses;
    int inliers = 0;
    const double c = msacCost(pts, e.conic(), t2, &inliers);
    if (p.alternatives > 0)
      keepDistinct(e, c, p, out);
    if (c < best) {
      best = c;
      bestE = e;
      if (adaptive)
        needed = std::min(needed, hypothesesNeeded(double(inliers) / n, k, p.confidence));
    }
  }
  if (best >= 1e300)
    return false;
  if (!out.alternatives.empty()) { // the winner (lowest cost) heads the list
    out.alternatives.erase(out.alternatives.begin());
    out.alternative_cost.erase(out.alternative_cost.begin());
  }
  // Local optimisation: refit on the inliers while the cost drops.
  for (int lo = 0; lo < 3; ++lo) {
    const Conic q = bestE.conic();
    in.clear();
    for (const auto &pt : pts)
      if (std::abs(sampsonDistance(q, pt.x, pt.y)) < p.inlier_threshold)
        in.push_back(pt);
    Ellipse e;
    if (static_cast<int>(in.size()) < 5 || !fitEllipseTaubin(in, e) || !p.limits.accept(e))
      break;
    const double c = msacCost(pts, e.conic(), t2);
    if (!(c < best))
      break;
    best = c;
    bestE = e;
  }
  const Conic q = bestE.conic();
  out.inlier.assign(n, 0);
  int ni = 0;
  double ss = 0;
  for (int i = 0; i < n; ++i) {
    const double d = sampsonDistance(q, pts[i].x, pts[i].y);
    if (std::abs(d) < p.inlier_threshold) {
      out.inlier[i] = 1;
      ++ni;
      ss += d * d;
    }
  }
  out.ellipse = bestE;
  out.inlier_ratio = double(ni) / n;
  out.rms = ni ? std::sqrt(ss / ni) : 0;
  out.ok = ni >= 5;
  return out.ok;
}

} // namespace

void RansacResult::reset() {
  ok = false;
  ellipse = Ellipse();
  inlier_ratio = rms = 0;
  hypotheses = valid_hypotheses = 0;
  inlier.clear();
  alternatives.clear();
  alternative_cost.clear();
}

double arcCoverage(const std::vector<double> &phases, const std::vector<std::uint8_t> *use) {
  bool bins[360] = {};
  for (size_t i = 0; i < phases.size(); ++i) {
    if (use && !(*use)[i])
      continue;
    double d = phases[i] * 180.0 / CV_PI;
    d = std::fmod(d, 360.0);
    if (d < 0)
      d += 360.0;
    bins[std::min(359, static_cast<int>(d))] = true;
  }
  int covered = 0;
  for (int i = 0; i < 360; ++i)
    if (bins[i] || (bins[(i + 359) % 360] && bins[(i + 1) % 360]))
      ++covered;
  return covered / 360.0;
}

namespace {

// Scratch of refineEllipseGeometric, reused across calls of a thread (the detector calls it
// per edge and pass; fresh vectors were a measurable part of its time).
struct GeometricScratch {
  // Wi: 5 per point; the N arrays hold the Newton-weighted versions once the scale is frozen.
  std::vector<double> cs, sn, csNew, snNew, d2, d2New, tmp, Vi, ViN, gphi, Wi, WiN;
};

// Rotates the unit vector (c, s) by the angle d: exact sincos for large steps, a Taylor series
// (error < 1e-15 below 0.05 rad) for the small ones that dominate near the optimum.
inline void rotateBy(double d, double &c, double &s) {
  double cd, sd;
  if (std::abs(d) < 0.05) {
    const double d2 = d * d;
    cd = 1 - d2 * (0.5 - d2 * (1.0 / 24 - d2 * (1.0 / 720)));
    sd = d * (1 - d2 * (1.0 / 6 - d2 * (1.0 / 120 - d2 * (1.0 / 5040))));
  } else {
    cd = std::cos(d);
    sd = std::sin(d);
  }
  const double c2 = c * cd - s * sd;
  s = s * cd + c * sd;
  c = c2;
}

// Robust scale from squared residuals: 1.4826 x median |r| (MAD about zero), floored.
double madScale(const double *d2, int n, std::vector<double> &tmp, double floor) {
  tmp.assign(d2, d2 + n);
  std::nth_element(tmp.begin(), tmp.begin() + n / 2, tmp.end());
  return std::max(floor, 1.4826 * std::sqrt(tmp[n / 2]));
}

// Sums of one main pass of refineEllipseGeometric (see there): the parameter block U (and its
// Newton part UN), the gradient, the Tukey cost (in units of cut^2 / 6) and the Schur sums of
// the weights the first try uses.
struct GeometricPassSums {
  Sym5 U, UN, S;
  double gp[5] = {0, 0, 0, 0, 0}, diag[5] = {0, 0, 0, 0, 0}, r[5] = {0, 0, 0, 0, 0};
  double c0 = 0;
};

// Index of (a, b), a <= b, in Sym5's upper triangle.
constexpr int sym5Index(int a, int b) {
  return a * 5 - a * (a - 1) / 2 + (b - a);
}

__attribute__((target("avx2,fma"))) inline double hsum(__m256d v) {
  const __m128d lo = _mm256_castpd256_pd128(v), hi = _mm256_extractf128_pd(v, 1);
  const __m128d s = _mm_add_pd(lo, hi);
  return _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));
}

// Schur sums of the row W with the weight iv: S += iv W W^T, r += W gphi iv (per lane).
__attribute__((target("avx2,fma"), always_inline)) inline void
schurAddAvx2(__m256d *aS, __m256d *ar, const __m256d *W, __m256d iv, __m256d gphi) {
  const __m256d f = _mm256_mul_pd(gphi, iv);
  for (int a = 0; a < 5; ++a) {
    const __m256d fa = _mm256_mul_pd(iv, W[a]);
    for (int b = a; b < 5; ++b)
      aS[sym5Index(a, b)] = _mm256_fmadd_pd(fa, W[b], aS[sym5Index(a, b)]);
    ar[a] = _mm256_fmadd_pd(W[a], f, ar[a]);
  }
}

// The main pass of an iteration, 4 points at a time (AVX2 + FMA): the same quantities as the
// scalar loop (per-point phase weights Vi, ViN, gphi and the rows Wi, WiN, stored by component:
// W[k * n + i]) and its sums, accumulated per lane and added at the end (so they differ from the
// scalar sums by rounding only; test_ellipse_fit). Returns the number of points done (a
// multiple of 4); the caller does the rest.
__attribute__((target("avx2,fma"))) int
geometricMainPassAvx2(const cv::Point2d *pts, const double *cs, const double *sn, int n,
                      const double *xp, double c, double s, double ic2, bool frozen, bool fold,
                      double *Vi, double *ViN, double *gphiOut, double *Wi, double *WiN,
                      GeometricPassSums &out) {
  const int n4 = n & ~3;
  if (n4 == 0)
    return 0;
  const __m256d C = _mm256_set1_pd(c), S = _mm256_set1_pd(s), X0 = _mm256_set1_pd(xp[0]),
                X1 = _mm256_set1_pd(xp[1]), X2 = _mm256_set1_pd(xp[2]), X3 = _mm256_set1_pd(xp[3]),
                IC2 = _mm256_set1_pd(ic2);
  const __m256d one = _mm256_set1_pd(1.0), five = _mm256_set1_pd(5.0), wmin = _mm256_set1_pd(1e-6),
                vtiny = _mm256_set1_pd(1e-12), dtiny = _mm256_set1_pd(1e-24),
                tenth = _mm256_set1_pd(0.1), sign = _mm256_set1_pd(-0.0);
  const __m256d cx2 = _mm256_mul_pd(C, X2), sx3 = _mm256_mul_pd(S, X3), sx2 = _mm256_mul_pd(S, X2),
                cx3 = _mm256_mul_pd(C, X3);
  __m256d aU[15], aUN[15], aS[15], agp[5], ar[5], ac0 = _mm256_setzero_pd();
  for (int k = 0; k < 15; ++k)
    aU[k] = aUN[k] = aS[k] = _mm256_setzero_pd();
  for (int k = 0; k < 5; ++k)
    agp[k] = ar[k] = _mm256_setzero_pd();
  for (int i = 0; i < n4; i += 4) {
    const __m256d p01 = _mm256_loadu_pd(&pts[i].x), p23 = _mm256_loadu_pd(&pts[i + 2].x);
    const __m256d px = _mm256_permute4x64_pd(_mm256_unpacklo_pd(p01, p23), 0xD8);
    const __m256d py = _mm256_permute4x64_pd(_mm256_unpackhi_pd(p01, p23), 0xD8);
    const __m256d cp = _mm256_loadu_pd(cs + i), sp = _mm256_loadu_pd(sn + i);
    const __m256d u = _mm256_mul_pd(X2, cp), v = _mm256_mul_pd(X3, sp);
    const __m256d ex = _mm256_sub_pd(px, _mm256_fnmadd_pd(S, v, _mm256_fmadd_pd(C, u, X0)));
    const __m256d ey = _mm256_sub_pd(py, _mm256_fmadd_pd(C, v, _mm256_fmadd_pd(S, u, X1)));
    const __m256d d2 = _mm256_fmadd_pd(ex, ex, _mm256_mul_pd(ey, ey));
    const __m256d u2 = _mm256_mul_pd(d2, IC2);
    const __m256d in = _mm256_cmp_pd(u2, one, _CMP_LT_OQ);
    const __m256d t = _mm256_sub_pd(one, u2), tt = _mm256_mul_pd(t, t);
    const __m256d w = _mm256_and_pd(in, tt);
    const __m256d h =
        frozen ? _mm256_and_pd(in, _mm256_mul_pd(t, _mm256_fnmadd_pd(five, u2, one))) : w;
    ac0 = _mm256_add_pd(ac0, _mm256_sub_pd(one, _mm256_and_pd(in, _mm256_mul_pd(tt, t))));
    const __m256d ax[5] = {one, _mm256_setzero_pd(), _mm256_mul_pd(C, cp),
                           _mm256_xor_pd(_mm256_mul_pd(S, sp), sign),
                           _mm256_xor_pd(_mm256_fmadd_pd(S, u, _mm256_mul_pd(C, v)), sign)};
    const __m256d ay[5] = {_mm256_setzero_pd(), one, _mm256_mul_pd(S, cp), _mm256_mul_pd(C, sp),
                           _mm256_fmsub_pd(C, u, _mm256_mul_pd(S, v))};
    const __m256d bx = _mm256_xor_pd(_mm256_fmadd_pd(cx2, sp, _mm256_mul_pd(sx3, cp)), sign);
    const __m256d by = _mm256_fmsub_pd(cx3, cp, _mm256_mul_pd(sx2, sp));
    const __m256d wi = _mm256_max_pd(w, wmin);
    // U (addUnitPair of ax, ay with weight wi).
    aU[0] = _mm256_add_pd(aU[0], wi);
    __m256d f[5], g[5];
    for (int k = 2; k < 5; ++k) {
      f[k] = _mm256_mul_pd(wi, ax[k]);
      g[k] = _mm256_mul_pd(wi, ay[k]);
      aU[k] = _mm256_add_pd(aU[k], f[k]);
      aU[3 + k + 1] = _mm256_add_pd(aU[3 + k + 1], g[k]); // v[6], v[7], v[8]
    }
    for (int a = 2; a < 5; ++a)
      for (int b = a; b < 5; ++b)
        aU[sym5Index(a, b)] =
            _mm256_fmadd_pd(g[a], ay[b], _mm256_fmadd_pd(f[a], ax[b], aU[sym5Index(a, b)]));
    const __m256d Viv = _mm256_mul_pd(wi, _mm256_fmadd_pd(bx, bx, _mm256_mul_pd(by, by)));
    agp[0] = _mm256_fmadd_pd(w, ex, agp[0]);
    agp[1] = _mm256_fmadd_pd(w, ey, agp[1]);
    __m256d W[5];
    W[0] = _mm256_mul_pd(wi, bx);
    W[1] = _mm256_mul_pd(wi, by);
    for (int k = 2; k < 5; ++k) {
      agp[k] = _mm256_fmadd_pd(w, _mm256_fmadd_pd(ax[k], ex, _mm256_mul_pd(ay[k], ey)), agp[k]);
      W[k] = _mm256_mul_pd(wi, _mm256_fmadd_pd(ax[k], bx, _mm256_mul_pd(ay[k], by)));
    }
    for (int k = 0; k < 5; ++k)
      _mm256_storeu_pd(Wi + static_cast<size_t>(k) * n + i, W[k]);
    _mm256_storeu_pd(Vi + i, Viv);
    const __m256d gphi = _mm256_mul_pd(w, _mm256_fmadd_pd(bx, ex, _mm256_mul_pd(by, ey)));
    _mm256_storeu_pd(gphiOut + i, gphi);
    if (frozen) {
      // Newton: H = w I + (h - w) n n^T with n the unit residual direction.
      __m256d WN[5] = {W[0], W[1], W[2], W[3], W[4]};
      __m256d ViNv = Viv;
      const __m256d cond =
          _mm256_and_pd(_mm256_cmp_pd(h, w, _CMP_NEQ_UQ), _mm256_cmp_pd(d2, dtiny, _CMP_GT_OQ));
      if (_mm256_movemask_pd(cond)) {
        const __m256d ir = _mm256_div_pd(one, _mm256_sqrt_pd(_mm256_blendv_pd(one, d2, cond)));
        const __m256d nx = _mm256_and_pd(cond, _mm256_mul_pd(ex, ir));
        const __m256d ny = _mm256_and_pd(cond, _mm256_mul_pd(ey, ir));
        __m256d an[5] = {nx, ny, _mm256_setzero_pd(), _mm256_setzero_pd(), _mm256_setzero_pd()};
        for (int k = 2; k < 5; ++k)
          an[k] = _mm256_fmadd_pd(nx, ax[k], _mm256_mul_pd(ny, ay[k]));
        const __m256d nb = _mm256_fmadd_pd(nx, bx, _mm256_mul_pd(ny, by));
        const __m256d dh = _mm256_and_pd(cond, _mm256_sub_pd(h, w));
        for (int a = 0; a < 5; ++a) {
          const __m256d fa = _mm256_mul_pd(dh, an[a]);
          for (int b = a; b < 5; ++b)
            aUN[sym5Index(a, b)] = _mm256_fmadd_pd(fa, an[b], aUN[sym5Index(a, b)]);
          WN[a] = _mm256_fmadd_pd(fa, nb, WN[a]);
        }
        ViNv = _mm256_blendv_pd(Viv,
                                _mm256_max_pd(_mm256_fmadd_pd(_mm256_mul_pd(dh, nb), nb, Viv),
                                              _mm256_mul_pd(tenth, Viv)),
                                cond);
      }
      for (int k = 0; k < 5; ++k)
        _mm256_storeu_pd(WiN + static_cast<size_t>(k) * n + i, WN[k]);
      _mm256_storeu_pd(ViN + i, ViNv);
      if (fold)
        schurAddAvx2(aS, ar, WN,
                     _mm256_xor_pd(_mm256_div_pd(one, _mm256_add_pd(ViNv, vtiny)), sign), gphi);
    } else if (fold) {
      schurAddAvx2(aS, ar, W, _mm256_xor_pd(_mm256_div_pd(one, _mm256_add_pd(Viv, vtiny)), sign),
                   gphi);
    }
  }
  for (int k = 0; k < 15; ++k) {
    out.U.v[k] += hsum(aU[k]);
    out.UN.v[k] += hsum(aUN[k]);
    out.S.v[k] += hsum(aS[k]);
  }
  // v[1] is zero (ax, ay are unit rows there) and v[5] is the sum of the weights as v[0].
  out.U.v[5] = out.U.v[0];
  out.diag[0] += out.U.v[0];
  out.diag[1] += out.U.v[0];
  out.diag[2] += out.U.v[9];
  out.diag[3] += out.U.v[12];
  out.diag[4] += out.U.v[14];
  for (int k = 0; k < 5; ++k) {
    out.gp[k] += hsum(agp[k]);
    out.r[k] += hsum(ar[k]);
  }
  out.c0 += hsum(ac0);
  return n4;
}

// The trial pass of a try with the folded elimination, 4 points at a time (AVX2 + FMA): the
// phases rotated by their eliminated steps (rotateBy; a group with a step >= 0.05 rad computes
// its rotations lane by lane) and the trial cost at xn. Returns the number of points done (a
// multiple of 4), their cost sum (in units of cut^2 / 6) in c1.
__attribute__((target("avx2,fma"))) int
geometricTrialPassAvx2(const cv::Point2d *pts, const double *cs, const double *sn, int n,
                       const double *W, const double *V, const double *gphi, const double *dx,
                       double il, const double *xn, double cn, double snn, double ic2,
                       double *csNew, double *snNew, double *d2New, double &c1) {
  const int n4 = n & ~3;
  const __m256d one = _mm256_set1_pd(1.0), IL = _mm256_set1_pd(il), vtiny = _mm256_set1_pd(1e-12),
                small = _mm256_set1_pd(0.05),
                absMask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffffLL));
  const __m256d D0 = _mm256_set1_pd(dx[0]), D1 = _mm256_set1_pd(dx[1]), D2 = _mm256_set1_pd(dx[2]),
                D3 = _mm256_set1_pd(dx[3]), D4 = _mm256_set1_pd(dx[4]);
  const __m256d N0 = _mm256_set1_pd(xn[0]), N1 = _mm256_set1_pd(xn[1]), N2 = _mm256_set1_pd(xn[2]),
                N3 = _mm256_set1_pd(xn[3]), CN = _mm256_set1_pd(cn), SN = _mm256_set1_pd(snn),
                IC2 = _mm256_set1_pd(ic2);
  __m256d acc = _mm256_setzero_pd();
  for (int i = 0; i < n4; i += 4) {
    __m256d wd = _mm256_mul_pd(_mm256_loadu_pd(W + i), D0);
    wd = _mm256_fmadd_pd(_mm256_loadu_pd(W + static_cast<size_t>(n) + i), D1, wd);
    wd = _mm256_fmadd_pd(_mm256_loadu_pd(W + 2 * static_cast<size_t>(n) + i), D2, wd);
    wd = _mm256_fmadd_pd(_mm256_loadu_pd(W + 3 * static_cast<size_t>(n) + i), D3, wd);
    wd = _mm256_fmadd_pd(_mm256_loadu_pd(W + 4 * static_cast<size_t>(n) + i), D4, wd);
    const __m256d d = _mm256_div_pd(_mm256_mul_pd(_mm256_sub_pd(_mm256_loadu_pd(gphi + i), wd), IL),
                                    _mm256_add_pd(_mm256_loadu_pd(V + i), vtiny));
    __m256d cd, sd;
    if (_mm256_movemask_pd(_mm256_cmp_pd(_mm256_and_pd(d, absMask), small, _CMP_LT_OQ)) == 0xF) {
      // rotateBy's Taylor series.
      const __m256d q = _mm256_mul_pd(d, d);
      cd = _mm256_fnmadd_pd(
          q,
          _mm256_fnmadd_pd(q,
                           _mm256_fnmadd_pd(q, _mm256_set1_pd(1.0 / 720), _mm256_set1_pd(1.0 / 24)),
                           _mm256_set1_pd(0.5)),
          one);
      sd = _mm256_mul_pd(
          d, _mm256_fnmadd_pd(q,
                              _mm256_fnmadd_pd(q,
                                               _mm256_fnmadd_pd(q, _mm256_set1_pd(1.0 / 5040),
                                                                _mm256_set1_pd(1.0 / 120)),
                                               _mm256_set1_pd(1.0 / 6)),
                              one));
    } else {
      alignas(32) double dd[4], c4[4], s4[4];
      _mm256_store_pd(dd, d);
      for (int j = 0; j < 4; ++j) {
        c4[j] = 1;
        s4[j] = 0;
        rotateBy(dd[j], c4[j], s4[j]);
      }
      cd = _mm256_load_pd(c4);
      sd = _mm256_load_pd(s4);
    }
    const __m256d cp = _mm256_loadu_pd(cs + i), sp = _mm256_loadu_pd(sn + i);
    const __m256d c2 = _mm256_fmsub_pd(cp, cd, _mm256_mul_pd(sp, sd));
    const __m256d s2 = _mm256_fmadd_pd(sp, cd, _mm256_mul_pd(cp, sd));
    _mm256_storeu_pd(csNew + i, c2);
    _mm256_storeu_pd(snNew + i, s2);
    const __m256d p01 = _mm256_loadu_pd(&pts[i].x), p23 = _mm256_loadu_pd(&pts[i + 2].x);
    const __m256d px = _mm256_permute4x64_pd(_mm256_unpacklo_pd(p01, p23), 0xD8);
    const __m256d py = _mm256_permute4x64_pd(_mm256_unpackhi_pd(p01, p23), 0xD8);
    const __m256d u = _mm256_mul_pd(N2, c2), v = _mm256_mul_pd(N3, s2);
    const __m256d ex = _mm256_sub_pd(px, _mm256_fnmadd_pd(SN, v, _mm256_fmadd_pd(CN, u, N0)));
    const __m256d ey = _mm256_sub_pd(py, _mm256_fmadd_pd(CN, v, _mm256_fmadd_pd(SN, u, N1)));
    const __m256d e2 = _mm256_fmadd_pd(ex, ex, _mm256_mul_pd(ey, ey));
    _mm256_storeu_pd(d2New + i, e2);
    const __m256d u2 = _mm256_mul_pd(e2, IC2);
    const __m256d t = _mm256_sub_pd(one, u2);
    acc = _mm256_add_pd(acc,
                        _mm256_sub_pd(one, _mm256_and_pd(_mm256_cmp_pd(u2, one, _CMP_LT_OQ),
                                                         _mm256_mul_pd(_mm256_mul_pd(t, t), t))));
  }
  c1 += hsum(acc);
  return n4;
}

} // namespace

// Bound on C in |next Newton step| ~ C |step|^2 (px^-1), for the quadratic stop below.
constexpr double kQuadraticStopPerPx = 1000;

// Why this form: re-estimating the Tukey scale every iteration (the former IRLS) never settled
// (3 in 4 detector calls stopped at the iteration cap of 12 with the scale still moving), so the
// result depended on the start, the iteration count and the point set. Now, as in the band fit:
// the scale follows the residuals only while it shrinks by > 10 %, then it is frozen and the fit
// is Levenberg-Marquardt on that Tukey cost (a step is taken only when the cost drops) with the
// Newton weights rho'' across the curve and psi(r)/r along it (quadratic convergence near the
// minimum; IRLS weights for a step where the Newton system is indefinite). Re-estimating the
// scale at the optimum until it is self-consistent was tried: a 1-3 % smaller scale turned
// converged half-arc fits into slow slides along the half arc's flat valley (6 of 96 at a cap
// of 30), so the frozen scale is the fit's (reported in GeometricResult::sigma).
bool refineEllipseGeometric(const std::vector<cv::Point2d> &pts, const Ellipse &init,
                            const GeometricParams &p, GeometricResult &out) {
  out.ok = out.converged = false;
  out.rms = out.inlier_ratio = out.arc_fraction = 0;
  out.iterations = 0;
  const int n = static_cast<int>(pts.size());
  if (n < 6 || !init.valid())
    return false;
  thread_local GeometricScratch G;
  const bool simd = p.simd && !p.reference && cpuHasAvx2Fma();
  G.cs.resize(n);
  G.sn.resize(n);
  G.csNew.resize(n);
  G.snNew.resize(n);
  G.d2.resize(n);
  G.d2New.resize(n);
  G.Vi.resize(n);
  G.gphi.resize(n);
  G.ViN.resize(n);
  G.Wi.resize(5 * static_cast<size_t>(n));
  G.WiN.resize(5 * static_cast<size_t>(n));
  // Start at the foot points on the initial ellipse (their phases as unit vectors directly).
  const EllipseDistance initDistance(init);
  initDistance.many(pts.data(), n, G.d2.data(), G.cs.data(), G.sn.data(), p.simd);
  // Parameters (cx, cy, a, b, theta).
  Eigen::Matrix<double, 5, 1> x;
  x << init.cx, init.cy, init.a, init.b, init.theta;
  // Squared distances at the parameters q and the phases (cs, sn) into d2; returns the Tukey
  // cost at cut (sum of rho, rho(r) = cut^2/6 (1 - (1 - (r/cut)^2)^3), constant beyond cut).
  auto costAt = [&](const Eigen::Matrix<double, 5, 1> &q, const double *cs, const double *sn,
                    double *d2, double cut) {
    const double c = std::cos(q(4)), s = std::sin(q(4)), ic2 = 1.0 / (cut * cut);
    double sum = 0;
    for (int i = 0; i < n; ++i) {
      const double u = q(2) * cs[i], v = q(3) * sn[i];
      const double ex = pts[i].x - (q(0) + c * u - s * v), ey = pts[i].y - (q(1) + s * u + c * v);
      d2[i] = ex * ex + ey * ey;
      const double u2 = d2[i] * ic2;
      if (u2 < 1) {
        const double t = 1 - u2;
        sum += 1 - t * t * t;
      } else {
        sum += 1;
      }
    }
    return sum * (cut * cut / 6);
  };
  double lambda = 1e-3, sigma = p.fixed_sigma > 0 ? p.fixed_sigma : 1e30;
  bool frozen = p.fixed_sigma > 0;
  costAt(x, G.cs.data(), G.sn.data(), G.d2.data(), 1.0);
  int it = 0;
  for (; it < p.iterations; ++it) {
    if (!frozen) {
      const double s2 = madScale(G.d2.data(), n, G.tmp, p.min_sigma);
      frozen = s2 > 0.9 * sigma || s2 <= p.min_sigma;
      sigma = std::min(sigma, s2);
    }
    const double cut = p.tukey_c * sigma, ic2 = 1.0 / (cut * cut);
    const double c = std::cos(x(4)), s = std::sin(x(4));
    Sym5 U, UN;
    Eigen::Matrix<double, 5, 1> gp = Eigen::Matrix<double, 5, 1>::Zero();
    double diag[5] = {0, 0, 0, 0, 0}; // IRLS diagonal, scales the Marquardt damping
    double c0 = 0;
    // The phases are eliminated by the Schur complement S = U - sum_i W_i W_i^T / V_i(lambda),
    // rhs = g - sum_i W_i gphi_i / V_i(lambda). With V_i(lambda) = (1 + lambda) V_i both sums are
    // 1 / (1 + lambda) times lambda-free sums (schur), accumulated here in the same pass for the
    // weights the first try uses (Newton once frozen); the other weights' sums are formed only
    // when a try needs them. The reference (GeometricParams::reference) eliminates per try.
    struct SchurSums {
      Sym5 S;
      double r[5] = {0, 0, 0, 0, 0};
      bool have = false;
      void add(const double *W, double iv, double gphi) {
        S.addOuter(W, iv);
        const double f = gphi * iv;
        for (int k = 0; k < 5; ++k)
          r[k] += W[k] * f;
      }
    } schur[2]; // [0] IRLS weights, [1] Newton weights
    const bool fold = !p.reference;
    SchurSums &first = schur[frozen ? 1 : 0];
    first.have = fold;
    // The rows W_i are stored by component (W[k * n + i]), for the 4-wide passes.
    auto row = [n](const double *W, int i, double *out5) {
      for (int k = 0; k < 5; ++k)
        out5[k] = W[static_cast<size_t>(k) * n + i];
    };
    int i0 = 0;
    if (simd) {
      GeometricPassSums ps;
      const double xp[5] = {x(0), x(1), x(2), x(3), x(4)};
      i0 = geometricMainPassAvx2(pts.data(), G.cs.data(), G.sn.data(), n, xp, c, s, ic2, frozen,
                                 fold, G.Vi.data(), G.ViN.data(), G.gphi.data(), G.Wi.data(),
                                 G.WiN.data(), ps);
      U = ps.U;
      UN = ps.UN;
      for (int k = 0; k < 5; ++k) {
        gp(k) = ps.gp[k];
        diag[k] = ps.diag[k];
        first.r[k] = ps.r[k];
      }
      first.S = ps.S;
      c0 = ps.c0;
    }
    for (int i = i0; i < n; ++i) {
      const double cp = G.cs[i], sp = G.sn[i];
      const double u = x(2) * cp, v = x(3) * sp;
      const double ex = pts[i].x - (x(0) + c * u - s * v), ey = pts[i].y - (x(1) + s * u + c * v);
      const double d2 = ex * ex + ey * ey, u2 = d2 * ic2;
      // Gradient weight w = psi(r)/r and, once frozen, curvature rho''(r) across the curve.
      double w = 0, h = 0;
      if (u2 < 1) {
        const double t = 1 - u2;
        w = t * t;
        h = frozen ? t * (1 - 5 * u2) : w;
        c0 += 1 - t * t * t;
      } else {
        c0 += 1;
      }
      // d model / d params: rows ax (x) and ay (y); d model / d phi: (bx, by).
      // ax = (1, 0, ...) and ay = (0, 1, ...): their products with the constant entries are
      // written out below (the same values as the full products, about half the work).
      const double ax[5] = {1, 0, c * cp, -s * sp, -s * u - c * v};
      const double ay[5] = {0, 1, s * cp, c * sp, c * u - s * v};
      const double bx = -c * x(2) * sp - s * x(3) * cp, by = -s * x(2) * sp + c * x(3) * cp;
      const double wi = std::max(w, 1e-6); // keep every phase well-posed
      U.addUnitPair(ax, ay, wi);
      double Wi[5];
      double Vi = wi * (bx * bx + by * by);
      gp(0) += w * ex;
      gp(1) += w * ey;
      Wi[0] = wi * bx;
      Wi[1] = wi * by;
      diag[0] += wi;
      diag[1] += wi;
      for (int k = 2; k < 5; ++k) {
        gp(k) += w * (ax[k] * ex + ay[k] * ey);
        Wi[k] = wi * (ax[k] * bx + ay[k] * by);
        diag[k] += wi * (ax[k] * ax[k] + ay[k] * ay[k]);
      }
      G.Vi[i] = Vi;
      const double gphi = w * (bx * ex + by * ey);
      G.gphi[i] = gphi;
      if (frozen) {
        // Newton: H = w I + (h - w) n n^T with n the unit residual direction.
        double WiN[5];
        for (int k = 0; k < 5; ++k)
          WiN[k] = Wi[k];
        G.ViN[i] = Vi;
        if (h != w && d2 > 1e-24) {
          const double ir = 1.0 / std::sqrt(d2), nx = ex * ir, ny = ey * ir;
          double an[5] = {nx, ny, 0, 0, 0};
          for (int k = 2; k < 5; ++k)
            an[k] = nx * ax[k] + ny * ay[k];
          const double nb = nx * bx + ny * by, dh = h - w;
          UN.addOuter(an, dh);
          for (int k = 0; k < 5; ++k)
            WiN[k] += dh * an[k] * nb;
          G.ViN[i] = std::max(Vi + dh * nb * nb, 0.1 * Vi);
        }
        for (int k = 0; k < 5; ++k)
          G.WiN[static_cast<size_t>(k) * n + i] = WiN[k];
        if (fold)
          first.add(WiN, -1.0 / (G.ViN[i] + 1e-12), gphi);
      } else if (fold) {
        first.add(Wi, -1.0 / (Vi + 1e-12), gphi);
      }
      for (int k = 0; k < 5; ++k)
        G.Wi[static_cast<size_t>(k) * n + i] = Wi[k];
    }
    c0 *= cut * cut / 6;
    bool improved = false, converged = false;
    // Newton weights once frozen; where they make the system indefinite (many points in
    // Tukey's redescending zone, far from the minimum) the IRLS weights, whose step is a
    // majorise-minimise step of the same cost, for this iteration.
    bool newton = frozen;
    for (int tries = 0; tries < 8 && !improved; ++tries) {
      const double *WiA = newton ? G.WiN.data() : G.Wi.data();
      const double *ViA = newton ? G.ViN.data() : G.Vi.data();
      Sym5 Ss = U;
      if (newton)
        Ss.add(UN);
      Eigen::Matrix<double, 5, 1> rhs = gp;
      for (int k = 0; k < 5; ++k)
        Ss.v[k * 5 - k * (k - 1) / 2] += lambda * std::max(diag[k], 1e-9);
      const double il = 1.0 / (1 + lambda);
      if (fold) {
        SchurSums &sums = schur[newton ? 1 : 0];
        if (!sums.have) {
          for (int i = 0; i < n; ++i) {
            double Wi[5];
            row(WiA, i, Wi);
            sums.add(Wi, -1.0 / (ViA[i] + 1e-12), G.gphi[i]);
          }
          sums.have = true;
        }
        for (int k = 0; k < 15; ++k)
          Ss.v[k] += il * sums.S.v[k];
        for (int k = 0; k < 5; ++k)
          rhs(k) += il * sums.r[k];
      } else {
        for (int i = 0; i < n; ++i) {
          const double iv = 1.0 / (ViA[i] * (1 + lambda) + 1e-12);
          double Wi[5];
          row(WiA, i, Wi);
          Ss.addOuter(Wi, -iv);
          for (int k = 0; k < 5; ++k)
            rhs(k) -= Wi[k] * (G.gphi[i] * iv);
        }
      }
      const Eigen::Matrix<double, 5, 5> S = Ss.full();
      const Eigen::LDLT<Eigen::Matrix<double, 5, 5>> ldlt(S);
      const Eigen::Matrix<double, 5, 1> dx = ldlt.solve(rhs);
      if (!ldlt.isPositive() || !dx.allFinite()) {
        if (newton)
          newton = false;
        else
          lambda = std::max(lambda * 10, 1e-6);
        continue;
      }
      // Trial phases (as unit vectors rotated by the phase step) and, in the same pass, the
      // trial cost (costAt's arithmetic).
      const Eigen::Matrix<double, 5, 1> xn = x + dx;
      const bool positive = xn(2) > 0 && xn(3) > 0;
      const double cn = std::cos(xn(4)), sn = std::sin(xn(4));
      double c1 = 0;
      int j0 = 0;
      if (simd && fold && positive) {
        const double dxp[5] = {dx(0), dx(1), dx(2), dx(3), dx(4)};
        const double xnp[5] = {xn(0), xn(1), xn(2), xn(3), xn(4)};
        j0 = geometricTrialPassAvx2(pts.data(), G.cs.data(), G.sn.data(), n, WiA, ViA,
                                    G.gphi.data(), dxp, il, xnp, cn, sn, ic2, G.csNew.data(),
                                    G.snNew.data(), G.d2New.data(), c1);
      }
      for (int i = j0; i < n; ++i) {
        double Wi[5];
        row(WiA, i, Wi);
        double wd = 0;
        for (int k = 0; k < 5; ++k)
          wd += Wi[k] * dx(k);
        double cp = G.cs[i], sp = G.sn[i];
        const double dphi = fold ? (G.gphi[i] - wd) * il / (ViA[i] + 1e-12)
                                 : (G.gphi[i] - wd) / (ViA[i] * (1 + lambda) + 1e-12);
        rotateBy(dphi, cp, sp);
        G.csNew[i] = cp;
        G.snNew[i] = sp;
        if (fold && positive) {
          const double u = xn(2) * cp, v = xn(3) * sp;
          const double ex = pts[i].x - (xn(0) + cn * u - sn * v),
                       ey = pts[i].y - (xn(1) + sn * u + cn * v);
          const double e2 = ex * ex + ey * ey;
          G.d2New[i] = e2;
          const double u2 = e2 * ic2;
          if (u2 < 1) {
            const double t = 1 - u2;
            c1 += 1 - t * t * t;
          } else {
            c1 += 1;
          }
        }
      }
      if (positive) {
        if (fold)
          c1 *= cut * cut / 6;
        else
          c1 = costAt(xn, G.csNew.data(), G.snNew.data(), G.d2New.data(), cut);
      }
      if (positive && c1 <= c0) {
        x = xn;
        G.cs.swap(G.csNew);
        G.sn.swap(G.snNew);
        G.d2.swap(G.d2New);
        lambda = std::max(1e-9, lambda * 0.3);
        improved = true;
        // Converged (scale frozen) when the step moves the ellipse by less than stop_step_px
        // (1e-5 px: far below the 0.1 px goal of full arcs) or the cost stalls.
        // A Newton step converges quadratically: the next step is ~C step^2 with C up to ~90
        // px^-1 measured on the benchmark's edges, so a Newton step below
        // sqrt(stop_step_px / 1000 px^-1) leaves less than stop_step_px (speed7: saves the
        // iteration that only confirmed it).
        const double moved =
            std::max(dx.head<4>().cwiseAbs().maxCoeff(), std::abs(dx(4)) * std::max(x(2), x(3)));
        converged = frozen && (moved < p.stop_step_px ||
                               (newton && moved * moved * kQuadraticStopPerPx < p.stop_step_px) ||
                               c1 > (1 - 1e-10) * c0);
      } else if (newton) {
        newton = false; // the IRLS step at the same damping first
      } else {
        lambda = std::max(lambda * 10, 1e-6);
      }
    }
    if (!improved) {
      if (!frozen) {
        frozen = true; // no descent at this scale: settle at it
        continue;
      }
      converged = true; // no descent at the frozen scale: at its minimum
    }
    if (converged) {
      out.converged = true;
      ++it;
      break;
    }
  }
  out.iterations = std::min(it, p.iterations);
  out.sigma = sigma;
  Ellipse e;
  e.cx = x(0);
  e.cy = x(1);
  e.a = x(2);
  e.b = x(3);
  e.theta = x(4);
  e = e.normalised();
  if (!p.limits.accept(e))
    return false;
  out.ellipse = e;
  out.residual.resize(n);
  out.phase.resize(n);
  thread_local std::vector<std::uint8_t> use;
  use.assign(n, 0);
  int ni = 0;
  double ss = 0;
  const EllipseDistance distance(e);
  distance.many(pts.data(), n, out.residual.data(), G.csNew.data(), G.snNew.data(), p.simd);
  for (int i = 0; i < n; ++i) {
    out.phase[i] = std::atan2(G.snNew[i], G.csNew[i]);
    if (std::abs(out.residual[i]) < p.inlier_threshold) {
      use[i] = 1;
      ++ni;
      ss += out.residual[i] * out.residual[i];
    }
  }
  out.inlier_ratio = double(ni) / n;
  out.rms = ni ? std::sqrt(ss / ni) : 0;
  out.arc_fraction = arcCoverage(out.phase, &use);
  out.ok = ni >= 6;
  return out.ok;
}

} // namespace ring
} // namespace sf

#pragma GCC diagnostic pop
