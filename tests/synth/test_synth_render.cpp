// Rendering with exact truth: the rendered labels agree with an independent ray caster to
// 0.05 px, ring edges sit on the analytic conics (anti-aliasing accounted for), the mask holds
// the projected backbone, frames are deterministic, and odd set-ups do not break anything.
#include <gtest/gtest.h>

#include <cmath>

#include "synth/scene_motion.h"
#include "synth/scene_renderer.h"

using namespace sf::synth;

namespace {

// Small tissue textures keep the tests fast (the texture is not what they check).
Scene fastScene() {
  Scene s;
  s.tissue.texture_size = 512;
  s.tissue.texel_mm = 0.6;
  return s;
}

Scene stillScene() {
  Scene s = fastScene();
  s.animate = false;
  s.sensor.noise_sigma = 0;
  return s;
}

// Independent reference: the tube is the set of points within r of the backbone curve on
// [sMin, sMax] (hemispherical caps). Finds the first hit of the pixel ray by scanning and
// bisection, with the exact PCC backbone (no mesh, no tables).
struct RefCaster {
  PccBackbone bb;
  RigidTransform Tcb;
  sf::CameraModel cam;
  double r, w;

  RefCaster(const Scene &s, const sf::CameraModel &c, double t) : cam(c) {
    const SceneState st = evaluateScene(s, t);
    bb = st.actual;
    Tcb = st.base_to_camera.inverse();
    r = 0.5 * s.arm.diameter;
    w = s.arm.ring_width;
  }
  cv::Vec3d c(double s) const { return Tcb.apply(bb.point(s)); }
  // Nearest backbone parameter to X, refined from s (golden-section on a bracket).
  double nearest(const cv::Vec3d &X, double s, double half) const {
    double a = std::max(bb.sMin(), s - half), b = std::min(bb.sMax(), s + half);
    const double g = 0.5 * (std::sqrt(5.0) - 1);
    double x1 = b - g * (b - a), x2 = a + g * (b - a);
    double f1 = cv::norm(X - c(x1)), f2 = cv::norm(X - c(x2));
    for (int i = 0; i < 60; ++i) {
      if (f1 < f2) {
        b = x2;
        x2 = x1;
        f2 = f1;
        x1 = b - g * (b - a);
        f1 = cv::norm(X - c(x1));
      } else {
        a = x1;
        x1 = x2;
        f1 = f2;
        x2 = a + g * (b - a);
        f2 = cv::norm(X - c(x2));
      }
    }
    return 0.5 * (a + b);
  }
  uint8_t label(double u, double v) const {
    const cv::Vec3d m =
        cv::normalize(cv::Vec3d((u - cam.cx - 0.5) / cam.fx, (v - cam.cy - 0.5) / cam.fy, 1.0));
    // Closest approach of the ray to the curve.
    double best = 1e9, bs = 0;
    for (double s = bb.sMin(); s <= bb.sMax(); s += 0.5) {
      const cv::Vec3d p = c(s);
      const double d = cv::norm(p - p.dot(m) * m);
      if (d < best && p.dot(m) > 0) {
        best = d;
        bs = s;
      }
    }
    if (best > r + 1.0)
      return kLabelBackground;
    // March along the ray from the camera in 0.2 mm steps near the curve, then bisect.
    const double tc = c(bs).dot(m);
    double t0 = std::max(0.5, tc - 4 * r), s = bs;
    double prev_t = t0;
    bool hit = false;
    for (double t = t0; t <= tc + r; t += 0.2) {
      s = nearest(t * m, s, 3 * r);
      if (cv::norm(t * m - c(s)) < r) {
        hit = true;
        double lo = prev_t, hi = t;
        for (int i = 0; i < 40; ++i) {
          const double mid = 0.5 * (lo + hi);
          const double sm = nearest(mid * m, s, 3 * r);
          (cv::norm(mid * m - c(sm)) < r ? hi : lo) = mid;
        }
        s = nearest(hi * m, s, 3 * r);
        break;
      }
      prev_t = t;
    }
    if (!hit)
      return kLabelBackground;
    for (size_t k = 0; k <= bb.segmentCount(); ++k)
      if (std::abs(s - bb.connectorS(k)) < 0.5 * w)
        return (uint8_t)(kLabelRingBase + k);
    return kLabelSleeve;
  }
};

} // namespace

