/* Unit tests of the highlight removers on synthetic scenes with exact diffuse truth (no file
 * input: the real benchmark photographs are only read by the benchmark). */
#include "specular_scenes.h"

#include "specular/despecular.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace sf::specular;

namespace {

const Method kMethods[] = {Method::ShenCai, Method::Miyazaki, Method::IntensityRatio};

cv::Mat run(Method m, const cv::Mat &in, bool inpaint = false, int alpha = -1,
            bool protect_white = true) {
  Despecular d;
  Despecular::Params p;
  p.method = m;
  p.inpaint = inpaint;
  p.protect_white = protect_white;
  d.setParams(p);
  cv::Mat out = in.clone();
  d.process(out, alpha);
  return out;
}

double maxAbsDiff(const cv::Mat &a, const cv::Mat &b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  double mx = 0;
  cv::minMaxLoc(d.reshape(1), nullptr, &mx);
  return mx;
}

} // namespace

TEST(MSpace, RotationRoundTripAndWhiteOnlyMovesIntensity) {
  const cv::Vec3f c(200, 60, 50), white(30, 30, 30);
  const cv::Vec3f m = rgbToM(c), back = mToRgb(m);
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(back[i], c[i], 1e-3);
  const cv::Vec3f ms = rgbToM(c + white);
  /* hue and saturation (m1, m2) unchanged, intensity m3 up by the white amount */
  EXPECT_NEAR(ms[0], m[0], 1e-4);
  EXPECT_NEAR(ms[1], m[1], 1e-4);
  EXPECT_NEAR(ms[2], m[2] + 30, 1e-4);
}

TEST(ShenCai, MatchesThePublishedFormulaOnAStill) {
  cv::Mat in = sf_test::addHighlights(sf_test::diffuseScene(200, 150, 2.0), 120);
  /* Independent computation of T_v (mean + 0.5 std with N-1) and of I - k beta. */
  cv::Mat mins(in.size(), CV_64F);
  for (int y = 0; y < in.rows; ++y)
    for (int x = 0; x < in.cols; ++x) {
      const cv::Vec3b p = in.at<cv::Vec3b>(y, x);
      mins.at<double>(y, x) = std::min({p[0], p[1], p[2]}) / 255.0;
    }
  cv::Scalar mean, sd;
  cv::meanStdDev(mins, mean, sd);
  const double n = (double)mins.total();
  const double tv = mean[0] + 0.5 * sd[0] * std::sqrt(n / (n - 1));

  ShenCai sc;
  sc.analyse(in);
  EXPECT_NEAR(sc.threshold(), tv, 1e-9);
  EXPECT_DOUBLE_EQ(sc.k(), std::clamp(sc.rawK(), 0.5, 1.2));
  cv::Mat out(in.size(), CV_32FC3);
  sc.apply(in, out, nullptr);
  double worst = 0;
  for (int y = 0; y < in.rows; ++y)
    for (int x = 0; x < in.cols; ++x) {
      const double beta = std::max(0.0, mins.at<double>(y, x) - tv);
      for (int c = 0; c < 3; ++c) {
        const double want = in.at<cv::Vec3b>(y, x)[c] / 255.0 - sc.k() * beta;
        worst = std::max(worst, std::fabs(want - out.at<cv::Vec3f>(y, x)[c]));
      }
    }
  EXPECT_LT(worst, 1e-5);
  /* The 8-bit path rounds the same result. */
  cv::Mat out8 = in.clone(), ref8;
  ShenCai sc8;
  sc8.analyse(in);
  sc8.apply(out8, out8, nullptr);
  out.convertTo(ref8, CV_8UC3, 255.0);
  EXPECT_LE(maxAbsDiff(out8, ref8), 1.0);
}

