#include "ring/center_covariance.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/core/eigen.hpp>

#include "ring/circle_pose.h"

namespace sf {
namespace ring {

namespace {

// Up to 9 parameters: centre, normal, half-bend, bend asymmetry (the band fit's own).
using Mat9 = Eigen::Matrix<double, 9, 9>;
using Vec9 = Eigen::Matrix<double, 9, 1>;

bool edgeConic(const BandModel &m, const CameraModel &cam, double R, double w, int side, Conic &q,
               Ellipse *e = nullptr) {
  cv::Vec3d c, n;
  bandEdgeCircle(m, w, side, c, n);
  Ellipse el;
  if (!projectCircle(cam, c, n, R, el))
    return false;
  q = el.conic();
  if (e)
    *e = el;
  return true;
}

// Ellipse as centre and shape matrix M ((x - c)^T M (x - c) = 1): regular for circles too,
// where the axis angle is undefined.
struct ShapeParams {
  double v[5]; // cx, cy, M11, M12, M22
};

ShapeParams shapeOf(const Ellipse &e) {
  const Conic q = e.conic();
  return {{e.cx, e.cy, q[0], 0.5 * q[1], q[2]}};
}

Conic conicOf(const ShapeParams &s) {
  const double cx = s.v[0], cy = s.v[1], a = s.v[2], b = s.v[3], c = s.v[4];
  return {a,
          2 * b,
          c,
          -2 * (a * cx + b * cy),
          -2 * (b * cx + c * cy),
          a * cx * cx + 2 * b * cx * cy + c * cy * cy - 1.0};
}

// Derivatives of the Sampson distance v / |grad| of (x, y) with respect to the six conic
// coefficients: the Jacobian of a point's distance is then this times the conic's derivative,
// which is differenced once per edge, not per point.
inline void sampsonGradient(const Conic &q, double x, double y, double d[6]) {
  const double v = q[0] * x * x + q[1] * x * y + q[2] * y * y + q[3] * x + q[4] * y + q[5];
  const double gx = 2 * q[0] * x + q[1] * y + q[3];
  const double gy = q[1] * x + 2 * q[2] * y + q[4];
  const double g2 = gx * gx + gy * gy;
  if (!(g2 > 0)) {
    for (int c = 0; c < 6; ++c)
      d[c] = 0;
    return;
  }
  const double ig = 1.0 / std::sqrt(g2), k = v * ig / g2;
  d[0] = x * x * ig - k * gx * 2 * x;
  d[1] = x * y * ig - k * (gx * y + gy * x);
  d[2] = y * y * ig - k * gy * 2 * y;
  d[3] = x * ig - k * gx;
  d[4] = y * ig - k * gy;
  d[5] = ig;
}

double medianAbs(std::vector<double> &v) {
  if (v.empty())
    return 0;
  const size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + h, v.end());
  return v[h];
}

// The result from its two parts (mm^2) and the fit's residual statistics.
void fillResult(const Eigen::Matrix3d &noise, const Eigen::Matrix3d &systematic,
                const CovarianceParams &cp, double sigma, double tau, int points,
                CenterCovariance &out) {
  cv::eigen2cv(noise, out.noise);
  cv::eigen2cv(systematic, out.systematic);
  out.cov = cp.calibration * (out.noise + out.systematic);
  out.sigma_px = sigma;
  out.tau = tau;
  out.points = points;
}

} // namespace

// Per edge: J^T W J and the sums of w J over the weighted points, with NP (5 or 7) known at
// compile time (speed: unrolled, no Jacobian stored; the same sums in the same order as a
// loop over a stored Jacobian). Per edge because the bend asymmetry's columns are the
// half-bend's times the edge's side (the caller assembles the 9-parameter system from them).
template <int NP>
void CenterCovarianceEstimator::accumulateNormal(const std::vector<Pt> &pts, const Conic qs[2],
                                                 const int side[2], const double dq[2][7][6],
                                                 Eigen::Matrix<double, 7, 7> A[2],
                                                 Eigen::Matrix<double, 7, 1> g[2]) {
  double a[2][NP][NP] = {}, ge[2][NP] = {};
  for (const Pt &p : pts) {
    if (p.w <= 0)
      continue;
    const int s = side[p.edge];
    double ds[6], J[NP];
    sampsonGradient(qs[s], p.x, p.y, ds);
    for (int j = 0; j < NP; ++j) {
      double v = 0;
      for (int c = 0; c < 6; ++c)
        v += ds[c] * dq[s][j][c];
      J[j] = v;
    }
    for (int i = 0; i < NP; ++i) {
      ge[p.edge][i] += p.w * J[i];
      for (int k = i; k < NP; ++k)
        a[p.edge][i][k] += p.w * J[i] * J[k];
    }
  }
  for (int e = 0; e < 2; ++e)
    for (int i = 0; i < NP; ++i) {
      g[e](i) = ge[e][i];
      for (int k = i; k < NP; ++k)
        A[e](i, k) = A[e](k, i) = a[e][i][k];
    }
}

bool CenterCovarianceEstimator::weigh(const BandFitParams &fp, int np, int max_lag) {
  const int n = static_cast<int>(pts_.size());
  if (n < np + 6)
    return false;
  scratch_.resize(n);
  // Residuals in the fit's weighted units (sqrt(p) r; p = 1 without contrast weights).
  for (int i = 0; i < n; ++i)
    scratch_[i] = std::abs(pts_[i].r) * std::sqrt(pts_[i].p);
  const double mad = 1.4826 * medianAbs(scratch_);
  // The fit's weights: Tukey at its (floored) scale, times the point's own weight.
  const double cut = fp.tukey_c * std::max(fp.min_sigma_px, mad);
  int inl = 0;
  for (auto &p : pts_) {
    const double u = p.r * std::sqrt(p.p) / cut;
    p.w = std::abs(u) < 1 ? p.p * (1 - u * u) * (1 - u * u) : 0.0;
    inl += p.w > 0;
  }
  if (inl < np + 6)
    return false;
  sigma_ = mad * std::sqrt(static_cast<double>(n) / (n - np));
  // tau per edge from the inliers' residual autocorrelation along the edge (points in edge
  // order), summed up to the first non-positive lag; weighted by the edge's inliers.
  double tauSum = 0;
  int tauN = 0;
  for (int e = 0; e < 2; ++e) {
    scratch_.clear();
    for (const auto &p : pts_)
      if (p.edge == e && p.w > 0)
        scratch_.push_back(p.r * std::sqrt(p.p));
    const int m = static_cast<int>(scratch_.size());
    if (m < 8)
      continue;
    double mean = 0;
    for (double r : scratch_)
      mean += r;
    mean /= m;
    double c0 = 0;
    for (double &r : scratch_) {
      r -= mean;
      c0 += r * r;
    }
    double t = 1;
    if (c0 > 0) {
      const int L = std::min(m / 4, max_lag);
      for (int k = 1; k <= L; ++k) {
        double ck = 0;
        for (int i = 0; i + k < m; ++i)
          ck += scratch_[i] * scratch_[i + k];
        // normalised per pair, so that a short sequence is not shrunk towards 0
        const double rho = (ck / (m - k)) / (c0 / m);
        if (!(rho > 0))
          break;
        t += 2 * rho;
      }
    }
    tauSum += t * m;
    tauN += m;
  }
  tau_ = tauN > 0 ? std::max(1.0, tauSum / tauN) : 1.0;
  return true;
}

bool CenterCovarianceEstimator::bandFit(const std::vector<cv::Point2d> *pts[2],
                                        const CameraModel &cam, double R, double w,
                                        const BandFitResult &fit, const BandFitParams &fp,
                                        const CovarianceParams &cp, CenterCovariance &out,
                                        const std::vector<float> *const contrast[2]) {
  out = CenterCovariance();
  if (!cp.enabled || !fit.ok || !cam.valid)
    return false;
  const BandModel &m = fit.model;
  bool have[2];
  for (int k = 0; k < 2; ++k)
    have[k] = pts[k] && pts[k]->size() >= 6;
  if (!have[0] && !have[1])
    return false;
  // Which fitted edge circle each edge's points lie on.
  Conic qs[2];
  Ellipse es[2];
  if (!edgeConic(m, cam, R, w, -1, qs[0], &es[0]) || !edgeConic(m, cam, R, w, 1, qs[1], &es[1]))
    return false;
  double med[2][2] = {{0, 0}, {0, 0}};
  for (int k = 0; k < 2; ++k) {
    if (!have[k])
      continue;
    const std::vector<cv::Point2d> &P = *pts[k];
    for (int s = 0; s < 2; ++s) {
      scratch_.clear();
      const size_t n = P.size(), use = std::min<size_t>(n, 24);
      for (size_t i = 0; i < use; ++i) {
        const cv::Point2d &p = P[(i * n) / use];
        scratch_.push_back(std::abs(sampsonDistance(qs[s], p.x, p.y)));
      }
      med[k][s] = medianAbs(scratch_);
    }
  }
  int side[2]; // index into qs: 0 = side -1, 1 = side +1
  if (have[0] && have[1]) {
    const bool straight = med[0][0] + med[1][1] <= med[0][1] + med[1][0];
    side[0] = straight ? 0 : 1;
    side[1] = 1 - side[0];
  } else {
    for (int k = 0; k < 2; ++k)
      side[k] = med[k][0] <= med[k][1] ? 0 : 1;
  }
  const bool two = have[0] && have[1];
  // The fit's parameters: 9 with the bend asymmetry (its uncertainty moves the normal and so the
  // centre; leaving it out made the covariance too small once its prior is loose), 7, or 5.
  const int np = !(two && fp.bend_prior_rad > 0) ? 5 : fp.bend_asym_prior_rad > 0 ? 9 : 7;
  const int npe = std::min(np, 7); // per-edge parameters (the asymmetry is +-1 x the half-bend)

  // The fit's points: each edge evenly thinned to max_points_per_edge, as the fit does.
  pts_.clear();
  for (int k = 0; k < 2; ++k) {
    if (!have[k])
      continue;
    const std::vector<cv::Point2d> &P = *pts[k];
    const size_t n = P.size();
    const size_t use = std::min(n, static_cast<size_t>(std::max(8, fp.max_points_per_edge)));
    for (size_t i = 0; i < use; ++i) {
      const cv::Point2d &p = P[(i * n) / use];
      pts_.push_back({p.x, p.y, orthogonalDistance(es[side[k]], p), 0.0, k});
    }
  }
  bandPointWeights(pts, have, contrast, fp, prec_);
  if (prec_.size() != pts_.size())
    return false;
  for (size_t i = 0; i < pts_.size(); ++i)
    pts_[i].p = prec_[i];
  if (!weigh(fp, np, cp.max_lag))
    return false;
  const int n = static_cast<int>(pts_.size());

  // Jacobian of the points' distances: the Sampson distance (first-order orthogonal distance,
  // the same derivative at the curve) differentiated analytically in the conic, times the
  // projected edge conics' derivatives (central differences, per edge).
  double dq[2][7][6];
  for (int j = 0; j < npe; ++j) {
    const double h = j < 3 ? 1e-3 : 1e-5;      // mm, rad
    double d[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}; // applyBandStep reads np of them
    d[j] = h;
    const BandModel mp = applyBandStep(m, d, np);
    d[j] = -h;
    const BandModel mm = applyBandStep(m, d, np);
    for (int s = 0; s < 2; ++s) {
      Conic qp, qm;
      if (!edgeConic(mp, cam, R, w, s == 0 ? -1 : 1, qp) ||
          !edgeConic(mm, cam, R, w, s == 0 ? -1 : 1, qm))
        return false;
      for (int c = 0; c < 6; ++c)
        dq[s][j][c] = (qp[c] - qm[c]) / (2 * h);
    }
  }
  Eigen::Matrix<double, 7, 7> Ae[2] = {Eigen::Matrix<double, 7, 7>::Zero(),
                                       Eigen::Matrix<double, 7, 7>::Zero()};
  Eigen::Matrix<double, 7, 1> ge[2] = {Eigen::Matrix<double, 7, 1>::Zero(),
                                       Eigen::Matrix<double, 7, 1>::Zero()};
  if (npe == 7)
    accumulateNormal<7>(pts_, qs, side, dq, Ae, ge);
  else
    accumulateNormal<5>(pts_, qs, side, dq, Ae, ge);
  // The full system: the asymmetry's columns are sgn_k x the half-bend's for edge k (its bend
  // vector is half_bend + sgn_k bend_asym, sgn_k the edge's side, -1 or +1).
  Mat9 A = Mat9::Zero();
  Vec9 g[2] = {Vec9::Zero(), Vec9::Zero()}; // per edge: sum w J (response to an edge offset)
  for (int k = 0; k < 2; ++k) {
    const double sg = side[k] == 0 ? -1.0 : 1.0;
    // J9 = M J7 per point, so this edge adds M A7 M^T.
    Eigen::Matrix<double, 9, 7> M = Eigen::Matrix<double, 9, 7>::Zero();
    M.topLeftCorner<7, 7>().setIdentity();
    if (np == 9) {
      M(7, 5) = sg;
      M(8, 6) = sg;
    }
    A += M * Ae[k] * M.transpose();
    g[k] = M * ge[k];
  }
  if (np >= 7) {
    // The priors as the fit counts them: bend_prior_weight points at the fit's scale.
    const double sfit = std::max(fp.min_sigma_px, sigma_);
    const double pw =
        fp.bend_prior_weight * (sfit / fp.bend_prior_rad) * (sfit / fp.bend_prior_rad);
    A(5, 5) += pw;
    A(6, 6) += pw;
    if (np == 9) {
      const double pa =
          fp.bend_prior_weight * (sfit / fp.bend_asym_prior_rad) * (sfit / fp.bend_asym_prior_rad);
      A(7, 7) += pa;
      A(8, 8) += pa;
    }
  }
  for (int k = np; k < 9; ++k)
    A(k, k) = 1.0; // a fixed bend or asymmetry: not a parameter
  const Eigen::LDLT<Mat9> ldlt(A);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive())
    return false;
  const Mat9 Ai = ldlt.solve(Mat9::Identity());
  if (!Ai.allFinite() || Ai.diagonal().minCoeff() <= 0)
    return false;
  param_noise_ = tau_ * sigma_ * sigma_ * Ai;
  for (int k = np; k < 9; ++k) {
    param_noise_.row(k).setZero();
    param_noise_.col(k).setZero();
  }
  np_ = np;
  const Eigen::Matrix3d noise = param_noise_.topLeftCorner<3, 3>();
  Eigen::Matrix3d sys = Eigen::Matrix3d::Zero();
  for (int k = 0; k < 2; ++k) {
    if (!have[k])
      continue;
    const Eigen::Vector3d s = (Ai * g[k]).head<3>();
    sys += cp.edge_offset_px * cp.edge_offset_px * s * s.transpose();
  }
  fillResult(noise, sys, cp, sigma_, tau_, n, out);
  out.ok = true;
  return true;
}

