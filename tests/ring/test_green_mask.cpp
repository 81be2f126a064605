#include <gtest/gtest.h>

#include <random>

#include <opencv2/imgproc.hpp>

#include "bench_scenes.h"
#include "ring/green_mask.h"
#include "ring_scene.h"
#include "synth/scene_renderer.h"

using namespace sf::ring;

namespace {

ImageView viewOf(const cv::Mat &m, PixelLayout l) {
  return sftest::packedView(m, l);
}

sftest::SceneParams smallScene() {
  sftest::SceneParams p;
  p.cam = sf::CameraModel::fromFov(640, 480, 80);
  p.rings = sftest::armRings({-10, 2, 55}, {1, 0.1, 0.35}, 2, 18, 10, {0, 0, 1});
  return p;
}

} // namespace

TEST(GreenMask, HsvRulesOnKnownColours) {
  const GreenTest t(GreenThresholds{});
  EXPECT_TRUE(t(40, 175, 75));    // the marker green
  EXPECT_TRUE(t(20, 120, 80));    // blue-ish green, hue 156 deg
  EXPECT_FALSE(t(20, 120, 110));  // cyan-ish, hue 174 deg
  EXPECT_FALSE(t(178, 78, 66));   // tissue
  EXPECT_FALSE(t(250, 250, 248)); // specular highlight (no saturation)
  EXPECT_FALSE(t(10, 30, 12));    // too dark
  EXPECT_FALSE(t(100, 110, 100)); // grey with a green tint: saturation too low
  EXPECT_FALSE(t(140, 160, 20));  // yellow-green: hue ~ 66 deg
}

TEST(GreenMask, ThresholdsMoveTheDecision) {
  GreenThresholds th;
  th.sat_min = 0.8;
  EXPECT_FALSE(GreenTest(th)(40, 175, 75));
  th = GreenThresholds();
  th.hue_min = 130; // marker hue is ~133 deg
  EXPECT_TRUE(GreenTest(th)(40, 175, 75));
  th.hue_min = 140;
  EXPECT_FALSE(GreenTest(th)(40, 175, 75));
}

TEST(GreenMask, AllRgbLayoutsAgree) {
  sftest::SceneParams p = smallScene();
  const cv::Mat rgb = sftest::renderScene(p, nullptr);
  cv::Mat ref;
  greenMask(viewOf(rgb, PixelLayout::RGB), GreenThresholds(), cv::Rect(0, 0, 640, 480), 1, ref);
  ASSERT_GT(cv::countNonZero(ref), 500);
  cv::Mat bgr, rgbx, bgrx, xrgb, xbgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  cv::cvtColor(rgb, rgbx, cv::COLOR_RGB2RGBA);
  cv::cvtColor(rgb, bgrx, cv::COLOR_RGB2BGRA);
  const int fromTo1[] = {0, 1, 1, 2, 2, 3}; // xRGB: byte 0 unused
  xrgb = cv::Mat::zeros(rgb.size(), CV_8UC4);
  cv::mixChannels(&rgb, 1, &xrgb, 1, fromTo1, 3);
  const int fromTo2[] = {0, 3, 1, 2, 2, 1};
  xbgr = cv::Mat::zeros(rgb.size(), CV_8UC4);
  cv::mixChannels(&rgb, 1, &xbgr, 1, fromTo2, 3);
  const std::pair<cv::Mat *, PixelLayout> cases[] = {{&bgr, PixelLayout::BGR},
                                                     {&rgbx, PixelLayout::RGBx},
                                                     {&bgrx, PixelLayout::BGRx},
                                                     {&xrgb, PixelLayout::xRGB},
                                                     {&xbgr, PixelLayout::xBGR}};
  for (const auto &c : cases) {
    cv::Mat m;
    greenMask(viewOf(*c.first, c.second), GreenThresholds(), cv::Rect(0, 0, 640, 480), 1, m);
    EXPECT_EQ(cv::countNonZero(m != ref), 0) << "layout " << static_cast<int>(c.second);
    cv::Mat g0, g1;
    greenness(viewOf(rgb, PixelLayout::RGB), cv::Rect(10, 20, 300, 200), g0);
    greenness(viewOf(*c.first, c.second), cv::Rect(10, 20, 300, 200), g1);
    EXPECT_EQ(cv::norm(g0, g1, cv::NORM_INF), 0.0);
    // Every layout's kernel against the formula 2G - R - B itself.
    int wrong = 0;
    for (int j = 0; j < 200; ++j)
      for (int i = 0; i < 300; ++i) {
        const cv::Vec3b p = rgb.at<cv::Vec3b>(20 + j, 10 + i);
        wrong += g1.at<float>(j, i) != 2.0f * p[1] - p[0] - p[2];
      }
    EXPECT_EQ(wrong, 0) << "layout " << static_cast<int>(c.second);
  }
}

TEST(GreenMask, CoarseStepSamplesEveryNthPixel) {
  const cv::Mat rgb = sftest::renderScene(smallScene(), nullptr);
  cv::Mat full, coarse;
  greenMask(viewOf(rgb, PixelLayout::RGB), GreenThresholds(), cv::Rect(0, 0, 640, 480), 1, full);
  greenMask(viewOf(rgb, PixelLayout::RGB), GreenThresholds(), cv::Rect(0, 0, 640, 480), 2, coarse);
  ASSERT_EQ(coarse.cols, 320);
  ASSERT_EQ(coarse.rows, 240);
  for (int j = 0; j < coarse.rows; ++j)
    for (int i = 0; i < coarse.cols; ++i)
      ASSERT_EQ(coarse.at<uchar>(j, i), full.at<uchar>(2 * j, 2 * i));
}

// Camera formats straight from DeckLink/V4L2: the mask must match the RGB mask except at the
// band edges (chroma subsampling), and the greenness edge must sit at the same place.
TEST(GreenMask, YuvLayoutsMatchRgb) {
  const cv::Mat rgb = sftest::renderScene(smallScene(), nullptr);
  cv::Mat ref;
  greenMask(viewOf(rgb, PixelLayout::RGB), GreenThresholds(), cv::Rect(0, 0, 640, 480), 1, ref);
  cv::Mat interior;
  cv::erode(ref, interior, cv::Mat(), cv::Point(-1, -1), 2);
  cv::Mat exterior;
  cv::dilate(ref, exterior, cv::Mat(), cv::Point(-1, -1), 2);
  exterior = 255 - exterior;
  const int ni = cv::countNonZero(interior), ne = cv::countNonZero(exterior);
  ASSERT_GT(ni, 300);
  std::vector<std::uint8_t> uyvy = sftest::toUyvy(rgb, 640 * 2 + 16);
  int ys, cs;
  std::vector<std::uint8_t> i420 = sftest::toI420(rgb, ys, cs);
  int ys2, cs2;
  std::vector<std::uint8_t> nv12 = sftest::toNv12(rgb, ys2, cs2);
  ImageView v[3];
  v[0].layout = PixelLayout::UYVY;
  v[0].plane[0] = uyvy.data();
  v[0].stride[0] = 640 * 2 + 16;
  v[1].layout = PixelLayout::I420;
  v[1].plane[0] = i420.data();
  v[1].stride[0] = ys;
  v[1].plane[1] = i420.data() + static_cast<size_t>(ys) * 480;
  v[1].stride[1] = cs;
  v[1].plane[2] = v[1].plane[1] + static_cast<size_t>(cs) * 240;
  v[1].stride[2] = cs;
  v[2].layout = PixelLayout::NV12;
  v[2].plane[0] = nv12.data();
  v[2].stride[0] = ys2;
  v[2].plane[1] = nv12.data() + static_cast<size_t>(ys2) * 480;
  v[2].stride[1] = cs2;
  cv::Mat gref;
  greenness(viewOf(rgb, PixelLayout::RGB), cv::Rect(0, 0, 640, 480), gref);
  for (auto &vv : v) {
    vv.width = 640;
    vv.height = 480;
    cv::Mat m;
    greenMask(vv, GreenThresholds(), cv::Rect(0, 0, 640, 480), 1, m);
    // Interior of the band green, background far from it not green (>= 99 %).
    EXPECT_GE(cv::countNonZero(m & interior), 0.99 * ni) << static_cast<int>(vv.layout);
    EXPECT_LE(cv::countNonZero(m & exterior), 0.01 * ne) << static_cast<int>(vv.layout);
    // Greenness from chroma agrees with 2G-R-B where the colour is smooth.
    cv::Mat g;
    greenness(vv, cv::Rect(0, 0, 640, 480), g);
    cv::Mat diff = cv::abs(g - gref);
    const double meanInterior = cv::mean(diff, interior)[0];
    EXPECT_LT(meanInterior, 12.0) << static_cast<int>(vv.layout); // of ~300 contrast
    // The edge image's darkness term through the YUV matrix agrees with the RGB one there too.
    // Its difference comes from the 8-bit rounding of Y, U and V (mean absolute rounding error
    // 0.25 DN per plane, x 1.16 for Y and x 2 for the weight: ~0.6 from Y alone); measured
    // 1.04-1.13. The limit 3 leaves room for the chroma siting; it is not derived more tightly.
    cv::Mat e, eref;
    edgeImage(vv, cv::Rect(0, 0, 640, 480), 2.0, e);
    edgeImage(viewOf(rgb, PixelLayout::RGB), cv::Rect(0, 0, 640, 480), 2.0, eref);
    EXPECT_LT(cv::mean(cv::abs((e - g) - (eref - gref)), interior)[0], 3.0)
        << static_cast<int>(vv.layout);
    EXPECT_LT(cv::mean(cv::abs((e - g) - (eref - gref)), exterior)[0], 3.0)
        << static_cast<int>(vv.layout);
    cv::Mat g2, e2;
    greennessAndEdgeImage(vv, cv::Rect(0, 0, 640, 480), 2.0, g2, e2);
    EXPECT_EQ(cv::norm(g, g2, cv::NORM_INF), 0.0) << static_cast<int>(vv.layout);
    EXPECT_EQ(cv::norm(e, e2, cv::NORM_INF), 0.0) << static_cast<int>(vv.layout);
  }
}