TEST(AllMethods, RemoveHighlightsFromASyntheticScene) {
  const cv::Mat diffuse = sf_test::diffuseScene(321, 240, 2.0);
  cv::Mat spec;
  const cv::Mat in = sf_test::addHighlights(diffuse, 120, &spec);
  const double before = sf_test::psnr01(in, diffuse);
  /* Each method must recover a clear part of the truth (at least +0.5 dB; measured: shen-cai
   * +3.3, miyazaki +1.9, intensity-ratio +6.9); the default must be the best. */
  double best_other = 0, ratio = 0;
  for (Method m : kMethods) {
    const double after = sf_test::psnr01(run(m, in), diffuse);
    SCOPED_TRACE(methodName(m));
    EXPECT_GT(after, before + 0.5);
    if (m == Method::IntensityRatio)
      ratio = after;
    else
      best_other = std::max(best_other, after);
  }
  EXPECT_GT(ratio, best_other);
  EXPECT_GT(ratio, before + 5.0);
  /* In the highlight lobes, the default removes most of the added light. */
  cv::Mat out = run(Method::IntensityRatio, in);
  double added = 0, left = 0;
  for (int y = 0; y < in.rows; ++y)
    for (int x = 0; x < in.cols; ++x)
      if (spec.at<float>(y, x) > 20)
        for (int c = 0; c < 3; ++c) {
          added += in.at<cv::Vec3b>(y, x)[c] - diffuse.at<cv::Vec3b>(y, x)[c];
          left += std::fabs((double)out.at<cv::Vec3b>(y, x)[c] - diffuse.at<cv::Vec3b>(y, x)[c]);
        }
  EXPECT_LT(left, 0.35 * added);
}

TEST(AllMethods, AllWhiteAllBlackAndFlatGreyAreUntouched) {
  for (Method m : kMethods)
    for (int v : {0, 255, 128})
      for (bool inpaint : {false, true}) {
        SCOPED_TRACE(std::string(methodName(m)) + " level " + std::to_string(v) +
                     (inpaint ? " inpaint" : ""));
        const cv::Mat in(37, 53, CV_8UC3, cv::Scalar(v, v, v));
        EXPECT_EQ(maxAbsDiff(run(m, in, inpaint), in), 0);
        cv::Mat f;
        Despecular d;
        Despecular::Params p;
        p.method = m;
        d.setParams(p);
        d.processFloat(in, f);
        EXPECT_TRUE(cv::checkRange(f));
      }
}

TEST(AllMethods, NoNaNOnNoise) {
  cv::Mat in(64, 67, CV_8UC3);
  cv::randu(in, 0, 256);
  for (Method m : kMethods) {
    cv::Mat f;
    Despecular d;
    Despecular::Params p;
    p.method = m;
    d.setParams(p);
    d.processFloat(in, f);
    EXPECT_TRUE(cv::checkRange(f)) << methodName(m);
  }
}

TEST(AllMethods, HighlightFreeImageColourShiftWithinStatedBounds) {
  /* Stated bounds (docs/despecular.md), mean |change| per channel in 8-bit levels and the
   * largest change, on a highlight-free tissue-like scene with noise std 2 levels:
   *   intensity-ratio: mean <= 1.0, max <= 8
   *   shen-cai:        mean <= 3.5, max <= 24 (the published method always lowers every pixel
   *                    whose min(R,G,B) is above T_v = mean + 0.5 std)
   *   miyazaki:        mean <= 2.0, max <= 64 (at edges between materials of different
   *                    intensity/saturation ratio). */
  const cv::Mat diffuse = sf_test::diffuseScene(321, 240, 2.0);
  const struct {
    Method m;
    double mean, max;
  } bounds[] = {
      {Method::IntensityRatio, 1.0, 8}, {Method::ShenCai, 3.5, 24}, {Method::Miyazaki, 2.0, 64}};
  for (const auto &b : bounds) {
    cv::Mat d;
    cv::absdiff(run(b.m, diffuse), diffuse, d);
    SCOPED_TRACE(methodName(b.m));
    EXPECT_LE(cv::mean(d.reshape(1))[0], b.mean);
    EXPECT_LE(maxAbsDiff(run(b.m, diffuse), diffuse), b.max);
  }
}

TEST(AllMethods, OddWidthsStridesAndTinyImages) {
  const cv::Mat scene = sf_test::addHighlights(sf_test::diffuseScene(400, 120, 2.0), 140);
  for (Method m : kMethods) {
    SCOPED_TRACE(methodName(m));
    /* A 321-pixel-wide view with the 400-pixel stride of its parent vs a continuous copy. */
    cv::Mat parent = scene.clone();
    cv::Mat view = parent(cv::Rect(37, 5, 321, 101));
    cv::Mat copy = view.clone();
    const cv::Mat outside_before = parent.colRange(0, 37).clone();
    Despecular a, b;
    Despecular::Params p;
    p.method = m;
    a.setParams(p);
    b.setParams(p);
    a.process(view);
    b.process(copy);
    EXPECT_EQ(maxAbsDiff(view, copy), 0);
    EXPECT_EQ(maxAbsDiff(parent.colRange(0, 37), outside_before), 0); /* no overrun */
    for (cv::Size s :
         {cv::Size(1, 1), cv::Size(2, 2), cv::Size(15, 1), cv::Size(1, 17), cv::Size(17, 3)}) {
      cv::Mat tiny = scene(cv::Rect(100, 50, s.width, s.height)).clone();
      EXPECT_NO_THROW(run(m, tiny, true));
    }
  }
}

