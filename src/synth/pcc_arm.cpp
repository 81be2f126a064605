#include "synth/pcc_arm.h"

#include <algorithm>
#include <cmath>

namespace sf::synth {

BackboneFrame segmentLocalFrame(const ArmSegment &seg, double sigma) {
  const double phi = seg.phi_deg * CV_PI / 180.0;
  const double cp = std::cos(phi), sp = std::sin(phi);
  const double th = seg.curvature * sigma;
  const double ct = std::cos(th), st = std::sin(th);
  BackboneFrame f;
  if (std::abs(seg.curvature) < 1e-12) {
    f.p = {0, 0, sigma};
    f.R = cv::Matx33d::eye();
    return f;
  }
  const double k = seg.curvature;
  // Bend in the plane at angle phi: R = Rz(phi) Ry(theta) Rz(-phi), so no torsion.
  const double rad = (1.0 - ct) / k;
  f.p = {rad * cp, rad * sp, st / k};
  const cv::Matx33d Rz(cp, -sp, 0, sp, cp, 0, 0, 0, 1);
  const cv::Matx33d Ry(ct, 0, st, 0, 1, 0, -st, 0, ct);
  f.R = Rz * Ry * Rz.t();
  return f;
}

PccBackbone::PccBackbone(const std::vector<ArmSegment> &segments, double base_extension,
                         double tip_extension)
    : segs_(segments), base_ext_(base_extension), tip_ext_(tip_extension) {
  starts_.push_back(0.0);
  BackboneFrame f{{0, 0, 0}, cv::Matx33d::eye()};
  base_frames_.push_back(f);
  for (const ArmSegment &seg : segs_) {
    const BackboneFrame l = segmentLocalFrame(seg, seg.length);
    BackboneFrame n;
    n.p = f.p + f.R * l.p;
    n.R = f.R * l.R;
    f = n;
    base_frames_.push_back(f);
    starts_.push_back(starts_.back() + seg.length);
  }
}

BackboneFrame PccBackbone::frame(double s) const {
  s = std::clamp(s, sMin(), sMax());
  if (s <= 0.0 || segs_.empty())
    return {{0, 0, s}, cv::Matx33d::eye()};
  const double total = totalLength();
  if (s >= total) {
    const BackboneFrame &e = base_frames_.back();
    return {e.p + (s - total) * e.tangent(), e.R};
  }
  const size_t i = std::min<size_t>(
      std::upper_bound(starts_.begin(), starts_.end(), s) - starts_.begin() - 1, segs_.size() - 1);
  const BackboneFrame &b = base_frames_[i];
  const BackboneFrame l = segmentLocalFrame(segs_[i], s - starts_[i]);
  return {b.p + b.R * l.p, b.R * l.R};
}

} // namespace sf::synth
