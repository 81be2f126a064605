#include "ring/band_pose.h"

#include <cmath>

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

} // namespace ring
} // namespace sf
