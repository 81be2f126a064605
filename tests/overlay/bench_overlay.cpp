// Benchmark: detectoverlay's drawing on 1920x1080 BGRx with a typical frame's detections
// (3 rings with two edges each and pose axes, an arm with a 76x43 patch grid and a 40-sample
// centre line, warning bar, status). Baseline in the same run: one memcpy of the frame (the
// cost of touching every pixel once). Prints a table; no pass/fail.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "overlay/overlay_drawer.h"
#include "overlay/scene_view.h"

namespace {

using Clock = std::chrono::steady_clock;

template <typename F> double medianMs(F &&f, int reps) {
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    auto a = Clock::now();
    f();
    t.push_back(std::chrono::duration<double, std::milli>(Clock::now() - a).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

} // namespace

int main() {
  const int W = 1920, H = 1080;
  cv::Mat img(H, W, CV_8UC4, cv::Scalar(40, 40, 120, 255));
  cv::Mat copy(H, W, CV_8UC4);
  sf::OverlayFrame f;
  f.camera = sf::CameraModel::fromFov(W, H, 70);
  for (int i = 0; i < 3; ++i) {
    sf::OverlayRing r;
    r.index = i;
    const double cx = 600 + 300 * i, cy = 540 + 60 * i;
    r.edges = {{cx, cy, 120, 45, 80.0 + 5 * i}, {cx + 25, cy, 118, 44, 80.0 + 5 * i}};
    r.has_pose = true;
    r.center = cv::Vec3d((cx - W / 2.0) * 60 / f.camera.fx, (cy - H / 2.0) * 60 / f.camera.fx, 60);
    r.normal = cv::Vec3d(0.9, 0.1, -0.4);
    f.rings.push_back(r);
  }
  sf::OverlayArm arm;
  arm.patch_w = arm.patch_h = arm.stride_x = arm.stride_y = 25;
  arm.cols = W / 25;
  arm.rows = H / 25;
  arm.scores.assign(size_t(arm.cols) * arm.rows, -1.f);
  for (int r = 15; r < 28; ++r)
    for (int c = 20; c < 60; ++c)
      arm.scores[size_t(r) * arm.cols + c] = 1.f;
  for (int k = 0; k < 40; ++k) {
    arm.centerline.emplace_back(500 + 25.0 * k, 540 + 40 * std::sin(k / 6.0));
    arm.diameter_px.push_back(230);
  }
  arm.has_distance = true;
  arm.distance_mm = 62.4;
  f.arms.push_back(arm);
  f.status.registration = "ok";
  f.status.deviation = sf::DeviationState::Warning;
  f.status.level = 0.42;
  sf::OverlayStyle st;
  st.rgb_order = false;

  const int reps = 200;
  const double copyMs = medianMs([&] { std::memcpy(copy.data, img.data, img.total() * 4); }, reps);
  const double allMs = medianMs([&] { sf::drawOverlay(img, f, sf::overlay::ALL, st); }, reps);
  const double ringsMs = medianMs([&] { sf::drawOverlay(img, f, sf::overlay::RINGS, st); }, reps);
  const double armMs = medianMs(
      [&] { sf::drawOverlay(img, f, sf::overlay::ARM_OUTLINE | sf::overlay::CENTERLINE, st); },
      reps);

  sf::SceneContent s;
  s.commanded = {{0, 0, 0}, {5, 0, 50}, {15, 5, 95}};
  s.rings = {
      {0, {0, 0, 0}, {0, 0, 1}}, {1, {5, 0, 50}, {0.1, 0, 1}}, {2, {15, 5, 95}, {0.2, 0.1, 1}}};
  s.has_camera = true;
  s.state = sf::DeviationState::Ok;
  cv::Mat view(H, W / 2, CV_8UC4);
  sf::SceneViewpoint vp;
  const double viewMs = medianMs([&] { sf::SceneView::render(view, false, vp, s); }, reps);

  std::printf("overlay benchmark, 1920x1080 BGRx, median of %d runs, one core\n", reps);
  std::printf("%-44s %10s %14s\n", "case", "ms/frame", "x frame copy");
  std::printf("%-44s %10.3f %14.2f\n", "baseline: memcpy of the frame", copyMs, 1.0);
  std::printf("%-44s %10.3f %14.2f\n", "detectoverlay, all layers", allMs, allMs / copyMs);
  std::printf("%-44s %10.3f %14.2f\n", "detectoverlay, rings only", ringsMs, ringsMs / copyMs);
  std::printf("%-44s %10.3f %14.2f\n", "detectoverlay, arm outline + centre line", armMs,
              armMs / copyMs);
  std::printf("%-44s %10.3f %14.2f\n", "modelview render, 960x1080", viewMs, viewMs / copyMs);
  std::printf("goal: detectoverlay <= 2 ms per 1080p frame: %s\n",
              allMs <= 2.0 ? "met" : "NOT met");
  return 0;
}