namespace {

// A YUV frame of random bytes in one of the camera layouts, with padded strides. Half of the
// rows (pairs 0-1, 4-5, ...) are dark and green-leaning (low Y, U and V below 128), where the
// dark rule decides.
struct YuvFrame {
  std::vector<std::uint8_t> buf;
  ImageView view;
  YuvFrame(PixelLayout l, int w, int h, std::mt19937 &rng) {
    std::uniform_int_distribution<int> any(0, 255), dark(16, 30), low(96, 128);
    const int cw = (w + 1) / 2, ch = (h + 1) / 2;
    view.layout = l;
    view.width = w;
    view.height = h;
    int ys = 0, cs = 0, crows = 0, cplanes = 0;
    if (l == PixelLayout::UYVY || l == PixelLayout::YUY2) {
      ys = cw * 4 + 12;
    } else if (l == PixelLayout::I420) {
      ys = w + 5;
      cs = cw + 3;
      crows = ch;
      cplanes = 2;
    } else { // NV12
      ys = w + 7;
      cs = cw * 2 + 5;
      crows = ch;
      cplanes = 1;
    }
    // A packed frame's buffer ends with its last macropixel (no padding after the last row), so
    // that a read past a row's end shows under valgrind.
    buf.resize(cplanes == 0
                   ? static_cast<size_t>(ys) * (h - 1) + static_cast<size_t>(cw) * 4
                   : static_cast<size_t>(ys) * h + static_cast<size_t>(cs) * crows * cplanes);
    for (size_t k = 0; k < buf.size(); ++k)
      buf[k] = static_cast<std::uint8_t>(any(rng));
    view.plane[0] = buf.data();
    view.stride[0] = ys;
    if (cplanes > 0) {
      view.plane[1] = buf.data() + static_cast<size_t>(ys) * h;
      view.stride[1] = cs;
    }
    if (cplanes == 2) {
      view.plane[2] = view.plane[1] + static_cast<size_t>(cs) * ch;
      view.stride[2] = cs;
    }
    // Dark green-leaning row pairs (the dark rule sums 2x2 blocks): luma low, chroma below
    // neutral.
    for (int y = 0; y < h; ++y) {
      if (y % 4 >= 2)
        continue;
      std::uint8_t *row = buf.data() + static_cast<size_t>(y) * ys;
      if (l == PixelLayout::UYVY || l == PixelLayout::YUY2) {
        for (int c = 0; c < cw; ++c) {
          std::uint8_t *p = row + c * 4;
          const bool uyvy = l == PixelLayout::UYVY;
          p[uyvy ? 1 : 0] = static_cast<std::uint8_t>(dark(rng));
          p[uyvy ? 3 : 2] = static_cast<std::uint8_t>(dark(rng));
          p[uyvy ? 0 : 1] = static_cast<std::uint8_t>(low(rng));
          p[uyvy ? 2 : 3] = static_cast<std::uint8_t>(low(rng));
        }
      } else {
        for (int x = 0; x < w; ++x)
          row[x] = static_cast<std::uint8_t>(dark(rng));
        std::uint8_t *crow =
            buf.data() + static_cast<size_t>(ys) * h + static_cast<size_t>(y / 2) * cs;
        for (int c = 0; c < (l == PixelLayout::NV12 ? 2 * cw : cw); ++c)
          crow[c] = static_cast<std::uint8_t>(low(rng));
        if (cplanes == 2) {
          std::uint8_t *vrow =
              buf.data() + static_cast<size_t>(ys) * h + static_cast<size_t>(cs) * (ch + y / 2);
          for (int c = 0; c < cw; ++c)
            vrow[c] = static_cast<std::uint8_t>(low(rng));
        }
      }
    }
  }
};

int lumaRef(const ImageView &v, int x, int y) {
  const std::uint8_t *row = v.plane[0] + static_cast<size_t>(y) * v.stride[0];
  if (v.layout == PixelLayout::UYVY)
    return row[2 * x + 1];
  if (v.layout == PixelLayout::YUY2)
    return row[2 * x];
  return row[x];
}

// Luma of chroma site (c, r)'s footprint: [1 2 1] / 4 around column 2c (co-sited) or the mean
// of columns 2c, 2c + 1 (centred); 4:2:0 rows 2r, 2r + 1 (centred) or [1 2 1] / 4 around row 2r
// (co-sited); 4:2:2 row r. Clamped at the frame.
double siteLumaRef(const ImageView &v, int c, int r) {
  const bool packed = v.layout == PixelLayout::UYVY || v.layout == PixelLayout::YUY2;
  auto clampX = [&](int x) { return std::clamp(x, 0, v.width - 1); };
  auto clampY = [&](int y) { return std::clamp(y, 0, v.height - 1); };
  auto row = [&](int y) {
    if (v.chroma_h_cosited)
      return 0.25 * lumaRef(v, clampX(2 * c - 1), y) + 0.5 * lumaRef(v, clampX(2 * c), y) +
             0.25 * lumaRef(v, clampX(2 * c + 1), y);
    return 0.5 * lumaRef(v, clampX(2 * c), y) + 0.5 * lumaRef(v, clampX(2 * c + 1), y);
  };
  if (packed)
    return row(r);
  if (v.chroma_v_cosited)
    return 0.25 * row(clampY(2 * r - 1)) + 0.5 * row(clampY(2 * r)) + 0.25 * row(clampY(2 * r + 1));
  return 0.5 * row(clampY(2 * r)) + 0.5 * row(clampY(2 * r + 1));
}

// The chroma grid coordinates of luma pixel (x, y) for the view's siting.
double chromaXRef(const ImageView &v, int x) {
  return v.chroma_h_cosited ? x * 0.5 : (x - 0.5) * 0.5;
}
double chromaYRef(const ImageView &v, int y) {
  if (v.layout == PixelLayout::UYVY || v.layout == PixelLayout::YUY2)
    return y;
  return v.chroma_v_cosited ? y * 0.5 : (y - 0.5) * 0.5;
}

// Chroma at continuous chroma-grid coordinates, bilinear, clamped (the reference arithmetic;
// luma-placed at co-sited packed 4:2:2's odd columns; in 4:2:0 and centred 4:2:2 corrected by
// pixel (px, py)'s luma along the four sites' chroma-luma slope).
void chromaBilinearRef(const ImageView &v, double fx, double fy, double &u, double &vv,
                       bool guide = true, int px = -1, int py = -1) {
  const bool packed = v.layout == PixelLayout::UYVY || v.layout == PixelLayout::YUY2;
  const int cw = (v.width + 1) / 2, ch = packed ? v.height : (v.height + 1) / 2;
  fx = std::clamp(fx, 0.0, double(cw - 1));
  fy = std::clamp(fy, 0.0, double(ch - 1));
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  const int x1 = std::min(x0 + 1, cw - 1), y1 = std::min(y0 + 1, ch - 1);
  const double ax = fx - x0, ay = fy - y0;
  auto at = [&](int cx, int cy, int &cu, int &cv) {
    switch (v.layout) {
    case PixelLayout::UYVY:
    case PixelLayout::YUY2: {
      const std::uint8_t *p = v.plane[0] + static_cast<size_t>(cy) * v.stride[0] + cx * 4;
      const int o = v.layout == PixelLayout::UYVY ? 0 : 1;
      cu = p[o];
      cv = p[o + 2];
      return;
    }
    case PixelLayout::I420:
      cu = v.plane[1][static_cast<size_t>(cy) * v.stride[1] + cx];
      cv = v.plane[2][static_cast<size_t>(cy) * v.stride[2] + cx];
      return;
    default: {
      const std::uint8_t *p = v.plane[1] + static_cast<size_t>(cy) * v.stride[1] + cx * 2;
      cu = p[0];
      cv = p[1];
    }
    }
  };
  int u00, v00, u10, v10, u01, v01, u11, v11;
  at(x0, y0, u00, v00);
  at(x1, y0, u10, v10);
  at(x0, y1, u01, v01);
  at(x1, y1, u11, v11);
  // Packed 4:2:2 at an odd column between two chroma columns: the luma step places the chroma
  // (t, the odd pixel's share of the right-hand colour) where it is at least 8 DN.
  double t = ax;
  if (guide && packed && v.chroma_h_cosited && ax != 0) {
    const int x = 2 * x0 + 1, y = static_cast<int>(fy);
    const int yl = lumaRef(v, x - 1, y), ym = lumaRef(v, x, y), yr = lumaRef(v, x + 1, y);
    if (std::abs(yr - yl) >= 8)
      t = std::clamp(static_cast<double>(ym - yl) / (yr - yl), 0.0, 1.0);
    u = (1 - ay) * (u00 + t * (u10 - u00)) + ay * (u01 + t * (u11 - u01));
    vv = (1 - ay) * (v00 + t * (v10 - v00)) + ay * (v01 + t * (v11 - v01));
    return;
  }
  if (guide && (!packed || !v.chroma_h_cosited) && px >= 0) {
    // The four sites in the order (x0, y0), (x1, y0), (x0, y1), (x1, y1); the second chroma row
    // only where it has weight.
    const int r1 = ay == 0 ? y0 : y1;
    int su[4], sv[4];
    at(x0, y0, su[0], sv[0]);
    at(x1, y0, su[1], sv[1]);
    at(x0, r1, su[2], sv[2]);
    at(x1, r1, su[3], sv[3]);
    const double sy[4] = {siteLumaRef(v, x0, y0), siteLumaRef(v, x1, y0), siteLumaRef(v, x0, r1),
                          siteLumaRef(v, x1, r1)};
    double mu = 0, mv = 0, my = 0;
    for (int k = 0; k < 4; ++k) {
      mu += 0.25 * su[k];
      mv += 0.25 * sv[k];
      my += 0.25 * sy[k];
    }
    double suy = 0, svy = 0, syy = 0;
    for (int k = 0; k < 4; ++k) {
      const double dy = sy[k] - my;
      suy += (su[k] - mu) * dy;
      svy += (sv[k] - mv) * dy;
      syy += dy * dy;
    }
    // Bilinear: between the rows first, then between the columns.
    auto bil = [&](const double q0, const double q1, const double q2, const double q3) {
      return (1 - ax) * ((1 - ay) * q0 + ay * q2) + ax * ((1 - ay) * q1 + ay * q3);
    };
    const double den = syy + 64.0;
    const double d = lumaRef(v, px, py) - bil(sy[0], sy[1], sy[2], sy[3]);
    u = bil(su[0], su[1], su[2], su[3]) + suy / den * d;
    vv = bil(sv[0], sv[1], sv[2], sv[3]) + svy / den * d;
    return;
  }
  u = (1 - ay) * ((1 - ax) * u00 + ax * u10) + ay * ((1 - ax) * u01 + ax * u11);
  vv = (1 - ay) * ((1 - ax) * v00 + ax * v10) + ay * ((1 - ax) * v01 + ax * v11);
}

} // namespace