TEST(SynthRender, LabelsAgreeWithAnIndependentRayCasterTo005Px) {
  Scene s = stillScene();
  for (double t : {0.0, 2.3}) {
    s.animate = t > 0;
    SceneRenderer R;
    R.configure(s, 480, 270);
    RenderedFrame f;
    RenderOptions o;
    o.labels = true;
    R.render(0, t, f, o);
    RefCaster ref(s, R.camera(), t);
    int checked = 0, failures = 0, boundary = 0;
    for (int y = 0; y < f.labels.rows; ++y)
      for (int x = 0; x < f.labels.cols; ++x) {
        const uint8_t l = f.labels.at<uint8_t>(y, x);
        bool edge = false;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int yy = std::clamp(y + dy, 0, f.labels.rows - 1),
                      xx = std::clamp(x + dx, 0, f.labels.cols - 1);
            edge |= f.labels.at<uint8_t>(yy, xx) != l;
          }
        // Every boundary pixel, and every 53rd pixel elsewhere.
        if (!edge && (y * f.labels.cols + x) % 53)
          continue;
        boundary += edge;
        ++checked;
        const double u = x + 0.5, v = y + 0.5;
        if (ref.label(u, v) == l)
          continue;
        bool near = false;
        for (const auto &d : {cv::Point2d(0.05, 0), cv::Point2d(-0.05, 0), cv::Point2d(0, 0.05),
                              cv::Point2d(0, -0.05)})
          near |= ref.label(u + d.x, v + d.y) == l;
        if (!near) {
          ++failures;
          ADD_FAILURE() << "pixel (" << x << "," << y << ") label " << (int)l << " reference "
                        << (int)ref.label(u, v) << " t=" << t;
          if (failures > 10)
            return;
        }
      }
    EXPECT_GT(boundary, 500);
    EXPECT_EQ(failures, 0) << "of " << checked << " checked pixels";
  }
}

TEST(SynthRender, RingEdgesLieOnTheTruthConicsAntiAliasingAccountedFor) {
  Scene s = stillScene();
  SceneRenderer R;
  R.configure(s, 1280, 720);
  RenderedFrame f;
  RenderOptions o;
  o.labels = true;
  R.render(0, 0.0, f, o);
  std::vector<double> errs;
  for (const TruthRing &ring : f.truth.rings)
    for (int e = 0; e < 2; ++e) {
      const ProjectedEllipse &E = ring.edges[e];
      ASSERT_TRUE(E.valid);
      const cv::Matx33d &C = E.conic;
      for (int y = 0; y < f.bgr.rows; ++y) {
        const double v = y + 0.5;
        const double A = C(0, 0), B = 2 * (C(0, 1) * v + C(0, 2)),
                     Cc = C(1, 1) * v * v + 2 * C(1, 2) * v + C(2, 2);
        const double disc = B * B - 4 * A * Cc;
        if (disc <= 0)
          continue;
        for (double sgn : {-1.0, 1.0}) {
          const double us = (-B + sgn * std::sqrt(disc)) / (2 * A);
          const int xc = (int)std::floor(us);
          if (xc < 4 || xc >= f.bgr.cols - 4)
            continue;
          // Only where the window holds this band and the sleeve, one transition.
          const uint8_t band = (uint8_t)(kLabelRingBase + ring.index);
          int changes = 0;
          bool clean = true;
          for (int x = xc - 3; x <= xc + 3; ++x) {
            const uint8_t l = f.labels.at<uint8_t>(y, x);
            clean &= l == band || l == kLabelSleeve;
            for (int yy = y - 2; yy <= y + 2; ++yy)
              for (int xx = x - 1; xx <= x + 1; ++xx) {
                const uint8_t q = f.labels.at<uint8_t>(std::clamp(yy, 0, f.bgr.rows - 1), xx);
                clean &= q == band || q == kLabelSleeve;
              }
            if (x > xc - 3 && l != f.labels.at<uint8_t>(y, x - 1))
              ++changes;
          }
          if (!clean || changes != 1)
            continue;
          // Direction of the edge: keep edges at least 30 degrees from the row.
          const double gx = 2 * (C(0, 0) * us + C(0, 1) * v + C(0, 2));
          const double gy = 2 * (C(0, 1) * us + C(1, 1) * v + C(1, 2));
          const double cphi = std::abs(gx) / std::hypot(gx, gy);
          if (cphi < 0.5)
            continue;
          const bool band_right = f.labels.at<uint8_t>(y, xc + 3) == band;
          auto g = [&](int x) {
            const cv::Vec3b p = f.bgr.at<cv::Vec3b>(y, x);
            return (double)p[1] - (double)p[2];
          };
          const double gb = band_right ? g(xc + 3) : g(xc - 3);
          const double gs = band_right ? g(xc - 3) : g(xc + 3);
          if (std::abs(gb - gs) < 40)
            continue;
          // Fit the renderer's coverage model alpha = clamp(0.5 + d) along the row.
          double best = 1e9, bx = us;
          for (double cand = us - 1.5; cand <= us + 1.5; cand += 0.001) {
            double err = 0;
            for (int x = xc - 2; x <= xc + 2; ++x) {
              const double alpha = (g(x) - gs) / (gb - gs);
              const double d = (band_right ? 1 : -1) * (x + 0.5 - cand) * cphi;
              const double model = std::clamp(0.5 + d, 0.0, 1.0);
              err += (alpha - model) * (alpha - model);
            }
            if (err < best) {
              best = err;
              bx = cand;
            }
          }
          errs.push_back(bx - us);
        }
      }
    }
  ASSERT_GT(errs.size(), 100u);
  double mean = 0, rms = 0;
  for (double d : errs) {
    mean += d;
    rms += d * d;
  }
  mean /= errs.size();
  rms = std::sqrt(rms / errs.size());
  std::vector<double> a;
  for (double d : errs)
    a.push_back(std::abs(d));
  std::sort(a.begin(), a.end());
  const double p95 = a[a.size() * 95 / 100];
  RecordProperty("edge_samples", (int)errs.size());
  std::printf("ring edges: %zu row crossings, mean %+.4f px, rms %.4f px, p95 %.4f px\n",
              errs.size(), mean, rms, p95);
  EXPECT_LT(std::abs(mean), 0.02);
  EXPECT_LT(rms, 0.05);
}

