#include "overlay/spline.h"

#include "fusion/backbone_spline.h"

namespace sf {

// The drawing code uses the same centripetal Catmull-Rom curve as the deviation fusion
// (fusion::sampleBackbone), so what is drawn is the backbone that is evaluated.
std::vector<cv::Point3d> catmullRom(const std::vector<cv::Point3d> &pts, int per_segment) {
  if (pts.size() < 3 || per_segment < 1)
    return pts;
  std::vector<Eigen::Vector3d> in(pts.size()), out;
  for (size_t i = 0; i < pts.size(); ++i)
    in[i] = Eigen::Vector3d(pts[i].x, pts[i].y, pts[i].z);
  fusion::sampleBackbone(in, per_segment, &out);
  std::vector<cv::Point3d> res(out.size());
  for (size_t i = 0; i < out.size(); ++i)
    res[i] = cv::Point3d(out[i].x(), out[i].y(), out[i].z());
  return res;
}

std::vector<cv::Point2d> catmullRom(const std::vector<cv::Point2d> &pts, int per_segment) {
  std::vector<cv::Point3d> p3(pts.size());
  for (size_t i = 0; i < pts.size(); ++i)
    p3[i] = cv::Point3d(pts[i].x, pts[i].y, 0.0);
  const std::vector<cv::Point3d> c = catmullRom(p3, per_segment);
  std::vector<cv::Point2d> res(c.size());
  for (size_t i = 0; i < c.size(); ++i)
    res[i] = cv::Point2d(c[i].x, c[i].y);
  return res;
}

} // namespace sf
