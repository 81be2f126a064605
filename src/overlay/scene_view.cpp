#include "overlay/scene_view.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "overlay/spline.h"

namespace sf {

namespace {

struct View {
  cv::Vec3d eye, r, u, f;
  double focal, cx, cy;
};

View makeView(const SceneViewpoint &vp, cv::Size size) {
  const double az = vp.azimuth_deg * CV_PI / 180, el = vp.elevation_deg * CV_PI / 180;
  View v;
  v.eye = vp.target + vp.distance_mm * cv::Vec3d(std::cos(el) * std::cos(az),
                                                 std::cos(el) * std::sin(az), std::sin(el));
  v.f = cv::normalize(vp.target - v.eye);
  cv::Vec3d up(0, 0, 1);
  if (std::abs(v.f.dot(up)) > 0.999) // looking straight down: any horizontal up will do
    up = cv::Vec3d(0, 1, 0);
  v.r = cv::normalize(v.f.cross(up));
  v.u = v.r.cross(v.f);
  v.focal = 0.5 * size.width / std::tan(0.5 * vp.fov_deg * CV_PI / 180);
  v.cx = 0.5 * size.width;
  v.cy = 0.5 * size.height;
  return v;
}

bool proj(const View &v, const cv::Vec3d &p, cv::Point2d *out, double *depth) {
  const cv::Vec3d d = p - v.eye;
  const double z = d.dot(v.f);
  if (depth)
    *depth = z;
  if (z < 1.0)
    return false;
  *out = {v.cx + v.focal * d.dot(v.r) / z, v.cy - v.focal * d.dot(v.u) / z};
  return true;
}

constexpr int kShift = 4;
cv::Point fx(const cv::Point2d &p) {
  return {int(std::lround((p.x - 0.5) * 16)), int(std::lround((p.y - 0.5) * 16))};
}

struct Pen {
  cv::Mat &img;
  const View &v;
  bool rgb;
  cv::Scalar col(int r, int g, int b) const {
    return rgb ? cv::Scalar(r, g, b, 255) : cv::Scalar(b, g, r, 255);
  }
  void seg(const cv::Vec3d &a, const cv::Vec3d &b, const cv::Scalar &c, int w) const {
    cv::Point2d pa, pb;
    if (proj(v, a, &pa, nullptr) && proj(v, b, &pb, nullptr))
      cv::line(img, fx(pa), fx(pb), c, w, cv::LINE_AA, kShift);
  }
  void poly(const std::vector<cv::Vec3d> &pts, const cv::Scalar &c, int w) const {
    for (size_t i = 1; i < pts.size(); ++i)
      seg(pts[i - 1], pts[i], c, w);
  }
};

cv::Scalar stateColour(const Pen &p, DeviationState s) {
  switch (s) {
  case DeviationState::Alarm:
    return p.col(230, 30, 30);
  case DeviationState::Warning:
    return p.col(240, 170, 0);
  case DeviationState::Ok:
    return p.col(90, 170, 230);
  default:
    return p.col(150, 150, 160);
  }
}

std::vector<cv::Vec3d> toVec(const std::vector<cv::Point3d> &p) {
  std::vector<cv::Vec3d> v(p.size());
  for (size_t i = 0; i < p.size(); ++i)
    v[i] = cv::Vec3d(p[i].x, p[i].y, p[i].z);
  return v;
}

std::vector<cv::Point3d> toPt(const std::vector<cv::Vec3d> &v) {
  std::vector<cv::Point3d> p(v.size());
  for (size_t i = 0; i < v.size(); ++i)
    p[i] = cv::Point3d(v[i][0], v[i][1], v[i][2]);
  return p;
}

} // namespace

bool SceneView::project(const SceneViewpoint &vp, cv::Size size, const cv::Vec3d &p,
                        cv::Point2d *px, double *depth) {
  return proj(makeView(vp, size), p, px, depth);
}

void SceneView::render(cv::Mat &img, bool rgb, const SceneViewpoint &vp, const SceneContent &s) {
  CV_Assert(img.type() == CV_8UC3 || img.type() == CV_8UC4);
  const View v = makeView(vp, img.size());
  Pen p{img, v, rgb};
  img.setTo(p.col(28, 30, 36));

  // Floor grid in the sf_base xy plane and the base axes.
  const cv::Scalar grid = p.col(60, 64, 72);
  for (int k = -100; k <= 100; k += 10) {
    p.seg({double(k), -100, 0}, {double(k), 100, 0}, grid, 1);
    p.seg({-100, double(k), 0}, {100, double(k), 0}, grid, 1);
  }
  p.seg({0, 0, 0}, {30, 0, 0}, p.col(230, 60, 60), 2);
  p.seg({0, 0, 0}, {0, 30, 0}, p.col(60, 220, 60), 2);
  p.seg({0, 0, 0}, {0, 0, 30}, p.col(70, 110, 240), 2);

  // The control model's arm: a tube drawn as a polyline whose width is the projected diameter.
  if (s.commanded.size() >= 2) {
    const auto curve = toVec(catmullRom(toPt(s.commanded), 12));
    const cv::Scalar c = stateColour(p, s.state);
    for (size_t i = 1; i < curve.size(); ++i) {
      cv::Point2d a;
      double z = 0;
      if (!proj(v, 0.5 * (curve[i - 1] + curve[i]), &a, &z))
        continue;
      const int w = std::clamp(int(std::lround(v.focal * s.arm_diameter_mm / z)), 1, 200);
      p.seg(curve[i - 1], curve[i], c, w);
    }
    for (const auto &q : s.commanded)
      p.seg(q, q, p.col(255, 255, 255), 5);
  }

  // Detected rings as circles of the arm's diameter, and the backbone through their centres.
  std::vector<std::pair<int, cv::Vec3d>> centres;
  for (const auto &r : s.rings) {
    cv::Vec3d n = r.normal;
    if (cv::norm(n) <= 0)
      continue;
    n = cv::normalize(n);
    cv::Vec3d a = std::abs(n[0]) < 0.9 ? n.cross(cv::Vec3d(1, 0, 0)) : n.cross(cv::Vec3d(0, 1, 0));
    a = cv::normalize(a);
    const cv::Vec3d b = n.cross(a);
    std::vector<cv::Vec3d> circle;
    for (int k = 0; k <= 32; ++k) {
      const double t = 2 * CV_PI * k / 32;
      circle.push_back(r.center + 0.5 * s.arm_diameter_mm * (std::cos(t) * a + std::sin(t) * b));
    }
    p.poly(circle, p.col(0, 240, 120), 2);
    if (r.index >= 0)
      centres.emplace_back(r.index, r.center);
  }
  std::sort(centres.begin(), centres.end(), [](auto &x, auto &y) { return x.first < y.first; });
  if (centres.size() >= 2) {
    std::vector<cv::Point3d> c;
    for (auto &q : centres)
      c.emplace_back(q.second[0], q.second[1], q.second[2]);
    p.poly(toVec(catmullRom(c, 12)), p.col(255, 200, 0), 2);
  }
  if (s.arm_centerline.size() >= 2)
    p.poly(s.arm_centerline, p.col(255, 60, 60), 1);

  // The endoscope camera: its frustum to 20 mm, from the registration transform.
  if (s.has_camera) {
    const cv::Matx44d &T = s.camera_to_base;
    auto toBase = [&](double x, double y, double z) {
      const cv::Vec4d q = T * cv::Vec4d(x, y, z, 1);
      return cv::Vec3d(q[0], q[1], q[2]);
    };
    double hx = 0.6, hy = 0.35; // half-extent per mm of depth when intrinsics are unknown
    if (s.camera.valid && s.camera.width > 0) {
      hx = 0.5 * s.camera.width / s.camera.fx;
      hy = 0.5 * s.camera.height / s.camera.fy;
    }
    const double d = 20;
    const cv::Vec3d o = toBase(0, 0, 0);
    const cv::Vec3d c[4] = {toBase(-hx * d, -hy * d, d), toBase(hx * d, -hy * d, d),
                            toBase(hx * d, hy * d, d), toBase(-hx * d, hy * d, d)};
    const cv::Scalar fc = p.col(200, 200, 255);
    for (int k = 0; k < 4; ++k) {
      p.seg(o, c[k], fc, 1);
      p.seg(c[k], c[(k + 1) % 4], fc, 1);
    }
  }

  if (s.state != DeviationState::None) {
    char buf[64];
    const char *name = s.state == DeviationState::Alarm     ? "ALARM"
                       : s.state == DeviationState::Warning ? "WARNING"
                       : s.state == DeviationState::Ok      ? "OK"
                                                            : "UNKNOWN";
    if (s.state == DeviationState::Unknown)
      std::snprintf(buf, sizeof buf, "%s", name);
    else
      std::snprintf(buf, sizeof buf, "%s %.2f", name, s.level);
    const double fs = std::max(0.4, img.rows / 1000.0);
    cv::putText(img, buf, {10, int(30 * fs + 10)}, cv::FONT_HERSHEY_SIMPLEX, fs,
                stateColour(p, s.state), 2, cv::LINE_AA);
  }
}

} // namespace sf