TEST(AllMethods, FourByteLayoutsMatchThreeByteAndKeepTheFourthByte) {
  const cv::Mat scene = sf_test::addHighlights(sf_test::diffuseScene(321, 64, 2.0), 140);
  cv::Mat four;
  cv::cvtColor(scene, four, cv::COLOR_BGR2BGRA);
  four.reshape(1, four.rows * four.cols).col(3).setTo(77);
  for (Method m : kMethods) {
    SCOPED_TRACE(methodName(m));
    const cv::Mat out3 = run(m, scene);
    const cv::Mat out4 = run(m, four);
    cv::Mat colour4, pad;
    cv::cvtColor(out4, colour4, cv::COLOR_BGRA2BGR);
    cv::extractChannel(out4, pad, 3);
    EXPECT_EQ(maxAbsDiff(out3, colour4), 0);
    EXPECT_EQ(cv::countNonZero(pad != 77), 0);
    /* With a mask requested, alpha = 255 exactly where the mask says highlight. */
    Despecular d;
    Despecular::Params p;
    p.method = m;
    d.setParams(p);
    cv::Mat withmask = four.clone();
    const FrameReport rep = d.process(withmask, 3);
    cv::extractChannel(withmask, pad, 3);
    EXPECT_EQ(maxAbsDiff(pad, d.mask()), 0);
    EXPECT_GT(rep.highlight_fraction, 0.005);
    EXPECT_LT(rep.highlight_fraction, 0.5);
  }
}

TEST(Inpaint, FillsClippedCoresWithTheSurroundingColour) {
  const cv::Mat diffuse = sf_test::diffuseScene(321, 240, 2.0);
  const cv::Mat in = sf_test::addHighlights(diffuse, 300); /* cores clip at 255 */
  CoreInpaint probe;
  ASSERT_GT(probe.findCores(in), 50);
  for (Method m : kMethods) {
    SCOPED_TRACE(methodName(m));
    /* These cores are large (up to 0.5 % of the frame each): white-object protection would
     * keep them, so it is off here (docs/despecular.md: the two interact). */
    const cv::Mat plain = run(m, in, false, -1, false), filled = run(m, in, true, -1, false);
    /* error against the truth inside the cores */
    double e_plain = 0, e_fill = 0;
    int n = 0;
    for (int y = 0; y < in.rows; ++y)
      for (int x = 0; x < in.cols; ++x) {
        const cv::Vec3b p = in.at<cv::Vec3b>(y, x);
        if (std::min({p[0], p[1], p[2]}) < 250)
          continue;
        ++n;
        for (int c = 0; c < 3; ++c) {
          e_plain +=
              std::fabs((double)plain.at<cv::Vec3b>(y, x)[c] - diffuse.at<cv::Vec3b>(y, x)[c]);
          e_fill +=
              std::fabs((double)filled.at<cv::Vec3b>(y, x)[c] - diffuse.at<cv::Vec3b>(y, x)[c]);
        }
      }
    ASSERT_GT(n, 0);
    /* The filled cores are much closer to the truth than the grey left by the separation
     * alone, and within 20 levels on average (one core sits 13 px from a material edge and
     * the truth is shaded: a fill from the surroundings cannot be exact there; measured
     * 15-19 levels). */
    EXPECT_LT(e_fill / (3 * n), 20.0);
    EXPECT_LT(e_fill, 0.5 * e_plain);
  }
}

TEST(Video, StatisticsFromThePreviousFrameMatchExactOnes) {
  const cv::Mat diffuse = sf_test::diffuseScene(321, 240, 2.0);
  const cv::Mat in = sf_test::addHighlights(diffuse, 120);
  for (Method m : kMethods) {
    SCOPED_TRACE(methodName(m));
    Despecular d;
    Despecular::Params p;
    p.method = m;
    d.setParams(p);
    cv::Mat first = in.clone(), second = in.clone(), third = in.clone();
    d.process(first);  /* exact statistics of this frame */
    d.process(second); /* statistics of the previous (identical) frame */
    d.process(third);
    const double a = sf_test::psnr01(first, diffuse), b = sf_test::psnr01(second, diffuse),
                 c = sf_test::psnr01(third, diffuse);
    EXPECT_NEAR(b, a, 0.5);
    EXPECT_NEAR(c, a, 0.5);
  }
}