// The YUV layouts' mask (row planes converted in SSE2, then the RGB layouts' SIMD tests) is
// the colour test and the dark rule on each sample's pixelRgb colour, bit for bit; their
// greenness and edge image are the bilinear chroma reference, exactly. On random frames with
// padded strides, odd and tiny widths, ROI offsets, every step and with SIMD on and off.
TEST(GreenMask, YuvLayoutsMatchThePerPixelReference) {
  std::mt19937 rng(11);
  GreenThresholds dark_t;
  dark_t.val_min = 15;
  dark_t.dark_margin = 4;
  GreenThresholds plain_t;
  for (const PixelLayout l :
       {PixelLayout::UYVY, PixelLayout::YUY2, PixelLayout::I420, PixelLayout::NV12})
    for (const int width : {1920, 321, 37, 2, 1}) {
      const int height = width <= 2 ? width : 41;
      YuvFrame f(l, width, height, rng);
      const ImageView &v = f.view;
      int green = 0, darkOnly = 0, samples = 0;
      for (const GreenThresholds *t : {&plain_t, &dark_t}) {
        const GreenTest test(*t);
        for (const int step : {1, 2, 4})
          for (const int x0 : {0, 1, 2, 3})
            for (const bool simd : {false, true}) {
              const cv::Rect roi(x0, 0, std::max(0, width - x0), height);
              if (roi.width == 0)
                continue;
              cv::Mat m;
              greenMask(v, *t, roi, step, m, simd);
              int bad = 0;
              for (int j = 0; j < m.rows; ++j)
                for (int i = 0; i < m.cols; ++i) {
                  const int x = x0 + i * step, y = j * step;
                  int r, g, b, rs = 0, gs = 0, bs = 0;
                  for (const int yy : {y, std::min(y + 1, height - 1)})
                    for (const int xx : {x, std::min(x + 1, width - 1)}) {
                      pixelRgb(v, xx, yy, r, g, b);
                      rs += r;
                      gs += g;
                      bs += b;
                    }
                  pixelRgb(v, x, y, r, g, b);
                  const bool one = test(r, g, b);
                  const bool want = one || (test.dark_max4 > 0 && test.dark(rs, gs, bs));
                  green += want;
                  darkOnly += want && !one;
                  ++samples;
                  bad += (m.at<std::uint8_t>(j, i) != 0) != want;
                }
              EXPECT_EQ(bad, 0) << "layout " << static_cast<int>(l) << " width " << width
                                << " step " << step << " x0 " << x0 << " simd " << simd << " dark "
                                << (t == &dark_t);
            }
      }
      if (width >= 37) { // both outcomes and the dark rule occur
        EXPECT_GT(green, 0) << width;
        EXPECT_LT(green, samples) << width;
        EXPECT_GT(darkOnly, 0) << width;
      }
      // Greenness and edge image against the reference arithmetic, over an offset ROI.
      const bool v_sub = !(l == PixelLayout::UYVY || l == PixelLayout::YUY2);
      const bool bt709 = false;
      const double ku = -(2 * 0.3918 + 2.0172), kv = -(2 * 0.8130 + 1.5960);
      const double my = 1192 / 1024.0, mu = (-401 + 2066) / (3 * 1024.0),
                   mv = (1634 - 832) / (3 * 1024.0);
      ASSERT_EQ(v.bt709, bt709);
      // 4:2:0 with the chroma from luma (the default) and without (bilinear), which 4:2:2 uses
      // only with centred chroma; each siting (MPEG-2, JPEG, co-sited); ROIs from an odd and an
      // even column (the two-pixel loops start on either).
      for (const int rx : {3, 2})
        for (const int siting : {0, 1, 2})
          for (const bool from_luma : {true, false}) {
            const cv::Rect roi(std::min(rx, width - 1), std::min(2, height - 1),
                               width - std::min(rx, width - 1), height - std::min(2, height - 1));
            ImageView vf = v;
            vf.chroma_from_luma = from_luma;
            vf.chroma_h_cosited = siting != 1;
            vf.chroma_v_cosited = siting == 2;
            cv::Mat g, e, g2, e2;
            greenness(vf, roi, g);
            edgeImage(vf, roi, 2.0, e);
            greennessAndEdgeImage(vf, roi, 2.0, g2, e2);
            ASSERT_EQ(g.size(), roi.size());
            int gbad = 0, ebad = 0;
            for (int j = 0; j < roi.height; ++j)
              for (int i = 0; i < roi.width; ++i) {
                const int x = roi.x + i, y = roi.y + j;
                double u, vv;
                const bool guide = (!v_sub && vf.chroma_h_cosited) || from_luma;
                chromaBilinearRef(vf, chromaXRef(vf, x), chromaYRef(vf, y), u, vv, guide, x, y);
                const float gr = static_cast<float>(ku * (u - 128.0) + kv * (vv - 128.0));
                const double mean =
                    my * (lumaRef(vf, x, y) - 16) + mu * (u - 128) + mv * (vv - 128);
                const float er = gr + static_cast<float>(2.0 * (255.0 - mean));
                gbad += g.at<float>(j, i) != gr || g2.at<float>(j, i) != gr;
                ebad += e.at<float>(j, i) != er || e2.at<float>(j, i) != er;
              }
            EXPECT_EQ(gbad, 0) << "layout " << static_cast<int>(l) << " width " << width
                               << " chroma from luma " << from_luma << " siting " << siting;
            EXPECT_EQ(ebad, 0) << "layout " << static_cast<int>(l) << " width " << width
                               << " chroma from luma " << from_luma << " siting " << siting;
          }
    }
}