bool CenterCovarianceEstimator::closedForm(const std::vector<cv::Point2d> &pts, const Ellipse &e,
                                           const CameraModel &cam, double R,
                                           const cv::Vec3d &normal_ref, double offset_mm,
                                           const CovarianceParams &cp, CenterCovariance &out) {
  out = CenterCovariance();
  if (!cp.enabled || !e.valid() || !cam.valid || pts.size() < 12)
    return false;
  // The closed-form centre as a function of the ellipse's shape parameters.
  auto centreOf = [&](const ShapeParams &s, cv::Vec3d &c) {
    Ellipse el;
    if (!conicToEllipse(conicOf(s), el))
      return false;
    CirclePose sol[2];
    if (circlePosesFromEllipse(el, cam, R, sol) != 2)
      return false;
    const int b =
        axisAngleDeg(sol[0].normal, normal_ref) <= axisAngleDeg(sol[1].normal, normal_ref) ? 0 : 1;
    c = sol[b].center + offset_mm * sol[b].normal;
    return true;
  };
  const ShapeParams s0 = shapeOf(e);
  const double hs[5] = {1e-3, 1e-3, 1e-5 * s0.v[2], 1e-5 * std::max(s0.v[2], s0.v[4]),
                        1e-5 * s0.v[4]};
  Eigen::Matrix<double, 3, 5> F;
  for (int j = 0; j < 5; ++j) {
    ShapeParams sp = s0, sm = s0;
    sp.v[j] += hs[j];
    sm.v[j] -= hs[j];
    cv::Vec3d cp3, cm3;
    if (!centreOf(sp, cp3) || !centreOf(sm, cm3))
      return false;
    for (int i = 0; i < 3; ++i)
      F(i, j) = (cp3[i] - cm3[i]) / (2 * hs[j]);
  }
  pts_.clear();
  for (const auto &p : pts)
    pts_.push_back({p.x, p.y, orthogonalDistance(e, p), 0.0, 0});
  const BandFitParams fp; // the same Tukey weights as the fits
  if (!weigh(fp, 5, cp.max_lag))
    return false;
  const int n = static_cast<int>(pts_.size());
  double dq[5][6];
  for (int j = 0; j < 5; ++j) {
    ShapeParams sp = s0, sm = s0;
    sp.v[j] += hs[j];
    sm.v[j] -= hs[j];
    const Conic qp = conicOf(sp), qm = conicOf(sm);
    for (int c = 0; c < 6; ++c)
      dq[j][c] = (qp[c] - qm[c]) / (2 * hs[j]);
  }
  const Conic q0 = conicOf(s0);
  Eigen::Matrix<double, 5, 5> A = Eigen::Matrix<double, 5, 5>::Zero();
  Eigen::Matrix<double, 5, 1> g = Eigen::Matrix<double, 5, 1>::Zero();
  for (int i = 0; i < n; ++i) {
    const Pt &p = pts_[i];
    if (p.w <= 0)
      continue;
    double ds[6], J[5];
    sampsonGradient(q0, p.x, p.y, ds);
    for (int j = 0; j < 5; ++j) {
      J[j] = 0;
      for (int c = 0; c < 6; ++c)
        J[j] += ds[c] * dq[j][c];
    }
    for (int a = 0; a < 5; ++a) {
      g(a) += p.w * J[a];
      for (int b = a; b < 5; ++b)
        A(a, b) += p.w * J[a] * J[b];
    }
  }
  for (int a = 0; a < 5; ++a)
    for (int b = 0; b < a; ++b)
      A(a, b) = A(b, a);
  // Scaled for the inverse: the shape entries are ~1e-4 of the centre's.
  Eigen::Matrix<double, 5, 1> sc;
  for (int j = 0; j < 5; ++j)
    sc(j) = A(j, j) > 0 ? 1.0 / std::sqrt(A(j, j)) : 0.0;
  if (sc.minCoeff() <= 0)
    return false;
  const Eigen::Matrix<double, 5, 5> As = sc.asDiagonal() * A * sc.asDiagonal();
  const Eigen::LDLT<Eigen::Matrix<double, 5, 5>> ldlt(As);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive())
    return false;
  const Eigen::Matrix<double, 5, 5> Ai =
      sc.asDiagonal() * ldlt.solve(Eigen::Matrix<double, 5, 5>::Identity()) * sc.asDiagonal();
  if (!Ai.allFinite())
    return false;
  const Eigen::Matrix3d noise = tau_ * sigma_ * sigma_ * F * Ai * F.transpose();
  const Eigen::Vector3d so = F * (Ai * g);
  const Eigen::Matrix3d sys = cp.edge_offset_px * cp.edge_offset_px * so * so.transpose();
  fillResult(noise, sys, cp, sigma_, tau_, n, out);
  out.ok = out.cov(0, 0) >= 0 && out.cov(1, 1) >= 0 && out.cov(2, 2) >= 0;
  return out.ok;
}

bool branchesSeparated(double branch_cost, double alt_branch_cost, double margin_deg,
                       const CovarianceParams &cp) {
  // Only the chosen branch fitting clearly better counts (a choice against the costs, made
  // from the track or the neighbours, is not a separated one).
  if (branch_cost > 0 && alt_branch_cost > 0)
    return alt_branch_cost >= cp.branch_cost_ratio * branch_cost;
  return margin_deg >= cp.branch_margin_deg;
}

cv::Matx33d branchInflation(const cv::Matx33d &cov, const cv::Vec3d &center,
                            const cv::Vec3d &alt_center, const CovarianceParams &cp) {
  const cv::Vec3d d = center - alt_center;
  return cov + cp.branch_weight * (d * d.t());
}

} // namespace ring
} // namespace sf