TEST(Video, MethodSwitchUsesExactStatisticsOnTheNextFrame) {
  const cv::Mat a = sf_test::addHighlights(sf_test::diffuseScene(160, 120, 2.0, 1), 120);
  const cv::Mat b = sf_test::addHighlights(sf_test::diffuseScene(160, 120, 2.0, 2), 90);
  for (Method from : kMethods)
    for (Method to : kMethods) {
      if (from == to)
        continue;
      Despecular d;
      Despecular::Params p;
      p.method = from;
      d.setParams(p);
      cv::Mat x = a.clone();
      d.process(x);
      p.method = to;
      d.setParams(p);
      cv::Mat y = b.clone();
      d.process(y);
      EXPECT_EQ(maxAbsDiff(y, run(to, b)), 0) << methodName(from) << " -> " << methodName(to);
    }
}

TEST(WhiteObjects, LargeWhiteInstrumentIsLeftAloneSmallHighlightsAreNot) {
  const cv::Mat diffuse = sf_test::diffuseScene(321, 240, 2.0);
  cv::Mat truth = diffuse.clone();
  /* a white instrument shaft (8 % of the frame), diffuse and partly clipped */
  cv::rectangle(truth, cv::Rect(150, 0, 26, 240), cv::Scalar(235, 240, 245), cv::FILLED);
  cv::rectangle(truth, cv::Rect(158, 0, 8, 240), cv::Scalar(255, 255, 255), cv::FILLED);
  const cv::Mat in = sf_test::addHighlights(truth, 60);
  const cv::Rect shaft(152, 0, 22, 240);
  for (Method m : kMethods) {
    SCOPED_TRACE(methodName(m));
    const cv::Mat on = run(m, in, true, -1, true), off = run(m, in, true, -1, false);
    /* protected: the shaft keeps its input pixels exactly */
    EXPECT_EQ(maxAbsDiff(on(shaft), in(shaft)), 0);
    /* unprotected, the methods darken it (the failure the protection exists for) */
    EXPECT_GT(maxAbsDiff(off(shaft), in(shaft)), 20);
    /* the tissue highlights elsewhere are still removed (miyazaki's edge darkening outweighs
     * its gain on these weak 60-level lobes: measured 31.0 vs 34.0 dB, so it is not held to
     * this) */
    if (m != Method::Miyazaki) {
      EXPECT_GT(sf_test::psnr01(on, truth), sf_test::psnr01(in, truth) + 0.5);
    }
  }
}

namespace {

/* Miyazaki as written in docs/despecular.md, straightforwardly: a 3x3 rotation into M space per
 * pixel (double precision), q = m3 / s, the minimum of q over the (2r+1)^2 window clipped to the
 * image (pixels with s < floor do not vote), m3_d = min(m3, (1 + tol) q_d s), the inverse
 * rotation, rounded to 8 bits. */
cv::Mat miyazakiReference(const cv::Mat &in, int r, double s_floor, double tol) {
  const double k = std::sqrt(3.0) / 2;
  const cv::Matx33d M(1, -0.5, -0.5, 0, k, -k, 1.0 / 3, 1.0 / 3, 1.0 / 3);
  const cv::Matx33d Minv = M.inv();
  const int cn = in.channels();
  cv::Mat m(in.size(), CV_64FC3), q(in.size(), CV_64F);
  for (int y = 0; y < in.rows; ++y)
    for (int x = 0; x < in.cols; ++x) {
      const uint8_t *p = in.ptr<uint8_t>(y) + x * cn;
      const cv::Vec3d v = M * cv::Vec3d(p[0], p[1], p[2]);
      m.at<cv::Vec3d>(y, x) = v;
      const double s = std::hypot(v[0], v[1]);
      q.at<double>(y, x) = s >= s_floor ? v[2] / s : HUGE_VAL;
    }
  cv::Mat out = in.clone();
  for (int y = 0; y < in.rows; ++y)
    for (int x = 0; x < in.cols; ++x) {
      double qd = HUGE_VAL;
      for (int yy = std::max(0, y - r); yy <= std::min(in.rows - 1, y + r); ++yy)
        for (int xx = std::max(0, x - r); xx <= std::min(in.cols - 1, x + r); ++xx)
          qd = std::min(qd, q.at<double>(yy, xx));
      cv::Vec3d v = m.at<cv::Vec3d>(y, x);
      if (qd != HUGE_VAL)
        v[2] = std::min(v[2], (1 + tol) * qd * std::hypot(v[0], v[1]));
      const cv::Vec3d rgb = Minv * v;
      uint8_t *o = out.ptr<uint8_t>(y) + x * cn;
      for (int c = 0; c < 3; ++c)
        o[c] = cv::saturate_cast<uint8_t>(rgb[c]);
    }
  return out;
}

} // namespace

