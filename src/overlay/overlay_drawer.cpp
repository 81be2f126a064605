#include "overlay/overlay_drawer.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "overlay/spline.h"

namespace sf {

namespace {

// OpenCV drawing works on pixel-centre coordinates with fixed-point sub-pixel precision.
constexpr int kShift = 4;
constexpr double kScale = 1 << kShift;

cv::Point fx(const cv::Point2d &edge_px) {
  return {int(std::lround((edge_px.x - 0.5) * kScale)),
          int(std::lround((edge_px.y - 0.5) * kScale))};
}

struct Painter {
  cv::Mat &img;
  const OverlayStyle &style;
  int lw;
  double font;

  cv::Scalar col(int r, int g, int b) const {
    return style.rgb_order ? cv::Scalar(r, g, b, 255) : cv::Scalar(b, g, r, 255);
  }
  void line(const cv::Point2d &a, const cv::Point2d &b, const cv::Scalar &c, int w) const {
    cv::line(img, fx(a), fx(b), c, w, cv::LINE_AA, kShift);
  }
  void polyline(const std::vector<cv::Point2d> &pts, const cv::Scalar &c, int w) const {
    if (pts.size() < 2)
      return;
    std::vector<cv::Point> p(pts.size());
    for (size_t i = 0; i < pts.size(); ++i)
      p[i] = fx(pts[i]);
    cv::polylines(img, p, false, c, w, cv::LINE_AA, kShift);
  }
  void text(const std::string &s, cv::Point2d at, const cv::Scalar &c) const {
    // Dark outline first so labels stay readable on any background.
    const cv::Point p(int(at.x), int(at.y));
    cv::putText(img, s, p, cv::FONT_HERSHEY_SIMPLEX, font, col(0, 0, 0), lw + 2, cv::LINE_AA);
    cv::putText(img, s, p, cv::FONT_HERSHEY_SIMPLEX, font, c, lw, cv::LINE_AA);
  }
};

void drawArmOutline(const Painter &p, const OverlayArm &arm) {
  if (arm.cols <= 0 || arm.rows <= 0 || arm.scores.size() != size_t(arm.cols) * arm.rows)
    return;
  const cv::Scalar c = p.col(255, 220, 0);
  auto pos = [&](int col, int row) {
    return col >= 0 && row >= 0 && col < arm.cols && row < arm.rows &&
           arm.scores[size_t(row) * arm.cols + col] > 0;
  };
  // Cell edges between an arm cell and a non-arm neighbour: the outline of the patch region.
  // With overlapping patches (stride < size) cells are stride-sized tiles centred on patches.
  const double w = arm.stride_x > 0 ? arm.stride_x : arm.patch_w;
  const double h = arm.stride_y > 0 ? arm.stride_y : arm.patch_h;
  const double ox = arm.origin_x + 0.5 * (arm.patch_w - w),
               oy = arm.origin_y + 0.5 * (arm.patch_h - h);
  for (int r = 0; r < arm.rows; ++r)
    for (int q = 0; q < arm.cols; ++q) {
      if (!pos(q, r))
        continue;
      const double x0 = ox + q * w, y0 = oy + r * h, x1 = x0 + w, y1 = y0 + h;
      if (!pos(q, r - 1))
        p.line({x0, y0}, {x1, y0}, c, p.lw);
      if (!pos(q, r + 1))
        p.line({x0, y1}, {x1, y1}, c, p.lw);
      if (!pos(q - 1, r))
        p.line({x0, y0}, {x0, y1}, c, p.lw);
      if (!pos(q + 1, r))
        p.line({x1, y0}, {x1, y1}, c, p.lw);
    }
}

void drawArm(const Painter &p, const OverlayArm &arm, unsigned layers) {
  if (layers & overlay::ARM_OUTLINE)
    drawArmOutline(p, arm);
  const auto &cl = arm.centerline;
  if ((layers & overlay::DIAMETERS) && arm.diameter_px.size() == cl.size() && cl.size() >= 2) {
    const cv::Scalar violet = p.col(170, 60, 255);
    const size_t step = std::max<size_t>(1, cl.size() / 12);
    for (size_t i = 0; i < cl.size(); i += step) {
      const cv::Point2d d = cl[std::min(i + 1, cl.size() - 1)] - cl[i ? i - 1 : 0];
      const double n = std::hypot(d.x, d.y);
      if (n <= 0 || !(arm.diameter_px[i] > 0))
        continue;
      const cv::Point2d perp(-d.y / n, d.x / n);
      const double r = 0.5 * arm.diameter_px[i];
      p.line(cl[i] - perp * r, cl[i] + perp * r, violet, p.lw);
    }
  }
  if ((layers & overlay::CENTERLINE) && cl.size() >= 2)
    p.polyline(cl, p.col(255, 0, 0), p.lw + 1);
  if ((layers & overlay::DISTANCE) && arm.has_distance && !cl.empty()) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.1f mm", arm.distance_mm);
    const cv::Point2d at = cl[cl.size() / 2] + cv::Point2d(12 * p.lw, -8 * p.lw);
    p.text(buf, at, p.col(255, 255, 255));
  }
}

void drawRing(const Painter &p, const OverlayRing &ring, const CameraModel &cam, unsigned layers) {
  if (layers & overlay::RINGS) {
    const cv::Scalar c = p.col(0, 255, 255);
    for (const auto &e : ring.edges) {
      if (!(e.a > 0 && e.b > 0))
        continue;
      const cv::Point centre = fx({e.cx, e.cy});
      const cv::Size axes(int(std::lround(e.a * kScale)), int(std::lround(e.b * kScale)));
      cv::ellipse(p.img, centre, axes, e.angle, 0, 360, c, p.lw, cv::LINE_AA, kShift);
    }
    if (!ring.edges.empty()) {
      const auto &e = ring.edges[0];
      const double s = 4.0 * p.lw;
      p.line({e.cx - s, e.cy}, {e.cx + s, e.cy}, c, p.lw);
      p.line({e.cx, e.cy - s}, {e.cx, e.cy + s}, c, p.lw);
      if (ring.index >= 0)
        p.text(std::to_string(ring.index), {e.cx + e.a + 4 * p.lw, e.cy}, c);
    }
  }
  if ((layers & overlay::RING_AXES) && ring.has_pose && cam.valid && ring.center[2] > 0) {
    const cv::Point3d c(ring.center[0], ring.center[1], ring.center[2]);
    cv::Vec3d n = ring.normal;
    const double nn = cv::norm(n);
    if (nn <= 0)
      return;
    n /= nn;
    // Two in-plane axes orthogonal to the normal, plus the normal itself.
    cv::Vec3d u = std::abs(n[0]) < 0.9 ? n.cross(cv::Vec3d(1, 0, 0)) : n.cross(cv::Vec3d(0, 1, 0));
    u /= cv::norm(u);
    const cv::Vec3d v = n.cross(u);
    const double L = p.style.axis_length_mm;
    const cv::Point2d o = cam.project(c);
    const cv::Vec3d axes[3] = {u, v, n};
    const cv::Scalar cols[3] = {p.col(255, 60, 60), p.col(60, 255, 60), p.col(60, 120, 255)};
    for (int k = 0; k < 3; ++k) {
      const cv::Point3d t = c + cv::Point3d(axes[k] * L);
      if (t.z <= 0)
        continue;
      p.line(o, cam.project(t), cols[k], p.lw);
    }
  }
}

void drawBackbone(const Painter &p, const OverlayFrame &f) {
  std::vector<std::pair<int, cv::Point2d>> pts;
  for (const auto &r : f.rings) {
    if (r.index < 0 || r.edges.empty())
      continue;
    cv::Point2d c(r.edges[0].cx, r.edges[0].cy);
    if (r.has_pose && f.camera.valid && r.center[2] > 0) // true projected centre when known
      c = f.camera.project({r.center[0], r.center[1], r.center[2]});
    pts.emplace_back(r.index, c);
  }
  if (pts.size() < 2)
    return;
  std::sort(pts.begin(), pts.end(), [](auto &a, auto &b) { return a.first < b.first; });
  std::vector<cv::Point2d> c;
  for (auto &q : pts)
    c.push_back(q.second);
  p.polyline(catmullRom(c, 16), p.col(255, 140, 0), p.lw + 1);
}

void drawWarning(const Painter &p, const OverlayStatus &s) {
  if (s.deviation == DeviationState::None)
    return;
  const int W = p.img.cols, H = p.img.rows;
  const int bw = std::max(40, W / 5), bh = std::max(6, H / 40), m = std::max(4, H / 60);
  const cv::Rect box(W - bw - m, m, bw, bh);
  cv::Scalar c;
  std::string label;
  switch (s.deviation) {
  case DeviationState::Ok:
    c = p.col(0, 200, 0);
    label = "OK";
    break;
  case DeviationState::Warning:
    c = p.col(255, 190, 0);
    label = "WARNING";
    break;
  case DeviationState::Alarm:
    c = p.col(255, 0, 0);
    label = "ALARM";
    break;
  default:
    c = p.col(150, 150, 150);
    label = "UNKNOWN";
    break;
  }
  cv::rectangle(p.img, box, p.col(0, 0, 0), cv::FILLED);
  if (s.deviation != DeviationState::Unknown) {
    const double lv = std::clamp(s.level, 0.0, 1.0);
    cv::rectangle(p.img, cv::Rect(box.x, box.y, int(std::lround(bw * lv)), bh), c, cv::FILLED);
    char buf[32];
    std::snprintf(buf, sizeof buf, " %.2f", lv);
    label += buf;
  } else if (!s.deviation_reason.empty()) {
    label += ": " + s.deviation_reason;
  }
  cv::rectangle(p.img, box, p.col(255, 255, 255), 1);
  int base = 0;
  const cv::Size ts = cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, p.font, p.lw, &base);
  p.text(label, {double(std::max(0, W - m - ts.width)), double(box.y + bh + m + ts.height)}, c);
}