// The band-edge pixels of a rendered scene (2 px either side of its RGB mask's outline) and its
// RGB greenness, for the chroma-placement tests.
struct BandEdgeZone {
  cv::Mat rgb, zone, gref;
  BandEdgeZone() {
    rgb = sftest::renderScene(smallScene(), nullptr);
    const cv::Rect all(0, 0, rgb.cols, rgb.rows);
    cv::Mat ref, inner, outer;
    greenMask(viewOf(rgb, PixelLayout::RGB), GreenThresholds(), all, 1, ref);
    cv::erode(ref, inner, cv::Mat(), cv::Point(-1, -1), 2);
    cv::dilate(ref, outer, cv::Mat(), cv::Point(-1, -1), 2);
    zone = outer & ~inner;
    greenness(viewOf(rgb, PixelLayout::RGB), all, gref);
  }
};

// Packed 4:2:2 keeps chroma at every other column. Where a band edge falls between two chroma
// columns, the odd pixel's chroma placed by its luma step (greennessYuv) is that pixel's own
// mix of the two colours; bilinear interpolation gives it half of each whatever the mix. On a
// rendered scene's band edges (UYVY from the RGB frame) the placed greenness must be at least
// twice as close to the RGB greenness as the bilinear one (exact for a two-colour mix up to the
// 8-bit rounding of Y, U and V).
TEST(GreenMask, LumaPlacesThePacked422ChromaAtBandEdges) {
  const BandEdgeZone bz;
  const cv::Mat &rgb = bz.rgb, &zone = bz.zone, &gref = bz.gref;
  const int W = rgb.cols, H = rgb.rows;
  ASSERT_GT(cv::countNonZero(zone), 500);
  const double ku = -(2 * 0.3918 + 2.0172), kv = -(2 * 0.8130 + 1.5960);
  // Chroma point-sampled at the even columns, and low-passed [1 2 1] / 4 first (as capture
  // hardware does): for an edge within the odd pixel, chroma(c) + t (chroma(c+1) - chroma(c))
  // is its own chroma in both cases (the filter adds t/4 of the step to chroma(c) and takes
  // (1 - t)/4 from chroma(c+1)).
  for (const bool filtered : {false, true}) {
    std::vector<std::uint8_t> uyvy = sftest::toUyvy(rgb, W * 2, filtered);
    ImageView v;
    v.layout = PixelLayout::UYVY;
    v.width = W;
    v.height = H;
    v.plane[0] = uyvy.data();
    v.stride[0] = W * 2;
    cv::Mat g;
    greenness(v, cv::Rect(0, 0, W, H), g);
    double placed = 0, bilinear = 0;
    int n = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 1; x + 1 < W; x += 2) { // the odd columns, where the two differ
        if (!zone.at<std::uint8_t>(y, x))
          continue;
        double u, vv;
        chromaBilinearRef(v, x * 0.5, y, u, vv, false);
        const double gb = ku * (u - 128.0) + kv * (vv - 128.0);
        placed += std::abs(g.at<float>(y, x) - gref.at<float>(y, x));
        bilinear += std::abs(gb - gref.at<float>(y, x));
        ++n;
      }
    ASSERT_GT(n, 200);
    std::printf("%s chroma, odd band-edge pixels %d: mean |greenness - RGB| placed %.2f, "
                "bilinear %.2f\n",
                filtered ? "filtered" : "point-sampled", n, placed / n, bilinear / n);
    EXPECT_LT(placed, 0.5 * bilinear) << filtered;
  }
}

// 4:2:0 (I420 as a V4L2 camera or a decoded recording gives it) keeps one chroma sample per 2x2
// pixels. At a band edge the four sites around a pixel hold different mixes of the band's and
// the background's colour, and so does their footprints' luma: the chroma corrected along their
// chroma-luma slope to the pixel's own luma (greennessYuv) must be closer to the RGB greenness
// than the bilinear one, on a rendered scene's band edges (I420 from the RGB frame).
TEST(GreenMask, LumaGuides420ChromaAtBandEdges) {
  const BandEdgeZone bz;
  const cv::Mat &rgb = bz.rgb, &zone = bz.zone, &gref = bz.gref;
  const int W = rgb.cols, H = rgb.rows;
  const double ku = -(2 * 0.3918 + 2.0172), kv = -(2 * 0.8130 + 1.5960);
  int ys = 0, cs = 0;
  std::vector<std::uint8_t> i420 = sftest::toI420(rgb, ys, cs);
  const ImageView v = sftest::planarView(i420, PixelLayout::I420, W, H, ys, cs);
  cv::Mat g;
  greenness(v, cv::Rect(0, 0, W, H), g);
  double guided = 0, bilinear = 0;
  int n = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (!zone.at<std::uint8_t>(y, x))
        continue;
      double u, vv;
      chromaBilinearRef(v, x * 0.5, (y - 0.5) * 0.5, u, vv, false);
      const double gb = ku * (u - 128.0) + kv * (vv - 128.0);
      guided += std::abs(g.at<float>(y, x) - gref.at<float>(y, x));
      bilinear += std::abs(gb - gref.at<float>(y, x));
      ++n;
    }
  ASSERT_GT(n, 500);
  std::printf("I420, band-edge pixels %d: mean |greenness - RGB| luma-guided %.2f, bilinear %.2f\n",
              n, guided / n, bilinear / n);
  EXPECT_LT(guided, 0.5 * bilinear);
}

// Where the source put its chroma (GStreamer's chroma-site) decides where greennessYuv reads it.
// Centred chroma (each pair's or 2x2 cell's mean, chroma-site jpeg) read with that siting must
// come out nearer the RGB greenness at a rendered scene's band edges than read as MPEG-2: in
// 4:2:2 and in 4:2:0 with the chroma from luma (the default), and in bilinear 4:2:0.
TEST(GreenMask, ChromaSitingOfTheSourceIsHonoured) {
  const BandEdgeZone bz;
  const cv::Mat &rgb = bz.rgb, &zone = bz.zone, &gref = bz.gref;
  const int W = rgb.cols, H = rgb.rows;
  const std::vector<std::uint8_t> uyvy = sftest::toUyvyCentred(rgb, W * 2);
  int ys = 0, cs = 0;
  const std::vector<std::uint8_t> i420 = sftest::toI420(rgb, ys, cs, sftest::Chroma420::Box);
  ImageView packed;
  packed.layout = PixelLayout::UYVY;
  packed.width = W;
  packed.height = H;
  packed.plane[0] = uyvy.data();
  packed.stride[0] = W * 2;
  const ImageView planar = sftest::planarView(i420, PixelLayout::I420, W, H, ys, cs);
  auto meanError = [&](ImageView v, bool centred) {
    v.chroma_h_cosited = !centred;
    v.chroma_v_cosited = false;
    cv::Mat g;
    greenness(v, cv::Rect(0, 0, W, H), g);
    double sum = 0;
    int n = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (zone.at<std::uint8_t>(y, x)) {
          sum += std::abs(g.at<float>(y, x) - gref.at<float>(y, x));
          ++n;
        }
    return sum / std::max(1, n);
  };
  for (ImageView v : {packed, planar})
    for (const bool from_luma : {true, false}) {
      v.chroma_from_luma = from_luma;
      const double right = meanError(v, true), wrong = meanError(v, false);
      std::printf("%s, chroma from luma %d: mean |greenness - RGB| at band edges, read as centred "
                  "%.2f, as MPEG-2 %.2f\n",
                  v.layout == PixelLayout::UYVY ? "centred UYVY" : "box I420", from_luma, right,
                  wrong);
      // The default reads clearly nearer (at most 0.8x); bilinear 4:2:0 nearer. (Bilinear 4:2:2
      // read as centred is not: read as MPEG-2 it gets the luma-step guide.)
      if (from_luma) {
        EXPECT_LT(right, 0.8 * wrong) << static_cast<int>(v.layout);
      } else if (v.layout == PixelLayout::I420) {
        EXPECT_LT(right, wrong);
      }
    }
}