TEST(Miyazaki, StreamingPathMatchesTheStraightforwardFormulation) {
  /* The fast path keeps q in 1/1024 (the window minimum runs on 16-bit values) and s as a float
   * from a reciprocal-square-root estimate (relative error below 6e-5 with AVX-512): the removed
   * amount carries at most 0.13 + 0.02 levels of error, so after rounding to 8 bits a value may
   * differ from the double-precision result by one level, and only where the exact amount lies
   * that close to a rounding boundary (a few percent of all values). Radius 7 takes the
   * single-row vertical minimum, the others the two-row one; the odd height (133) ends on an
   * unpaired row. */
  const cv::Mat scene = sf_test::addHighlights(sf_test::diffuseScene(400, 150, 2.0), 140);
  for (int cn : {3, 4})
    for (int r : {0, 1, 3, 5, 7}) /* 7: the run-time window length */
      for (double tol : {0.0, 0.1}) {
        SCOPED_TRACE("channels " + std::to_string(cn) + " radius " + std::to_string(r) +
                     " tolerance " + std::to_string(tol));
        cv::Mat parent;
        if (cn == 4)
          cv::cvtColor(scene, parent, cv::COLOR_BGR2BGRA);
        else
          parent = scene.clone();
        /* odd width, odd height, the parent's stride */
        cv::Mat view = parent(cv::Rect(13, 7, 321, 133));
        const cv::Mat want = miyazakiReference(view, r, 5.0, tol);
        Miyazaki my;
        Miyazaki::Params mp;
        mp.radius = r;
        mp.tolerance = tol;
        my.setParams(mp);
        cv::Mat removed;
        cv::Mat out = view.clone();
        my.apply(view, out, &removed); /* out of place */
        my.apply(view, view, nullptr); /* in place, on the view of the parent */
        EXPECT_EQ(maxAbsDiff(view, out), 0);
        EXPECT_LE(maxAbsDiff(out, want), 1);
        cv::Mat d;
        cv::absdiff(out, want, d);
        EXPECT_GE(cv::countNonZero(d.reshape(1) == 0), 0.97 * d.total() * cn);
        /* the removed amount is what came off every colour channel (where nothing clipped) */
        const cv::Mat orig = (cn == 4 ? [&] {
          cv::Mat t;
          cv::cvtColor(scene, t, cv::COLOR_BGR2BGRA);
          return t;
        }()
                                      : scene)(cv::Rect(13, 7, 321, 133));
        int bad = 0;
        for (int y = 0; y < out.rows; ++y)
          for (int x = 0; x < out.cols; ++x)
            for (int c = 0; c < 3; ++c) {
              const int o = out.ptr<uint8_t>(y)[x * cn + c], i = orig.ptr<uint8_t>(y)[x * cn + c];
              if (o > 0)
                bad += i - o != removed.at<uint8_t>(y, x);
            }
        EXPECT_EQ(bad, 0);
      }
}

TEST(Miyazaki, OneRowAndOneColumnImages) {
  const cv::Mat scene = sf_test::addHighlights(sf_test::diffuseScene(64, 48, 2.0), 140);
  for (cv::Rect rc : {cv::Rect(3, 20, 50, 1), cv::Rect(30, 0, 1, 48), cv::Rect(10, 10, 2, 3)}) {
    const cv::Mat in = scene(rc).clone();
    Miyazaki my;
    cv::Mat out = in.clone();
    my.apply(in, out, nullptr);
    EXPECT_LE(maxAbsDiff(out, miyazakiReference(in, 3, 5.0, 0.1)), 1) << rc;
  }
}

