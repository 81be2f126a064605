// The overlay drawer and the 3-D scene view: what is drawn lands where the geometry says.
#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/core.hpp>

#include "overlay/overlay_drawer.h"
#include "overlay/scene_view.h"
#include "overlay/spline.h"

namespace {

int nonZero(const cv::Mat &img) {
  cv::Mat g;
  cv::Mat planes[4];
  cv::split(img, planes);
  int n = 0;
  for (int c = 0; c < img.channels(); ++c)
    n += cv::countNonZero(planes[c]);
  return n;
}

sf::OverlayFrame ringFrame() {
  sf::OverlayFrame f;
  sf::OverlayRing r;
  r.index = 1;
  r.edges.push_back({200, 150, 60, 30, 0});
  f.rings.push_back(r);
  return f;
}

} // namespace

TEST(OverlayDrawer, RingEllipseIsDrawnOnItsOutline) {
  cv::Mat img(300, 400, CV_8UC3, cv::Scalar::all(0));
  sf::OverlayStyle st;
  st.line_width = 1;
  sf::drawOverlay(img, ringFrame(), sf::overlay::RINGS, st);
  // Edge-based (260, 150) is the rightmost point: pixel column 259/260 row 149/150.
  const cv::Vec3b onRight = img.at<cv::Vec3b>(149, 259);
  EXPECT_GT(onRight[1] + onRight[2], 100) << onRight;
  // Inside the ellipse, away from the centre cross and the lines: untouched.
  EXPECT_EQ(img.at<cv::Vec3b>(150, 230), cv::Vec3b(0, 0, 0));
  // Far outside: untouched.
  EXPECT_EQ(img.at<cv::Vec3b>(20, 20), cv::Vec3b(0, 0, 0));
}

TEST(OverlayDrawer, CentreLineIsRedInEitherChannelOrder) {
  sf::OverlayFrame f;
  sf::OverlayArm arm;
  arm.centerline = {{50.5, 100.5}, {350.5, 100.5}};
  f.arms.push_back(arm);
  for (bool rgb : {true, false}) {
    cv::Mat img(200, 400, CV_8UC3, cv::Scalar::all(0));
    sf::OverlayStyle st;
    st.rgb_order = rgb;
    sf::drawOverlay(img, f, sf::overlay::CENTERLINE, st);
    const cv::Vec3b px = img.at<cv::Vec3b>(100, 200);
    const int red = rgb ? px[0] : px[2], blue = rgb ? px[2] : px[0];
    EXPECT_GT(red, 200) << "rgb=" << rgb;
    EXPECT_LT(blue, 30) << "rgb=" << rgb;
    EXPECT_LT(px[1], 30) << "rgb=" << rgb;
  }
}

TEST(OverlayDrawer, LayersAreSwitchable) {
  sf::OverlayFrame f = ringFrame();
  sf::OverlayArm arm;
  arm.centerline = {{10, 10}, {300, 200}};
  arm.diameter_px = {20, 20};
  arm.has_distance = true;
  arm.distance_mm = 50;
  f.arms.push_back(arm);
  cv::Mat img(300, 400, CV_8UC4, cv::Scalar::all(0));
  sf::drawOverlay(img, f, 0, sf::OverlayStyle());
  EXPECT_EQ(nonZero(img), 0);
  sf::drawOverlay(img, f, sf::overlay::DISTANCE, sf::OverlayStyle());
  EXPECT_GT(nonZero(img), 0);
}

TEST(OverlayDrawer, WarningBarFillsWithTheLevel) {
  sf::OverlayFrame f;
  f.status.deviation = sf::DeviationState::Warning;
  f.status.level = 0.5;
  cv::Mat img(400, 1000, CV_8UC3, cv::Scalar::all(0));
  sf::drawOverlay(img, f, sf::overlay::WARNING, sf::OverlayStyle());
  // Bar: width 200 at x = 1000 - 200 - 6 .. 994, y = 6 .. 16; left half filled (orange).
  const cv::Vec3b left = img.at<cv::Vec3b>(11, 794 + 50), right = img.at<cv::Vec3b>(11, 794 + 150);
  EXPECT_GT(left[0], 200); // R of orange
  EXPECT_LT(right[0], 20); // unfilled part stays black
  // Unknown draws no level, never a zero-filled "OK" bar.
  f.status.deviation = sf::DeviationState::Unknown;
  cv::Mat img2(400, 1000, CV_8UC3, cv::Scalar::all(0));
  sf::drawOverlay(img2, f, sf::overlay::WARNING, sf::OverlayStyle());
  const cv::Vec3b mid = img2.at<cv::Vec3b>(11, 794 + 50);
  EXPECT_LT(mid[0] + mid[1], 20);
}