TEST(SynthRender, TruthIsConsistentWithTheImage) {
  for (bool distorted : {false, true}) {
    Scene s = stillScene();
    if (distorted)
      s.camera.distortion = {-0.22, 0.05, 0.001, -0.0005, 0};
    SceneRenderer R;
    R.configure(s, 640, 360);
    RenderedFrame f;
    R.render(0, 0.0, f);
    const FrameTruth &t = f.truth;
    EXPECT_TRUE(t.arm_in_view);
    EXPECT_EQ(t.rings.size(), 3u);
    EXPECT_EQ(t.connectors.size(), 3u);
    EXPECT_EQ(t.arm_pixel_count, (uint64_t)cv::countNonZero(f.mask));
    // Points inside the tube project inside the arm's silhouette.
    int inside = 0;
    for (const cv::Point2d &p : t.backbone_px) {
      if (!(p.x >= 1 && p.y >= 1 && p.x < f.mask.cols - 1 && p.y < f.mask.rows - 1))
        continue;
      ++inside;
      EXPECT_EQ(f.mask.at<uint8_t>((int)p.y, (int)p.x), 255) << p << " distorted " << distorted;
    }
    EXPECT_GT(inside, 50);
    for (const TruthRing &r : t.rings) {
      EXPECT_TRUE(r.in_view);
      EXPECT_GT(r.visible_fraction, 0.3);
      EXPECT_LT(r.visible_fraction, 0.7); // about half of a ring faces the camera
      const sf::CameraModel &c = t.camera;
      const cv::Point2d pc = c.project(cv::Point3d(r.center[0], r.center[1], r.center[2]));
      EXPECT_NEAR(cv::norm(pc - r.projected_center), 0, 1e-9);
      EXPECT_NEAR(cv::norm(r.normal), 1.0, 1e-12);
      // Camera-frame truth maps back onto the actual connector in sf_base.
      const cv::Vec3d base = t.camera_to_base.apply(r.center);
      EXPECT_NEAR(cv::norm(base - t.connectors[r.index].actual), 0, 1e-9);
    }
  }
}