TEST(SparseComponents, SameRegionsAsOpenCV) {
  /* The same regions (pixels, boxes, areas) as cv::connectedComponentsWithStats; only the
   * numbering may differ (OpenCV's block-based scan numbers in its own order). */
  cv::RNG rng(7);
  for (double density : {0.0, 0.01, 0.1, 0.5, 0.9, 1.0})
    for (cv::Size sz : {cv::Size(240, 135), cv::Size(1, 1), cv::Size(1, 9), cv::Size(13, 1)}) {
      SCOPED_TRACE("density " + std::to_string(density) + " size " + std::to_string(sz.width) +
                   "x" + std::to_string(sz.height));
      cv::Mat m(sz, CV_8UC1);
      for (int y = 0; y < m.rows; ++y)
        for (int x = 0; x < m.cols; ++x)
          m.at<uint8_t>(y, x) = rng.uniform(0.0, 1.0) < density ? 1 : 0;
      cv::Mat labels, stats, cents;
      const int n = cv::connectedComponentsWithStats(m, labels, stats, cents, 8, CV_32S);
      SparseComponents sc;
      ASSERT_EQ(sc.label(m), n - 1);
      std::vector<int> to_cv(n, -1), from_cv(n, -1);
      int inconsistent = 0;
      for (int y = 0; y < m.rows; ++y)
        for (int x = 0; x < m.cols; ++x) {
          const int a = sc.labels().at<int>(y, x), b = labels.at<int>(y, x);
          if ((a == 0) != (b == 0)) {
            ++inconsistent;
            continue;
          }
          if (to_cv[a] < 0)
            to_cv[a] = b;
          if (from_cv[b] < 0)
            from_cv[b] = a;
          inconsistent += to_cv[a] != b || from_cv[b] != a;
        }
      EXPECT_EQ(inconsistent, 0);
      for (int i = 1; i < n; ++i) {
        const int j = to_cv[i];
        ASSERT_GT(j, 0);
        const cv::Rect want(stats.at<int>(j, cv::CC_STAT_LEFT), stats.at<int>(j, cv::CC_STAT_TOP),
                            stats.at<int>(j, cv::CC_STAT_WIDTH),
                            stats.at<int>(j, cv::CC_STAT_HEIGHT));
        EXPECT_EQ(sc.region(i).box(), want);
        EXPECT_EQ(sc.region(i).area, stats.at<int>(j, cv::CC_STAT_AREA));
      }
    }
}

TEST(Inpaint, CoreMaskCountAndBoxMatchOpenCV) {
  /* The one-pass core finder against cv::inRange and cv::boundingRect, on an odd width, with
   * cores at the image edges, for 3 and 4 bytes per pixel. */
  cv::Mat in = sf_test::addHighlights(sf_test::diffuseScene(333, 71, 2.0), 300);
  in.at<cv::Vec3b>(0, 332) = cv::Vec3b(255, 255, 255);
  in.at<cv::Vec3b>(70, 0) = cv::Vec3b(251, 252, 250);
  for (int cn : {3, 4})
    for (int level : {250, 200, 0}) {
      SCOPED_TRACE("channels " + std::to_string(cn) + " level " + std::to_string(level));
      cv::Mat img = in;
      if (cn == 4)
        cv::cvtColor(in, img, cv::COLOR_BGR2BGRA);
      CoreInpaint ci;
      CoreInpaint::Params p;
      p.clip_level = level;
      ci.setParams(p);
      const int n = ci.findCores(img);
      cv::Mat want;
      cv::inRange(in, cv::Scalar(level, level, level), cv::Scalar(255, 255, 255), want);
      EXPECT_EQ(n, cv::countNonZero(want));
      EXPECT_EQ(ci.roi(), cv::boundingRect(want));
    }
}