TEST(OverlayDrawer, RespectsStrideOfAView) {
  // A 321-px RGB frame with GStreamer's 4-byte aligned stride (964): padding stays untouched.
  std::vector<uint8_t> buf(964 * 50, 7);
  cv::Mat img(50, 321, CV_8UC3, buf.data(), 964);
  img.setTo(cv::Scalar::all(0));
  sf::OverlayFrame f;
  sf::OverlayArm arm;
  arm.centerline = {{0, 25}, {321, 25}};
  f.arms.push_back(arm);
  sf::drawOverlay(img, f, sf::overlay::CENTERLINE, sf::OverlayStyle());
  for (int y = 0; y < 50; ++y)
    EXPECT_EQ(buf[y * 964 + 963], 7) << y;
  EXPECT_GT(img.at<cv::Vec3b>(24, 320)[0], 100);
}

TEST(OverlayDrawer, ArmOutlineFollowsPositivePatches) {
  sf::OverlayFrame f;
  sf::OverlayArm arm;
  arm.patch_w = arm.patch_h = arm.stride_x = arm.stride_y = 25;
  arm.cols = 4;
  arm.rows = 4;
  arm.scores.assign(16, -1.f);
  arm.scores[1 * 4 + 1] = 1.f; // one cell at x 25..50, y 25..50
  f.arms.push_back(arm);
  cv::Mat img(100, 100, CV_8UC3, cv::Scalar::all(0));
  sf::OverlayStyle st;
  st.line_width = 1;
  sf::drawOverlay(img, f, sf::overlay::ARM_OUTLINE, st);
  EXPECT_GT(img.at<cv::Vec3b>(25, 37)[0], 100);             // top edge of the cell
  EXPECT_EQ(img.at<cv::Vec3b>(37, 37), cv::Vec3b(0, 0, 0)); // inside: not filled
  EXPECT_EQ(img.at<cv::Vec3b>(75, 75), cv::Vec3b(0, 0, 0));
}

TEST(Spline, PassesThroughItsPoints) {
  std::vector<cv::Point2d> p = {{0, 0}, {10, 5}, {20, 0}, {30, 10}};
  auto c = sf::catmullRom(p, 8);
  ASSERT_EQ(c.size(), 3u * 8 + 1);
  for (size_t i = 0; i < p.size(); ++i) {
    EXPECT_NEAR(c[i * 8].x, p[i].x, 1e-9);
    EXPECT_NEAR(c[i * 8].y, p[i].y, 1e-9);
  }
  // Collinear points give a straight line.
  auto s = sf::catmullRom(std::vector<cv::Point3d>{{0, 0, 0}, {0, 0, 10}, {0, 0, 30}}, 5);
  for (auto &q : s) {
    EXPECT_NEAR(q.x, 0, 1e-9);
    EXPECT_NEAR(q.y, 0, 1e-9);
  }
}

TEST(SceneView, TargetProjectsToTheCentreAndBehindIsRejected) {
  sf::SceneViewpoint vp;
  vp.azimuth_deg = 30;
  vp.elevation_deg = 20;
  vp.distance_mm = 200;
  cv::Point2d px;
  double depth = 0;
  ASSERT_TRUE(sf::SceneView::project(vp, {640, 480}, vp.target, &px, &depth));
  EXPECT_NEAR(px.x, 320, 1e-9);
  EXPECT_NEAR(px.y, 240, 1e-9);
  EXPECT_NEAR(depth, 200, 1e-9);
  // Higher points appear higher in the image (smaller y).
  cv::Point2d up;
  ASSERT_TRUE(sf::SceneView::project(vp, {640, 480}, vp.target + cv::Vec3d(0, 0, 10), &up));
  EXPECT_LT(up.y, px.y);
  const double az = vp.azimuth_deg * CV_PI / 180, el = vp.elevation_deg * CV_PI / 180;
  const cv::Vec3d eye = vp.target + 200 * cv::Vec3d(std::cos(el) * std::cos(az),
                                                    std::cos(el) * std::sin(az), std::sin(el));
  EXPECT_FALSE(sf::SceneView::project(vp, {640, 480}, eye + (eye - vp.target), &px));
}

TEST(SceneView, AlarmPaintsTheCommandedArmRed) {
  sf::SceneContent s;
  s.commanded = {{0, 0, 0}, {0, 0, 50}, {0, 0, 100}};
  s.state = sf::DeviationState::Alarm;
  sf::SceneViewpoint vp;
  vp.target = {0, 0, 50};
  cv::Mat img(480, 640, CV_8UC3);
  sf::SceneView::render(img, true, vp, s);
  cv::Point2d c;
  ASSERT_TRUE(sf::SceneView::project(vp, img.size(), {0, 0, 40}, &c));
  const cv::Vec3b px = img.at<cv::Vec3b>(int(c.y), int(c.x));
  EXPECT_GT(px[0], 180);
  EXPECT_LT(px[1], 80);
}
