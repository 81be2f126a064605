#include "ring/band_pose.h"

#include <cmath>

#include <Eigen/Dense>

namespace sf {
namespace ring {

namespace {

void swapSolutions(BandPose &p) {
  std::swap(p.center, p.alt_center);
  std::swap(p.normal, p.alt_normal);
}

double comboScore(const CirclePose &a, const CirclePose &b, double w, double *spacing) {
  const double ang = axisAngleDeg(a.normal, b.normal);
  const cv::Vec3d n =
      cv::normalize(a.normal + (a.normal.dot(b.normal) >= 0 ? b.normal : -b.normal));
  const double s = std::abs((b.center - a.center).dot(n));
  if (spacing)
    *spacing = s;
  return ang + 30.0 * std::abs(s - w) / w;
}

void mergePair(const CirclePose &a, const CirclePose &b, cv::Vec3d &c, cv::Vec3d &n,
               double off[2]) {
  n = cv::normalize(a.normal + (a.normal.dot(b.normal) >= 0 ? b.normal : -b.normal));
  if (n.dot(a.center + b.center) < 0)
    n = -n;
  c = 0.5 * (a.center + b.center);
  off[0] = (a.center - c).dot(n);
  off[1] = (b.center - c).dot(n);
}

} // namespace

bool bandPoseFromEdges(const CirclePose a[2], const CirclePose b[2], double w, double max_score,
                       double min_margin_deg, BandPose &out) {
  out = BandPose();
  double sc[2][2];
  int bi = 0, bj = 0;
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) {
      sc[i][j] = comboScore(a[i], b[j], w, nullptr);
      if (sc[i][j] < sc[bi][bj]) {
        bi = i;
        bj = j;
      }
    }
  if (!(sc[bi][bj] <= max_score))
    return false;
  // The alternative solution is the combination of the other two solutions.
  const int ai = 1 - bi, aj = 1 - bj;
  double second = 1e9;
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      if (!(i == bi && j == bj))
        second = std::min(second, sc[i][j]);
  mergePair(a[bi], b[bj], out.center, out.normal, out.edge_offset);
  double dummy[2];
  mergePair(a[ai], b[aj], out.alt_center, out.alt_normal, dummy);
  out.consistency_deg = sc[bi][bj];
  out.margin_deg = second - sc[bi][bj];
  out.cue = out.margin_deg >= min_margin_deg ? AmbiguityCue::BandEdges : AmbiguityCue::None;
  out.ok = true;
  return true;
}

void bandPoseFromOneEdge(const CirclePose e[2], double w, const int side_sign[2], BandPose &out) {
  out = BandPose();
  out.normal = e[0].normal;
  out.center = e[0].center + (0.5 * w * side_sign[0]) * e[0].normal;
  out.alt_normal = e[1].normal;
  out.alt_center = e[1].center + (0.5 * w * side_sign[1]) * e[1].normal;
  out.edge_offset[0] = -0.5 * w * side_sign[0];
  out.cue = AmbiguityCue::None;
  out.ok = true;
}

void chooseByPrior(BandPose &p, const cv::Vec3d &prior, AmbiguityCue cue) {
  if (axisAngleDeg(p.alt_normal, prior) < axisAngleDeg(p.normal, prior))
    swapSolutions(p);
  p.cue = cue;
}

void chooseByChord(BandPose &p, const cv::Vec3d &chord) {
  chooseByPrior(p, chord, AmbiguityCue::Neighbours);
}

namespace {

double bandCost(const std::vector<cv::Point2d> *pts[2], const double off[2], const CameraModel &cam,
                double R, const cv::Vec3d &c, const cv::Vec3d &n, std::vector<double> *res) {
  double sum = 0;
  if (res)
    res->clear();
  for (int k = 0; k < 2; ++k) {
    Ellipse e;
    if (!projectCircle(cam, c + off[k] * n, n, R, e))
      return 1e300;
    const Conic q = e.conic();
    for (const auto &p : *pts[k]) {
      const double d = sampsonDistance(q, p.x, p.y);
      // Truncated at 1.5 px: points the edge fits rejected stay harmless.
      const double dc = std::max(-1.5, std::min(1.5, d));
      sum += dc * dc;
      if (res)
        res->push_back(dc);
    }
  }
  return sum;
}

} // namespace

bool refineBandPose(const std::vector<cv::Point2d> *pts[2], const double off[2],
                    const CameraModel &cam, double R, cv::Vec3d &center, cv::Vec3d &normal,
                    double *rms_px) {
  if (!pts[0] || !pts[1] || pts[0]->size() < 6 || pts[1]->size() < 6)
    return false;
  cv::Vec3d c = center, n = cv::normalize(normal);
  std::vector<double> r0, r1;
  double cost = bandCost(pts, off, cam, R, c, n, &r0);
  if (!(cost < 1e300))
    return false;
  const double start = cost;
  double lambda = 1e-3;
  const int m = static_cast<int>(r0.size());
  for (int it = 0; it < 15; ++it) {
    // Tangent basis of the normal.
    cv::Vec3d u = std::abs(n[0]) < 0.9 ? n.cross(cv::Vec3d(1, 0, 0)) : n.cross(cv::Vec3d(0, 1, 0));
    u = cv::normalize(u);
    const cv::Vec3d v = n.cross(u);
    auto apply = [&](const Eigen::Matrix<double, 5, 1> &d, cv::Vec3d &c2, cv::Vec3d &n2) {
      c2 = c + cv::Vec3d(d(0), d(1), d(2));
      n2 = cv::normalize(n + d(3) * u + d(4) * v);
    };
    Eigen::MatrixXd J(m, 5);
    const double h[5] = {1e-4, 1e-4, 1e-4, 1e-6, 1e-6};
    bool okJ = true;
    for (int j = 0; j < 5 && okJ; ++j) {
      Eigen::Matrix<double, 5, 1> d = Eigen::Matrix<double, 5, 1>::Zero();
      d(j) = h[j];
      cv::Vec3d c2, n2;
      apply(d, c2, n2);
      if (!(bandCost(pts, off, cam, R, c2, n2, &r1) < 1e300) || static_cast<int>(r1.size()) != m) {
        okJ = false;
        break;
      }
      for (int i = 0; i < m; ++i)
        J(i, j) = (r1[i] - r0[i]) / h[j];
    }
    if (!okJ)
      break;
    const Eigen::Map<const Eigen::VectorXd> r(r0.data(), m);
    const Eigen::Matrix<double, 5, 5> A = J.transpose() * J;
    const Eigen::Matrix<double, 5, 1> g = J.transpose() * r;
    bool improved = false;
    for (int tries = 0; tries < 6 && !improved; ++tries) {
      Eigen::Matrix<double, 5, 5> Ad = A;
      for (int k = 0; k < 5; ++k)
        Ad(k, k) += lambda * std::max(A(k, k), 1e-12);
      const Eigen::Matrix<double, 5, 1> d = -Ad.ldlt().solve(g);
      if (!d.allFinite()) {
        lambda *= 10;
        continue;
      }
      cv::Vec3d c2, n2;
      apply(d, c2, n2);
      const double c2cost = bandCost(pts, off, cam, R, c2, n2, &r1);
      if (c2cost < cost) {
        c = c2;
        n = n2;
        cost = c2cost;
        r0.swap(r1);
        lambda = std::max(1e-9, lambda * 0.3);
        improved = true;
        if (d.head<3>().norm() < 1e-6 && d.tail<2>().norm() < 1e-8)
          it = 100;
      } else {
        lambda *= 10;
      }
    }
    if (!improved)
      break;
  }
  if (!(cost <= start))
    return false;
  center = c;
  normal = n.dot(normal) >= 0 ? n : -n;
  if (rms_px)
    *rms_px = std::sqrt(cost / std::max(1, m));
  return true;
}

} // namespace ring
} // namespace sf
