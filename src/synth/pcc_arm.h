// Piecewise-constant-curvature (PCC) backbone of a continuum arm, with the tube around it.
//
// Frame "sf_base": the arm starts at the origin and runs along +z when unbent. Arc length s = 0
// is the base connector (base ring); segment i covers s in [S_i, S_i + L_i]; connector i (i >= 1)
// is the end of segment i. The tube continues straight before the base (a rigid mount, s < 0)
// and after the tip (the tip piece, s > total length), and ends in hemispherical caps, so the
// tube is exactly the set of points within radius r of the backbone curve on [sMin, sMax].
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace sf::synth {

struct ArmSegment {
  double length = 50.0;   // mm, > 0
  double curvature = 0.0; // 1/mm, >= 0 (bending radius = 1/curvature)
  double phi_deg = 0.0;   // bending-plane angle about the segment's base z axis (degrees)
};

// Rigid frame on the backbone: origin on the curve, columns of R = (n1, n2, tangent).
struct BackboneFrame {
  cv::Vec3d p;
  cv::Matx33d R;
  cv::Vec3d tangent() const { return {R(0, 2), R(1, 2), R(2, 2)}; }
  cv::Vec3d n1() const { return {R(0, 0), R(1, 0), R(2, 0)}; }
  cv::Vec3d n2() const { return {R(0, 1), R(1, 1), R(2, 1)}; }
};

class PccBackbone {
public:
  PccBackbone() = default;
  // base_extension: straight length before s = 0; tip_extension: straight length after the tip.
  PccBackbone(const std::vector<ArmSegment> &segments, double base_extension, double tip_extension);

  double totalLength() const { return starts_.empty() ? 0.0 : starts_.back(); }
  double sMin() const { return -base_ext_; }
  double sMax() const { return totalLength() + tip_ext_; }
  size_t segmentCount() const { return segs_.size(); }
  const std::vector<ArmSegment> &segments() const { return segs_; }
  // Arc length of connector i (0 = base, i = end of segment i).
  double connectorS(size_t i) const { return starts_[i]; }

  // Frame at arc length s (clamped to [sMin, sMax]), in sf_base. Exact (closed form).
  BackboneFrame frame(double s) const;
  cv::Vec3d point(double s) const { return frame(s).p; }

private:
  std::vector<ArmSegment> segs_;
  std::vector<double> starts_;             // starts_[i] = arc length of connector i; size = n + 1
  std::vector<BackboneFrame> base_frames_; // frame at connector i
  double base_ext_ = 0, tip_ext_ = 0;
};

// Frame at arc length sigma along one constant-curvature segment, relative to its base frame.
BackboneFrame segmentLocalFrame(const ArmSegment &seg, double sigma);

} // namespace sf::synth