// Full-range YUV (JPEG and MJPEG decoders: GStreamer colorimetry 1:4:0:0) read as full range:
// flat 8x8 colour blocks in UYVY, I420 and NV12, BT.601 and BT.709. The bounds are the 8-bit
// rounding of Y, U and V (+-0.5 each) through the matrix: pixelRgb within 2 DN of the RGB colour
// (B = Y + 1.772 U: 0.5 + 0.89, plus 0.5 of its own integer rounding); greenness, ku U + kv V,
// within 0.5 (|ku| + |kv|) = 2.65 of 2G - R - B; the edge image, greenness + 2 (255 - mean) =
// (ku - 2 mu) U + (kv - 2 mv) V - 2 Y + const, within 0.5 (3.41 + 3.29 + 2) = 4.35 (BT.601; less
// for BT.709).
// Read as limited range (luma stretched by 255 / 219 about 16), the same blocks are off by more
// than 10 DN somewhere.
TEST(GreenMask, FullRangeYuvIsReadAsFullRange) {
  const int W = 64, H = 64;
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> d(0, 255);
  cv::Mat rgb(H, W, CV_8UC3);
  for (int by = 0; by < H / 8; ++by)
    for (int bx = 0; bx < W / 8; ++bx)
      rgb(cv::Rect(8 * bx, 8 * by, 8, 8)).setTo(cv::Scalar(d(rng), d(rng), d(rng)));
  for (const bool bt709 : {false, true}) {
    const double kr = bt709 ? 0.2126 : 0.299, kb = bt709 ? 0.0722 : 0.114;
    std::vector<std::uint8_t> Y(W * H), U(W * H), V(W * H);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const cv::Vec3b c = rgb.at<cv::Vec3b>(y, x);
        const double yy = kr * c[0] + (1 - kr - kb) * c[1] + kb * c[2];
        auto q = [](double v) {
          return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
        };
        Y[y * W + x] = q(yy);
        U[y * W + x] = q(128 + (c[2] - yy) / (2 * (1 - kb)));
        V[y * W + x] = q(128 + (c[0] - yy) / (2 * (1 - kr)));
      }
    // The three layouts from the same samples (flat blocks: any chroma site of a block is it).
    std::vector<std::uint8_t> uyvy(W * 2 * H), i420(W * H * 3 / 2), nv12(W * H * 3 / 2);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; x += 2) {
        std::uint8_t *p = &uyvy[y * W * 2 + x * 2];
        p[0] = U[y * W + x], p[1] = Y[y * W + x], p[2] = V[y * W + x], p[3] = Y[y * W + x + 1];
      }
    std::copy(Y.begin(), Y.end(), i420.begin());
    std::copy(Y.begin(), Y.end(), nv12.begin());
    for (int cy = 0; cy < H / 2; ++cy)
      for (int cx = 0; cx < W / 2; ++cx) {
        const int k = 2 * cy * W + 2 * cx;
        i420[W * H + cy * (W / 2) + cx] = U[k];
        i420[W * H * 5 / 4 + cy * (W / 2) + cx] = V[k];
        nv12[W * H + cy * W + 2 * cx] = U[k];
        nv12[W * H + cy * W + 2 * cx + 1] = V[k];
      }
    ImageView views[3];
    views[0].layout = PixelLayout::UYVY;
    views[0].plane[0] = uyvy.data();
    views[0].stride[0] = W * 2;
    views[1].layout = PixelLayout::I420;
    views[1].plane[0] = i420.data();
    views[1].plane[1] = i420.data() + W * H;
    views[1].plane[2] = i420.data() + W * H * 5 / 4;
    views[1].stride[0] = W;
    views[1].stride[1] = views[1].stride[2] = W / 2;
    views[2].layout = PixelLayout::NV12;
    views[2].plane[0] = nv12.data();
    views[2].plane[1] = nv12.data() + W * H;
    views[2].stride[0] = views[2].stride[1] = W;
    for (ImageView v : views) {
      v.width = W;
      v.height = H;
      v.bt709 = bt709;
      for (const bool full : {true, false}) {
        v.full_range = full;
        cv::Mat g, e;
        greenness(v, cv::Rect(0, 0, W, H), g);
        edgeImage(v, cv::Rect(0, 0, W, H), 2.0, e);
        int worst_rgb = 0;
        double worst_g = 0, worst_e = 0;
        for (int y = 0; y < H; ++y)
          for (int x = 0; x < W; ++x) {
            if (x % 8 < 2 || x % 8 > 5 || y % 8 < 2 || y % 8 > 5)
              continue; // block interiors: the chroma interpolation reads the block alone
            const cv::Vec3b c = rgb.at<cv::Vec3b>(y, x);
            int r, gg, b;
            pixelRgb(v, x, y, r, gg, b);
            worst_rgb =
                std::max({worst_rgb, std::abs(r - c[0]), std::abs(gg - c[1]), std::abs(b - c[2])});
            const double gref = 2.0 * c[1] - c[0] - c[2];
            const double eref = gref + 2.0 * (255.0 - (c[0] + c[1] + c[2]) / 3.0);
            worst_g = std::max(worst_g, std::abs(g.at<float>(y, x) - gref));
            worst_e = std::max(worst_e, std::abs(e.at<float>(y, x) - eref));
          }
        if (full) {
          EXPECT_LE(worst_rgb, 2) << static_cast<int>(v.layout) << " bt709 " << bt709;
          EXPECT_LE(worst_g, 2.65) << static_cast<int>(v.layout) << " bt709 " << bt709;
          EXPECT_LE(worst_e, 4.35) << static_cast<int>(v.layout) << " bt709 " << bt709;
        } else {
          std::printf(
              "layout %d bt709 %d read as limited range: worst RGB %d DN, edge image %.1f\n",
              static_cast<int>(v.layout), bt709, worst_rgb, worst_e);
          EXPECT_GT(worst_rgb, 10) << static_cast<int>(v.layout) << " bt709 " << bt709;
          EXPECT_GT(worst_e, 10.0) << static_cast<int>(v.layout) << " bt709 " << bt709;
        }
      }
    }
  }
}

// The sub-pixel edge search's image: greenness + w x (255 - (R + G + B) / 3) in every RGB
// layout, exactly the greenness at w = 0, clipped ROIs like greenness.
TEST(GreenMask, EdgeImageIsGreennessPlusWeightedDarkness) {
  const cv::Mat rgb = sftest::renderScene(smallScene(), nullptr);
  cv::Mat bgr, rgbx;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  cv::cvtColor(rgb, rgbx, cv::COLOR_RGB2RGBA);
  const cv::Rect roi(10, 20, 300, 200);
  cv::Mat g, e0;
  greenness(viewOf(rgb, PixelLayout::RGB), roi, g);
  edgeImage(viewOf(rgb, PixelLayout::RGB), roi, 0.0, e0);
  EXPECT_EQ(cv::norm(g, e0, cv::NORM_INF), 0.0);
  const std::pair<const cv::Mat *, PixelLayout> cases[] = {
      {&rgb, PixelLayout::RGB}, {&bgr, PixelLayout::BGR}, {&rgbx, PixelLayout::RGBx}};
  for (const auto &c : cases) {
    cv::Mat e;
    edgeImage(viewOf(*c.first, c.second), roi, 2.5, e);
    ASSERT_EQ(e.size(), roi.size());
    double worst = 0;
    for (int j = 0; j < roi.height; ++j)
      for (int i = 0; i < roi.width; ++i) {
        const cv::Vec3b p = rgb.at<cv::Vec3b>(roi.y + j, roi.x + i);
        const double want = 2.0 * p[1] - p[0] - p[2] + 2.5 * (255.0 - (p[0] + p[1] + p[2]) / 3.0);
        worst = std::max(worst, std::abs(e.at<float>(j, i) - want));
      }
    EXPECT_LT(worst, 1e-3) << static_cast<int>(c.second);
  }
  cv::Mat clipped;
  edgeImage(viewOf(rgb, PixelLayout::RGB), cv::Rect(630, 470, 20, 20), 2.0, clipped);
  EXPECT_EQ(clipped.size(), cv::Size(10, 10));
  // The one-pass pair (BlurredGreenness's) gives exactly the two images.
  for (const auto &c : cases) {
    cv::Mat g1, e1, g2, e2;
    greenness(viewOf(*c.first, c.second), roi, g1);
    edgeImage(viewOf(*c.first, c.second), roi, 2.0, e1);
    greennessAndEdgeImage(viewOf(*c.first, c.second), roi, 2.0, g2, e2);
    EXPECT_EQ(cv::norm(g1, g2, cv::NORM_INF), 0.0) << static_cast<int>(c.second);
    EXPECT_EQ(cv::norm(e1, e2, cv::NORM_INF), 0.0) << static_cast<int>(c.second);
  }
}