void drawStatus(const Painter &p, const OverlayStatus &s) {
  if (s.registration == "none")
    return;
  const bool ok = s.registration == "ok";
  std::string label = "tracker: " + s.registration;
  if (!ok && !s.reason.empty())
    label += " (" + s.reason + ")";
  const int m = std::max(4, p.img.rows / 60);
  p.text(label, {double(m), double(p.img.rows - m)}, ok ? p.col(0, 220, 0) : p.col(255, 140, 0));
}

} // namespace

DeviationState toDeviationState(fusion::WarningStatus s) {
  switch (s) {
  case fusion::WarningStatus::Ok:
    return DeviationState::Ok;
  case fusion::WarningStatus::Warning:
    return DeviationState::Warning;
  case fusion::WarningStatus::Alarm:
    return DeviationState::Alarm;
  default:
    return DeviationState::Unknown;
  }
}

void drawOverlay(cv::Mat &img, const OverlayFrame &frame, unsigned layers,
                 const OverlayStyle &style) {
  CV_Assert(img.type() == CV_8UC3 || img.type() == CV_8UC4);
  if (img.empty())
    return;
  const int lw =
      style.line_width > 0 ? style.line_width : std::max(1, int(std::lround(img.rows / 540.0)));
  const double font = style.font_scale > 0 ? style.font_scale : std::max(0.3, img.rows / 1400.0);
  Painter p{img, style, lw, font};
  for (const auto &arm : frame.arms)
    drawArm(p, arm, layers);
  if (layers & overlay::BACKBONE)
    drawBackbone(p, frame);
  for (const auto &r : frame.rings)
    drawRing(p, r, frame.camera, layers);
  if (layers & overlay::WARNING)
    drawWarning(p, frame.status);
  if (layers & overlay::STATUS)
    drawStatus(p, frame.status);
}

} // namespace sf