TEST(SynthRender, SameSeedSameBitsDifferentSeedDifferentBits) {
  Scene s = fastScene(); // animated, with noise
  s.instrument.enabled = true;
  SceneRenderer A, B;
  A.configure(s, 320, 240);
  B.configure(s, 320, 240);
  RenderedFrame fa, fb;
  for (int i = 0; i < 3; ++i)
    A.render(i, i * 0.02, fa);
  A.render(7, 0.14, fa);
  B.render(7, 0.14, fb); // a fresh renderer, no history
  EXPECT_EQ(cv::norm(fa.bgr, fb.bgr, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(fa.mask, fb.mask, cv::NORM_INF), 0);
  s.seed = 2;
  SceneRenderer C;
  C.configure(s, 320, 240);
  RenderedFrame fc;
  C.render(7, 0.14, fc);
  EXPECT_GT(cv::norm(fa.bgr, fc.bgr, cv::NORM_L1), 1000);
}

TEST(SynthRender, ArmOutsideTheViewIsReportedAndNothingBreaks) {
  Scene s = stillScene();
  s.camera.target = s.camera.position - (s.camera.target - s.camera.position); // look away
  SceneRenderer R;
  R.configure(s, 320, 240);
  RenderedFrame f;
  R.render(0, 0, f);
  EXPECT_FALSE(f.truth.arm_in_view);
  EXPECT_EQ(f.truth.arm_pixel_count, 0u);
  for (const TruthRing &r : f.truth.rings) {
    EXPECT_FALSE(r.in_view);
    EXPECT_EQ(r.visible_fraction, 0);
    EXPECT_FALSE(r.edges[0].valid); // behind the camera: no ellipse
  }
  // Camera right next to the arm (mesh crosses the near plane), and inside the tube.
  for (const cv::Vec3d &pos : {cv::Vec3d(-9, 0, 20), cv::Vec3d(0, 0, 20)}) {
    Scene n = stillScene();
    n.camera.position = pos;
    n.camera.target = {0, 0, 80};
    n.camera.up = {-1, 0, 0};
    SceneRenderer Q;
    Q.configure(n, 160, 120);
    Q.render(0, 0, f);
    EXPECT_EQ(f.bgr.rows, 120);
  }
}

TEST(SynthRender, OddSizesAndExposureModes) {
  Scene s = fastScene();
  for (const cv::Size &sz :
       {cv::Size(1, 1), cv::Size(2, 2), cv::Size(321, 241), cv::Size(7, 480)}) {
    SceneRenderer R;
    R.configure(s, sz.width, sz.height);
    RenderedFrame f;
    R.render(3, 0.06, f);
    EXPECT_EQ(f.bgr.size(), sz);
    EXPECT_EQ(f.mask.size(), sz);
  }
  s.sensor.alternate = true;
  s.sensor.exposure_ratio = 4;
  s.sensor.noise_sigma = 0;
  s.animate = false;
  SceneRenderer R;
  R.configure(s, 320, 180);
  bool lng = false;
  EXPECT_DOUBLE_EQ(R.frameExposure(0, &lng), 1.0);
  EXPECT_TRUE(lng);
  EXPECT_DOUBLE_EQ(R.frameExposure(1, &lng), 0.25);
  EXPECT_FALSE(lng);
  RenderedFrame a, b;
  R.render(0, 0, a);
  R.render(1, 0, b);
  EXPECT_TRUE(a.truth.exposure_long);
  EXPECT_FALSE(b.truth.exposure_long);
  // Linear sensor: the short frame is a quarter of the long one where nothing clips.
  const cv::Scalar mb = cv::mean(b.bgr);
  EXPECT_LT(mb[2], 0.35 * cv::mean(a.bgr)[2] + 2);
  EXPECT_THROW(R.configure(s, 0, 10), std::runtime_error);
}

TEST(SynthRender, MotionBlurAndDiffuse) {
  Scene s = fastScene();
  s.sensor.motion_blur = 3;
  s.sensor.noise_sigma = 0;
  SceneRenderer R;
  R.configure(s, 320, 180);
  RenderedFrame f;
  RenderOptions o;
  o.diffuse = true;
  R.render(10, 0.2, f, o);
  ASSERT_FALSE(f.diffuse.empty());
  // The diffuse image is never brighter than the full one (specular only adds light).
  cv::Mat over;
  cv::compare(f.diffuse, f.bgr, over, cv::CMP_GT);
  EXPECT_LT(cv::countNonZero(over.reshape(1)), (int)(0.01 * over.total() * 3));
  EXPECT_GT(f.truth.arm_pixel_count, 100u);
}