TEST(GreenMask, OddWidthPaddedStrideAndTinyFrames) {
  sftest::SceneParams p = smallScene();
  p.cam = sf::CameraModel::fromFov(321, 241, 80);
  p.rings = sftest::armRings({-5, 0, 50}, {1, 0.1, 0.3}, 1, 18, 0, {0, 0, 1});
  const cv::Mat rgb = sftest::renderScene(p, nullptr);
  cv::Mat padded(241, 321 * 3 + 5, CV_8UC1, cv::Scalar(0));
  cv::Mat view(241, 321, CV_8UC3, padded.data, padded.step);
  rgb.copyTo(view);
  cv::Mat a, b;
  greenMask(viewOf(rgb, PixelLayout::RGB), GreenThresholds(), cv::Rect(0, 0, 321, 241), 2, a);
  greenMask(viewOf(view, PixelLayout::RGB), GreenThresholds(), cv::Rect(0, 0, 321, 241), 2, b);
  EXPECT_EQ(a.cols, 161);
  EXPECT_EQ(cv::countNonZero(a != b), 0);
  EXPECT_GT(cv::countNonZero(a), 20);
  // 1x1 and empty ROIs.
  cv::Mat one(1, 1, CV_8UC3, cv::Scalar(40, 175, 75));
  cv::Mat m;
  greenMask(viewOf(one, PixelLayout::RGB), GreenThresholds(), cv::Rect(0, 0, 1, 1), 2, m);
  ASSERT_EQ(m.total(), 1u);
  EXPECT_EQ(m.at<uchar>(0, 0), 255);
  greenMask(viewOf(one, PixelLayout::RGB), GreenThresholds(), cv::Rect(5, 5, 3, 3), 2, m);
  EXPECT_TRUE(m.empty());
  cv::Mat g;
  greenness(viewOf(one, PixelLayout::RGB), cv::Rect(0, 0, 1, 1), g);
  EXPECT_FLOAT_EQ(g.at<float>(0, 0), 2 * 175 - 40 - 75);
}

// The 16-lane SSE2 mask kernel agrees with the scalar test on every 8-bit colour, for the
// default thresholds, the extremes and random ones (an image of all 2^24 colours, width
// 4096 + 5 so that the row tails take the scalar path too).
TEST(GreenMask, SimdKernelMatchesScalarTestOnEveryColour) {
  cv::Mat img(4096, 4101, CV_8UC3, cv::Scalar(0, 0, 0));
  for (int j = 0; j < 4096; ++j)
    for (int i = 0; i < 4096; ++i) {
      const int c = j * 4096 + i;
      img.at<cv::Vec3b>(j, i) = cv::Vec3b(c & 255, (c >> 8) & 255, c >> 16); // BGR
    }
  for (int i = 4096; i < 4101; ++i)
    for (int j = 0; j < 4096; ++j)
      img.at<cv::Vec3b>(j, i) = img.at<cv::Vec3b>((j * 7) % 4096, (i * 131 + j) % 4096);
  std::vector<GreenThresholds> ts(4);
  ts[1] = GreenThresholds{60.0, 180.0, 0.0, 0.0, 255.0, 0.0};
  ts[2] = GreenThresholds{100.0, 130.0, 0.9, 200.0, 0.0, 1.0};
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(0, 1);
  ts[3] = GreenThresholds{60 + 60 * U(rng), 120 + 60 * U(rng),  U(rng),
                          255 * U(rng),     150 + 105 * U(rng), 0.3 * U(rng)};
  cv::Mat mask;
  for (const auto &t : ts) {
    greenMask(viewOf(img, PixelLayout::BGR), t, cv::Rect(0, 0, img.cols, img.rows), 1, mask);
    const GreenTest test(t);
    int bad = 0;
    for (int j = 0; j < img.rows; ++j)
      for (int i = 0; i < img.cols; ++i) {
        const cv::Vec3b p = img.at<cv::Vec3b>(j, i);
        bad += (mask.at<std::uint8_t>(j, i) != 0) != test(p[2], p[1], p[0]);
      }
    EXPECT_EQ(bad, 0) << "hue " << t.hue_min << "-" << t.hue_max << " sat " << t.sat_min;
  }
}

// Coarse-to-fine mask == full mask, on a rendered arm scene (bands, highlights, tissue) and on
// odd sizes; a 4 x 4 px green speck in the last corner is still found (a region at least 2*step
// px across always holds a coarse sample; specks smaller than that may be missed, and the band
// rules drop them anyway: min-area 60 px^2).
TEST(GreenMask, TiledMaskEqualsFullMask) {
  std::vector<sftest::RingTruth> truth;
  const cv::Mat rgb = sftest::renderScene(smallScene(), &truth);
  cv::Mat full, tiled, coarse;
  std::vector<std::uint8_t> tiles;
  for (int step : {1, 2}) {
    greenMask(viewOf(rgb, PixelLayout::RGB), GreenThresholds{}, cv::Rect(0, 0, rgb.cols, rgb.rows),
              step, full);
    greenMaskTiled(viewOf(rgb, PixelLayout::RGB), GreenThresholds{}, step, 64, tiled, coarse,
                   tiles);
    ASSERT_EQ(full.size(), tiled.size());
    EXPECT_GT(cv::countNonZero(full), 100);
    EXPECT_EQ(cv::countNonZero(full != tiled), 0) << "step " << step;
  }
  for (cv::Size sz : {cv::Size(321, 243), cv::Size(1, 1), cv::Size(2, 7)}) {
    cv::Mat img(sz, CV_8UC3, cv::Scalar(178, 78, 66));
    img(cv::Rect(std::max(0, sz.width - 4), std::max(0, sz.height - 4), std::min(4, sz.width),
                 std::min(4, sz.height)))
        .setTo(cv::Scalar(40, 175, 75));
    greenMask(viewOf(img, PixelLayout::RGB), GreenThresholds{}, cv::Rect(0, 0, sz.width, sz.height),
              2, full);
    greenMaskTiled(viewOf(img, PixelLayout::RGB), GreenThresholds{}, 2, 64, tiled, coarse, tiles);
    ASSERT_EQ(full.size(), tiled.size());
    EXPECT_EQ(cv::countNonZero(full != tiled), 0) << sz;
  }
}

// The SSSE3 sample gather (packed RGB layouts, steps 2 and 4) gives the portable loop's mask on
// random colours, for every layout, ROIs starting at odd columns, odd widths (the last blocks
// of a row take the scalar gather: the shuffles never read past the row's pixels) and the tiled
// mask; and the portable path is kept working (simd false).
TEST(GreenMask, SimdGatherMatchesPortableGather) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> u(0, 255);
  for (const int width : {1920, 321, 37, 1}) {
    const int height = width == 1 ? 1 : 61;
    cv::Mat rgb(height, width, CV_8UC3);
    for (int j = 0; j < height; ++j)
      for (int i = 0; i < width; ++i) {
        // Green-biased random colours, so that both decisions are common.
        const int g = u(rng);
        rgb.at<cv::Vec3b>(j, i) = cv::Vec3b(static_cast<uchar>(u(rng) * g / 255), g,
                                            static_cast<uchar>(u(rng) * g / 255));
      }
    cv::Mat bgr, rgbx, bgrx, xrgb, xbgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    cv::cvtColor(rgb, rgbx, cv::COLOR_RGB2RGBA);
    cv::cvtColor(rgb, bgrx, cv::COLOR_RGB2BGRA);
    const int fromTo1[] = {0, 1, 1, 2, 2, 3};
    xrgb = cv::Mat::zeros(rgb.size(), CV_8UC4);
    cv::mixChannels(&rgb, 1, &xrgb, 1, fromTo1, 3);
    const int fromTo2[] = {0, 3, 1, 2, 2, 1};
    xbgr = cv::Mat::zeros(rgb.size(), CV_8UC4);
    cv::mixChannels(&rgb, 1, &xbgr, 1, fromTo2, 3);
    const std::pair<const cv::Mat *, PixelLayout> cases[] = {
        {&rgb, PixelLayout::RGB},   {&bgr, PixelLayout::BGR},   {&rgbx, PixelLayout::RGBx},
        {&bgrx, PixelLayout::BGRx}, {&xrgb, PixelLayout::xRGB}, {&xbgr, PixelLayout::xBGR}};
    for (const auto &c : cases)
      for (const int step : {2, 4})
        for (const int x0 : {0, 1, 3}) {
          const cv::Rect roi(x0, 0, std::max(0, width - x0), height);
          cv::Mat a, b;
          greenMask(viewOf(*c.first, c.second), GreenThresholds(), roi, step, a, false);
          greenMask(viewOf(*c.first, c.second), GreenThresholds(), roi, step, b, true);
          ASSERT_EQ(a.size(), b.size());
          if (a.empty())
            continue; // an ROI left of a 1-px frame
          EXPECT_EQ(cv::countNonZero(a != b), 0)
              << "layout " << static_cast<int>(c.second) << " step " << step << " x0 " << x0
              << " width " << width;
          if (width == 1920 && x0 == 0) {
            EXPECT_GT(cv::countNonZero(a), static_cast<int>(a.total() / 20));
          }
        }
    cv::Mat ta, tb, coarse;
    std::vector<std::uint8_t> tiles;
    greenMaskTiled(viewOf(bgr, PixelLayout::BGR), GreenThresholds(), 2, 64, ta, coarse, tiles,
                   false);
    greenMaskTiled(viewOf(bgr, PixelLayout::BGR), GreenThresholds(), 2, 64, tb, coarse, tiles,
                   true);
    EXPECT_EQ(cv::countNonZero(ta != tb), 0) << "tiled, width " << width;
  }
}