namespace {

/* A matte white braided tube lying across tissue, lit from above: bright on top, grey at the
 * bottom, cut by a saturated green ring, the part beyond the ring farther from the light (no
 * pixel of it is bright enough to seed a white region by itself). A specular stripe runs
 * along the lit top. @tube gets the tube's pixels, @spec the specular levels added. */
cv::Mat whiteTubeScene(cv::Mat *truth, cv::Mat *tube, cv::Mat *spec) {
  const int w = 640, h = 360;
  const cv::Mat tissue = sf_test::diffuseScene(w, h, 0.0, 7);
  *truth = tissue.clone();
  *tube = cv::Mat::zeros(h, w, CV_8UC1);
  *spec = cv::Mat::zeros(h, w, CV_32FC1);
  const double cy = 180, r = 40;
  const cv::Vec3d albedo(0.76, 0.79, 0.80); /* BGR of a white sleeve */
  for (int y = 0; y < h; ++y)
    for (int x = 40; x < 600; ++x) {
      const double v = (y - cy) / r;
      if (std::fabs(v) >= 1)
        continue;
      tube->at<uint8_t>(y, x) = 255;
      const double nz = std::sqrt(1 - v * v);
      /* light from above and in front; the far part (x > 330) gets 45 % of it */
      const double lit = std::max(0.0, 0.55 * nz - 0.45 * v) * (x > 330 ? 0.45 : 1.0);
      const double braid = 1.0 + 0.15 * std::sin(x * 0.9) * std::sin(y * 0.9);
      cv::Vec3b &p = truth->at<cv::Vec3b>(y, x);
      if (x >= 310 && x < 330) {
        p = cv::Vec3b(cv::saturate_cast<uint8_t>(40 * lit + 10),
                      cv::saturate_cast<uint8_t>(200 * lit + 20),
                      cv::saturate_cast<uint8_t>(50 * lit + 10));
        continue;
      }
      for (int c = 0; c < 3; ++c)
        p[c] = cv::saturate_cast<uint8_t>(255 * albedo[c] * (0.12 + lit) * braid);
      /* a compact lobe along the lit top of the near part only */
      if (x < 310) {
        const double s = 120 * std::exp(-std::pow((v + 0.45) / 0.12, 2));
        spec->at<float>(y, x) = (float)s;
      }
    }
  cv::Mat in(truth->size(), CV_8UC3);
  cv::RNG rng(11);
  cv::Mat noise(truth->size(), CV_32FC3);
  rng.fill(noise, cv::RNG::NORMAL, 0, 2.0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        in.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uint8_t>(
            truth->at<cv::Vec3b>(y, x)[c] + spec->at<float>(y, x) + noise.at<cv::Vec3f>(y, x)[c]);
  /* highlights on the tissue too, outside the tube */
  cv::Mat tissue_spec;
  const cv::Mat with = sf_test::addHighlights(in, 120, &tissue_spec);
  with.copyTo(in, *tube == 0);
  cv::Mat add = tissue_spec.clone();
  add.setTo(0, *tube);
  *spec += add;
  return in;
}

} // namespace

TEST(WhiteObjects, MatteWhiteTubeWithHighlightKeepsItsDiffusePart) {
  cv::Mat truth, tube, spec;
  const cv::Mat in = whiteTubeScene(&truth, &tube, &spec);
  /* the tube's diffuse part: tube pixels with (almost) no specular light added */
  const cv::Mat diffuse_part = tube & (spec < 1.0f);
  ASSERT_GT(cv::countNonZero(diffuse_part), 30000);
  for (Method m : kMethods) {
    SCOPED_TRACE(methodName(m));
    const cv::Mat on = run(m, in, false, -1, true), off = run(m, in, false, -1, false);
    cv::Mat d_on, d_off;
    cv::absdiff(on, in, d_on);
    cv::absdiff(off, in, d_off);
    const cv::Scalar ch_on = cv::mean(d_on, diffuse_part), ch_off = cv::mean(d_off, diffuse_part);
    /* unprotected, the sleeve is darkened (the failure) ... */
    EXPECT_GT((ch_off[0] + ch_off[1] + ch_off[2]) / 3, 8.0);
    /* ... protected, its diffuse part keeps its input pixels, including the shaded far part
     * beyond the ring, which has no bright pixel of its own */
    EXPECT_LT((ch_on[0] + ch_on[1] + ch_on[2]) / 3, 0.25);
    const cv::Mat far_part = diffuse_part.clone();
    far_part.colRange(0, 340).setTo(0);
    EXPECT_EQ(maxAbsDiff(on.clone().setTo(0, far_part == 0), in.clone().setTo(0, far_part == 0)),
              0);
  }
  /* and the highlights on the tissue are still removed (the default method) */
  const cv::Mat on = run(Method::IntensityRatio, in, false, -1, true);
  cv::Mat t_on = on.clone(), t_in = in.clone(), t_truth = truth.clone();
  t_on.setTo(0, tube);
  t_in.setTo(0, tube);
  t_truth.setTo(0, tube);
  EXPECT_GT(sf_test::psnr01(t_on, t_truth), sf_test::psnr01(t_in, t_truth) + 0.5);
}