// BlurredGreenness: every box's values equal those of the blur over the whole frame wherever
// the box's 2-px blur reach stays inside the frame (and at the frame border, where both
// replicate the frame's edge), whether the box is computed afresh or a view of the area of a
// larger box computed before; a box inside the last area reuses it.
TEST(GreenMask, BlurredGreennessIsIndependentOfTheComputedArea) {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> u(0, 255);
  cv::Mat bgr(200, 321, CV_8UC3);
  for (int j = 0; j < bgr.rows; ++j)
    for (int i = 0; i < bgr.cols; ++i)
      bgr.at<cv::Vec3b>(j, i) = cv::Vec3b(static_cast<uchar>(u(rng)), static_cast<uchar>(u(rng)),
                                          static_cast<uchar>(u(rng)));
  const ImageView img = viewOf(bgr, PixelLayout::BGR);
  cv::Mat g, whole;
  greenness(img, cv::Rect(0, 0, bgr.cols, bgr.rows), g);
  cv::GaussianBlur(g, whole, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
  const cv::Rect boxes[] = {{40, 30, 150, 120}, {60, 50, 80, 60},   {0, 0, 90, 70},
                            {2, 1, 40, 30},     {250, 150, 71, 50}, {300, 180, 30, 30},
                            {10, 10, 1, 1},     {-5, -5, 20, 20}};
  BlurredGreenness cached;
  cached.reset();
  int reused = 0;
  for (const cv::Rect &b : boxes) {
    BlurredGreenness fresh;
    fresh.reset();
    const cv::Rect clip = b & cv::Rect(0, 0, bgr.cols, bgr.rows);
    const cv::Mat a = fresh.over(img, b).clone();
    const cv::Mat &c = cached.over(img, b);
    reused += cached.reused();
    ASSERT_EQ(a.size(), clip.size());
    ASSERT_EQ(c.size(), clip.size());
    EXPECT_EQ(cv::norm(a, c, cv::NORM_INF), 0.0) << b;
    EXPECT_EQ(cv::norm(a, whole(clip), cv::NORM_INF), 0.0) << b;
  }
  EXPECT_GE(reused, 2); // {60,50,80,60} inside the first, {2,1,40,30} inside {0,0,90,70}
  // Computed for two boxes at once (a band's two edges): the second is a view, same values.
  cached.reset();
  const cv::Rect e0(100, 60, 90, 80), e1(130, 75, 95, 85);
  const cv::Mat v0 = cached.over(img, e0, e1).clone();
  EXPECT_FALSE(cached.reused());
  const cv::Mat &v1 = cached.over(img, e1);
  EXPECT_TRUE(cached.reused());
  EXPECT_EQ(cv::norm(v0, whole(e0), cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(v1, whole(e1), cv::NORM_INF), 0.0);
  // A new frame forgets the area; an empty box gives an empty view.
  cached.reset();
  cached.over(img, cv::Rect(60, 50, 10, 10));
  EXPECT_FALSE(cached.reused());
  EXPECT_TRUE(cached.over(img, cv::Rect(400, 10, 10, 10)).empty());
}

// The dark rule's SSE2 kernel agrees with the scalar GreenTest::dark on every block sum that can
// pass (green 0..299, red and blue 0..299: with the margin both stay below green < 256) and on
// random sums up to 1020 (where the 16-bit products wrap and must be masked out), for the
// detector's thresholds, the extremes and random ones; the run length leaves a scalar tail.
TEST(GreenMask, DarkRuleSimdMatchesScalarOnEveryBlockSum) {
  std::vector<GreenThresholds> ts(4);
  ts[0].val_min = 15;
  ts[0].dark_margin = 4;
  ts[1] = GreenThresholds{60.0, 180.0, 0.0, 255.0, 255.0, 0.0, 0.25}; // val capped at 64
  ts[2] = GreenThresholds{100.0, 130.0, 0.9, 40.0, 0.0, 1.0, 1.0};
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(0, 1);
  ts[3] = GreenThresholds{60 + 60 * U(rng), 120 + 60 * U(rng), U(rng), 64 * U(rng), 200, 0.1,
                          10 * U(rng)};
  const int n = 300 * 300 + 7;
  std::vector<std::uint16_t> r(n), g(n), b(n);
  std::vector<std::uint8_t> out(n);
  std::uniform_int_distribution<int> big(0, 1020);
  for (const auto &t : ts) {
    const GreenTest test(t);
    int bad = 0, passed = 0;
    for (int gs = 0; gs < 300; ++gs) {
      for (int i = 0; i < n; ++i) {
        const bool random = i >= 300 * 300;
        r[i] = static_cast<std::uint16_t>(random ? big(rng) : i / 300);
        b[i] = static_cast<std::uint16_t>(random ? big(rng) : i % 300);
        g[i] = static_cast<std::uint16_t>(random ? big(rng) : gs);
      }
      std::fill(out.begin(), out.end(), 0);
      greenDarkRun(test, r.data(), g.data(), b.data(), n, out.data());
      for (int i = 0; i < n; ++i) {
        const bool want = test.dark(r[i], g[i], b[i]);
        bad += (out[i] != 0) != want;
        passed += want;
      }
    }
    EXPECT_EQ(bad, 0) << "val " << t.val_min << " margin " << t.dark_margin;
    EXPECT_GT(passed, 1000);
  }
  // Off (margin 0): nothing passes.
  const GreenTest off(GreenThresholds{});
  EXPECT_FALSE(off.dark(0, 40, 0));
}

// The mask with the dark rule is, sample by sample, the colour test of the sample or the dark
// rule on its 2x2 block (clamped at the frame's last column and row), on dark random colours,
// for every packed layout, steps 1, 2 and 4, ROIs at odd columns, odd widths and 1x1, with and
// without the SIMD gathers; the tiled mask equals the full one.
TEST(GreenMask, DarkRuleMaskIsTheBlockRuleOnEveryLayout) {
  GreenThresholds t;
  t.val_min = 15;
  t.dark_margin = 4;
  const GreenTest test(t);
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> u(0, 255);
  for (const int width : {1920, 321, 37, 1}) {
    const int height = width == 1 ? 1 : 61;
    cv::Mat rgb(height, width, CV_8UC3);
    for (int j = 0; j < height; ++j)
      for (int i = 0; i < width; ++i) {
        // Dark, green-biased colours around the rule's boundary (G 0..24, R and B below it).
        const int g = u(rng) % 25;
        rgb.at<cv::Vec3b>(j, i) = cv::Vec3b(static_cast<uchar>(u(rng) % (g / 2 + 4)), g,
                                            static_cast<uchar>(u(rng) % (g / 2 + 6)));
      }
    cv::Mat bgr, rgbx, bgrx, xrgb, xbgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    cv::cvtColor(rgb, rgbx, cv::COLOR_RGB2RGBA);
    cv::cvtColor(rgb, bgrx, cv::COLOR_RGB2BGRA);
    const int fromTo1[] = {0, 1, 1, 2, 2, 3};
    xrgb = cv::Mat::zeros(rgb.size(), CV_8UC4);
    cv::mixChannels(&rgb, 1, &xrgb, 1, fromTo1, 3);
    const int fromTo2[] = {0, 3, 1, 2, 2, 1};
    xbgr = cv::Mat::zeros(rgb.size(), CV_8UC4);
    cv::mixChannels(&rgb, 1, &xbgr, 1, fromTo2, 3);
    const std::pair<const cv::Mat *, PixelLayout> cases[] = {
        {&rgb, PixelLayout::RGB},   {&bgr, PixelLayout::BGR},   {&rgbx, PixelLayout::RGBx},
        {&bgrx, PixelLayout::BGRx}, {&xrgb, PixelLayout::xRGB}, {&xbgr, PixelLayout::xBGR}};
    int darkOnly = 0;
    for (const auto &c : cases)
      for (const int step : {1, 2, 4})
        for (const int x0 : {0, 1, 3})
          for (const bool simd : {false, true}) {
            const cv::Rect roi(x0, 0, std::max(0, width - x0), height);
            cv::Mat m;
            greenMask(viewOf(*c.first, c.second), t, roi, step, m, simd);
            int bad = 0;
            for (int j = 0; j < m.rows; ++j)
              for (int i = 0; i < m.cols; ++i) {
                const int x = x0 + i * step, y = j * step;
                int rs = 0, gs = 0, bs = 0;
                for (const int yy : {y, std::min(y + 1, height - 1)})
                  for (const int xx : {x, std::min(x + 1, width - 1)}) {
                    const cv::Vec3b p = rgb.at<cv::Vec3b>(yy, xx);
                    rs += p[0];
                    gs += p[1];
                    bs += p[2];
                  }
                const cv::Vec3b p = rgb.at<cv::Vec3b>(y, x);
                const bool one = test(p[0], p[1], p[2]), want = one || test.dark(rs, gs, bs);
                darkOnly += want && !one;
                bad += (m.at<std::uint8_t>(j, i) != 0) != want;
              }
            EXPECT_EQ(bad, 0) << "layout " << static_cast<int>(c.second) << " step " << step
                              << " x0 " << x0 << " width " << width << " simd " << simd;
          }
    if (width > 1) {
      EXPECT_GT(darkOnly, 0) << width; // the rule decides somewhere
    }
    cv::Mat full, tiled, coarse;
    std::vector<std::uint8_t> tiles;
    greenMask(viewOf(bgr, PixelLayout::BGR), t, cv::Rect(0, 0, width, height), 2, full);
    greenMaskTiled(viewOf(bgr, PixelLayout::BGR), t, 2, 64, tiled, coarse, tiles);
    EXPECT_EQ(cv::countNonZero(full != tiled), 0) << "tiled, width " << width;
  }
}

// The dark pass's block sums read straight from the rows (the SIMD path) against the sampled
// planes (portable): the same mask bit for bit, on padded strides (a view into a wider image),
// odd widths and every packed layout, at the detector's step 2 and at steps 1 and 3.
TEST(GreenMask, DarkBlockSumsFromRowsMatchSampledPlanes) {
  GreenThresholds t;
  t.val_min = 15;
  t.dark_margin = 4;
  std::mt19937 rng(9);
  std::uniform_int_distribution<int> u(0, 255);
  for (const int width : {1920, 321, 38, 2}) {
    const int height = 23;
    cv::Mat wide3(height, width + 7, CV_8UC3), wide4(height, width + 5, CV_8UC4);
    for (int j = 0; j < height; ++j) {
      for (int i = 0; i < wide3.cols; ++i) {
        const int g = u(rng) % 30;
        wide3.at<cv::Vec3b>(j, i) = cv::Vec3b(static_cast<uchar>(u(rng) % (g / 2 + 4)), g,
                                              static_cast<uchar>(u(rng) % (g / 2 + 6)));
      }
      for (int i = 0; i < wide4.cols; ++i) {
        const int g = u(rng) % 30;
        wide4.at<cv::Vec4b>(j, i) =
            cv::Vec4b(static_cast<uchar>(u(rng) % (g / 2 + 4)), g,
                      static_cast<uchar>(u(rng) % (g / 2 + 6)), static_cast<uchar>(u(rng)));
      }
    }
    const cv::Mat img3 = wide3(cv::Rect(0, 0, width, height));
    const cv::Mat img4 = wide4(cv::Rect(0, 0, width, height));
    const std::pair<const cv::Mat *, PixelLayout> cases[] = {
        {&img3, PixelLayout::RGB},  {&img3, PixelLayout::BGR},  {&img4, PixelLayout::RGBx},
        {&img4, PixelLayout::BGRx}, {&img4, PixelLayout::xRGB}, {&img4, PixelLayout::xBGR}};
    for (const auto &c : cases)
      for (const int step : {1, 2, 3})
        for (const int x0 : {0, 1}) {
          const cv::Rect roi(x0, 0, width - x0, height);
          cv::Mat a, b;
          greenMask(viewOf(*c.first, c.second), t, roi, step, a, true);
          greenMask(viewOf(*c.first, c.second), t, roi, step, b, false);
          EXPECT_EQ(cv::countNonZero(a != b), 0)
              << "layout " << static_cast<int>(c.second) << " step " << step << " x0 " << x0
              << " width " << width;
        }
  }
}

// Against exact rendered truth (the benchmark's arm scene 60 mm / 3, frame 0, src/synth with its
// label image): the near-frontal band at 95 mm (the ring the benchmark missed) is G ~ 8-14 DN at
// its shaded ends, below val-min 15. With the dark rule (4 DN) the half-resolution mask covers
// nearly all of the band's samples whose 2x2 block lies inside the band, without it a third of
// them are missing; outside the arm's bands the rule adds no region a ring could come from: no
// 8-connected region of 12 mask pixels (the numbering's green-region size, far below the band
// rules' 60 px^2) that does not touch a band.
TEST(GreenMask, DarkRuleFindsTheShadedBandAgainstRenderedTruth) {
  const sf::synth::Scene s = sftest::benchArmScene(60, 3);
  sf::synth::SceneRenderer ren;
  sf::synth::RenderedFrame fr;
  sf::synth::RenderOptions ro;
  ro.mask = false;
  ro.labels = true;
  ren.configure(s, 1920, 1080);
  ren.render(0, 0.4 * 3, fr, ro);
  const ImageView v = viewOf(fr.bgr, PixelLayout::BGR);
  GreenThresholds on;
  on.val_min = 15;
  on.dark_margin = 4;
  GreenThresholds off = on;
  off.dark_margin = 0;
  cv::Mat mOn, mOff, coarse;
  std::vector<std::uint8_t> tiles;
  greenMaskTiled(v, on, 2, 64, mOn, coarse, tiles);
  greenMaskTiled(v, off, 2, 64, mOff, coarse, tiles);
  const int band = sf::synth::kLabelRingBase + 1;
  int inside = 0, foundOn = 0, foundOff = 0;
  cv::Mat bandSamples(mOn.size(), CV_8UC1, cv::Scalar(0));
  for (int j = 0; j < mOn.rows; ++j)
    for (int i = 0; i < mOn.cols; ++i) {
      const int x = 2 * i, y = 2 * j;
      bool all = x + 1 < fr.labels.cols && y + 1 < fr.labels.rows;
      bool any = false;
      for (int dy = 0; dy < 2 && y + dy < fr.labels.rows; ++dy)
        for (int dx = 0; dx < 2 && x + dx < fr.labels.cols; ++dx) {
          const int l = fr.labels.at<std::uint8_t>(y + dy, x + dx);
          all = all && l == band;
          any = any || (l >= sf::synth::kLabelRingBase && l < sf::synth::kLabelInstrument);
        }
      bandSamples.at<std::uint8_t>(j, i) = any ? 255 : 0;
      if (!all)
        continue;
      ++inside;
      foundOn += mOn.at<std::uint8_t>(j, i) != 0;
      foundOff += mOff.at<std::uint8_t>(j, i) != 0;
    }
  ASSERT_GT(inside, 600);
  EXPECT_GE(foundOn, 0.85 * inside) << foundOn << "/" << inside;
  EXPECT_LT(foundOff, 0.7 * inside) << foundOff << "/" << inside;
  std::printf("dark band samples found %d / %d with the rule, %d without\n", foundOn, inside,
              foundOff);
  // Regions of mask pixels that touch no band sample (grown by one mask pixel).
  cv::Mat near;
  cv::dilate(bandSamples, near, cv::Mat::ones(3, 3, CV_8UC1));
  cv::Mat labels, stats, centroids;
  const int nl = cv::connectedComponentsWithStats(mOn, labels, stats, centroids, 8);
  int falseRegions = 0, largest = 0;
  for (int l = 1; l < nl; ++l) {
    const cv::Mat region = labels == l;
    if (cv::countNonZero(region & near) > 0)
      continue;
    const int a = stats.at<int>(l, cv::CC_STAT_AREA);
    largest = std::max(largest, a);
    falseRegions += a >= 12;
  }
  EXPECT_EQ(falseRegions, 0) << "largest " << largest;
}
