/* Unit tests of src/hdr: pair analysis, the hsv (design document) merge, the fast fusion,
 * motion fallback, layouts and odd sizes, and the MEF-SSIM implementation of the benchmark. */
#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "exposure_pairs.h"
#include "hdr/hdr_merge.h"
#include "mef_ssim.h"

using namespace sf::hdr;
using sfhdrtest::makePair;
using sfhdrtest::PairSpec;

namespace {

double maxAbsDiff(const cv::Mat &a, const cv::Mat &b) {
  double m = 0;
  cv::minMaxLoc(cv::abs(a.reshape(1) - b.reshape(1)), nullptr, &m);
  cv::Mat d;
  cv::absdiff(a, b, d);
  cv::minMaxLoc(d.reshape(1), nullptr, &m);
  return m;
}

cv::Mat merge(const cv::Mat &l, const cv::Mat &s, Method method, bool deghost = true,
              MergeStats *st = nullptr) {
  HdrMerger m;
  MergeParams p;
  p.method = method;
  p.deghost = deghost;
  cv::Mat out(l.size(), l.type());
  m.merge(l, s, 0, p, out, st);
  return out;
}

cv::Mat lumaOf(const cv::Mat &bgr) {
  cv::Mat g;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  g.convertTo(g, CV_32F);
  return g;
}

} // namespace

TEST(PairAnalysis, ExposureRatioAndImf) {
  PairSpec spec;
  spec.ratio = 6.0;
  const auto p = makePair(spec);
  PairAnalyzer an;
  PairAnalysis a;
  an.analyze(p.long_img, p.short_img, 0, PairAnalysisParams(), true, a);
  /* gamma 1/2.2: the 8-bit level ratio of unclipped pixels is 6^(1/2.2) = 2.26 */
  EXPECT_NEAR(a.exposure_ratio, std::pow(6.0, 1 / 2.2), 0.15);
  /* IMF at short level 60 predicts the long level: 255 * (6 (60/255)^2.2)^(1/2.2) = 135.8 */
  EXPECT_NEAR(a.imf[60], 60 * std::pow(6.0, 1 / 2.2), 6.0);
  for (int v = 1; v < 256; ++v)
    ASSERT_GE(a.imf[v], a.imf[v - 1]);
  EXPECT_LT(a.motion_fraction, 0.01) << "static scene must not be flagged as moving";
}

TEST(PairAnalysis, MotionIsFlagged) {
  PairSpec spec;
  spec.motion_px = 24;
  const auto p = makePair(spec);
  PairAnalyzer an;
  PairAnalysis a;
  an.analyze(p.long_img, p.short_img, 0, PairAnalysisParams(), true, a);
  /* the cells where the arm is in one frame but not the other must be flagged */
  cv::Mat ghost = p.arm_long ^ p.arm_short;
  cv::Mat cells;
  cv::resize(ghost, cells, a.low, 0, 0, cv::INTER_AREA);
  cv::Mat must = cells > 128;
  const int n = cv::countNonZero(must);
  ASSERT_GT(n, 20);
  const int hit = cv::countNonZero(must & a.motion);
  EXPECT_GE(hit, 0.9 * n) << hit << " of " << n << " ghost cells flagged";
  EXPECT_LT(a.motion_fraction, 0.25);
}

TEST(PairAnalysis, MeanLumaTellsLongFromShort) {
  const auto p = makePair(PairSpec());
  EXPECT_GT(meanLuma(p.long_img, 0), 1.5 * meanLuma(p.short_img, 0));
}

TEST(Fusion, IdenticalExposuresGiveInputBack) {
  const auto p = makePair(PairSpec());
  for (const cv::Mat *img : {&p.long_img, &p.short_img}) {
    const cv::Mat out = merge(*img, *img, Method::Fusion);
    EXPECT_LE(maxAbsDiff(out, *img), 1.0);
  }
}

TEST(Hsv, IdenticalExposuresGiveInputBack) {
  const auto p = makePair(PairSpec());
  MergeStats st;
  const cv::Mat out = merge(p.long_img, p.long_img, Method::Hsv, true, &st);
  EXPECT_TRUE(st.passthrough);
  EXPECT_EQ(maxAbsDiff(out, p.long_img), 0.0);
}

TEST(Fusion, ReducesClippingAndKeepsHighlightDetail) {
  const auto p = makePair(PairSpec());
  const cv::Mat out = merge(p.long_img, p.short_img, Method::Fusion);
  const double over_l = sfhdrtest::overFraction(p.long_img);
  const double over_f = sfhdrtest::overFraction(out);
  ASSERT_GT(over_l, 0.01) << "test pair must have clipped highlights";
  EXPECT_LT(over_f, 0.2 * over_l);
  EXPECT_LT(sfhdrtest::underFraction(out), sfhdrtest::underFraction(p.short_img) + 1e-9);
  /* where the long frame is clipped, the fused luma must follow the short frame's structure */
  cv::Mat clipped = lumaOf(p.long_img) >= 252;
  cv::erode(clipped, clipped, cv::Mat::ones(5, 5, CV_8U));
  ASSERT_GT(cv::countNonZero(clipped), 200);
  cv::Mat ls = lumaOf(p.short_img), lf = lumaOf(out);
  cv::Scalar ms, ss, mf, sf_;
  cv::meanStdDev(ls, ms, ss, clipped);
  cv::meanStdDev(lf, mf, sf_, clipped);
  EXPECT_GT(sf_[0], 0.5 * ss[0]) << "highlight detail lost";
  /* Pearson correlation of short and fused luma inside the clipped region */
  cv::Mat a = ls - ms[0], b = lf - mf[0], mask;
  clipped.convertTo(mask, CV_32F, 1.0 / 255.0);
  cv::Mat prod = a.mul(b);
  const double num = cv::sum(prod.mul(mask))[0];
  const double corr = num / (ss[0] * sf_[0] * cv::countNonZero(clipped));
  EXPECT_GT(corr, 0.8);
}

/* The scene is mostly well exposed in the long frame, so the long frame alone already scores
 * high; the fusion must clearly beat the short frame and stay within 0.01 of MergeMertens
 * (the benchmark reports the exact figures on more pairs). */
TEST(Fusion, MefSsimCloseToMergeMertens) {
  const auto p = makePair(PairSpec());
  const cv::Mat out = merge(p.long_img, p.short_img, Method::Fusion);
  const std::vector<cv::Mat> src{p.long_img, p.short_img};
  const double qf = sfhdrtest::mefSsim(src, out);
  cv::Mat fm, om;
  cv::createMergeMertens()->process(src, fm);
  fm.convertTo(om, CV_8UC3, 255.0);
  const double qm = sfhdrtest::mefSsim(src, om);
  EXPECT_GT(qf, sfhdrtest::mefSsim(src, p.short_img) + 0.03);
  EXPECT_GT(qf, qm - 0.01) << "fusion " << qf << " MergeMertens " << qm;
}

/* Moving arm: where the arm is in only one of the two frames, the output must show one frame
 * (the long one), not a mix; without deghosting the same measure must fail, so the test
 * can tell. */
TEST(Fusion, MovingSceneLeavesNoDoubleEdges) {
  PairSpec spec;
  spec.motion_px = 24;
  const auto p = makePair(spec);
  const cv::Mat ghost = p.arm_long ^ p.arm_short;
  const cv::Mat ll = lumaOf(p.long_img);
  for (Method m : {Method::Fusion, Method::Hsv}) {
    const cv::Mat on = merge(p.long_img, p.short_img, m, true);
    const cv::Mat off = merge(p.long_img, p.short_img, m, false);
    /* compare against the long frame brought to the output's tone: the same method run on
     * the long frame paired with itself is not meaningful, so use a per-image gain fitted on
     * the static, unclipped part */
    auto ghostError = [&](const cv::Mat &out) {
      cv::Mat lo = lumaOf(out);
      cv::Mat stat = (ghost == 0) & (ll < 240) & (ll > 20);
      const double gain = cv::mean(lo, stat)[0] / cv::mean(ll, stat)[0];
      cv::Mat d = cv::abs(lo - gain * ll);
      return cv::mean(d, ghost)[0];
    };
    const double e_on = ghostError(on), e_off = ghostError(off);
    SCOPED_TRACE(m == Method::Fusion ? "fusion" : "hsv");
    EXPECT_LT(e_on, 8.0);
    if (m == Method::Fusion) {
      EXPECT_GT(e_off, 2 * e_on) << "the ghost measure does not see ghosts";
    }
  }
}

TEST(Hsv, FollowsTheDesignDocument) {
  const auto p = makePair(PairSpec());
  HdrMerger m;
  MergeParams prm;
  prm.method = Method::Hsv;
  prm.deghost = false;
  cv::Mat out(p.long_img.size(), p.long_img.type());
  m.merge(p.long_img, p.short_img, 0, prm, out);
  /* outside the white areas: long scaled by 255 / (510 - dark) */
  std::vector<cv::Mat> ch;
  cv::split(p.long_img, ch);
  cv::Mat vl = cv::max(ch[0], cv::max(ch[1], ch[2]));
  cv::Mat nl = cv::min(ch[0], cv::min(ch[1], ch[2]));
  cv::Mat dark_area = vl < 200;
  cv::split(p.short_img, ch);
  cv::Mat vs = cv::max(ch[0], cv::max(ch[1], ch[2]));
  double vmin;
  cv::minMaxLoc(vs, &vmin);
  const double k = 255.0 / (510.0 - 0.0 - vmin);
  /* dark level is a low quantile, >= the minimum; the scale is within [k, 255/255] */
  cv::Mat lf, of;
  p.long_img.convertTo(lf, CV_32FC3);
  out.convertTo(of, CV_32FC3);
  const double ratio = cv::mean(of, dark_area)[0] / cv::mean(lf, dark_area)[0];
  EXPECT_GE(ratio, k - 0.01);
  EXPECT_LE(ratio, 0.75);
  /* inside the white areas the output must vary with the short image (it adds V_short) */
  cv::Mat white = (vl >= 250) & (nl >= 200);
  cv::erode(white, white, cv::Mat::ones(3, 3, CV_8U));
  ASSERT_GT(cv::countNonZero(white), 100);
  cv::Scalar mo, so;
  cv::meanStdDev(lumaOf(out), mo, so, white);
  EXPECT_GT(so[0], 5.0);
  EXPECT_LE(sfhdrtest::overFraction(out), 0.001);
}

TEST(Layouts, AllPackedFormatsGiveTheSameResult) {
  const auto p = makePair(PairSpec());
  for (Method method : {Method::Fusion, Method::Hsv}) {
    const cv::Mat ref = merge(p.long_img, p.short_img, method);
    struct L {
      int ch, off;
      bool swap;
    } layouts[] = {{3, 0, true}, {4, 0, false}, {4, 0, true}, {4, 1, false}, {4, 1, true}};
    for (const L &l : layouts) {
      const cv::Mat a = sfhdrtest::toLayout(p.long_img, l.ch, l.off, l.swap);
      const cv::Mat b = sfhdrtest::toLayout(p.short_img, l.ch, l.off, l.swap);
      HdrMerger m;
      MergeParams prm;
      prm.method = method;
      cv::Mat out(a.size(), a.type());
      m.merge(a, b, l.off, prm, out);
      const cv::Mat expect = sfhdrtest::toLayout(ref, l.ch, l.off, l.swap);
      EXPECT_EQ(maxAbsDiff(out, expect), 0.0) << l.ch << " " << l.off << " " << l.swap;
    }
  }
}

TEST(OddSizes, NoCrashAndIdentity) {
  const cv::Size sizes[] = {{1, 1}, {2, 3}, {321, 7}, {3, 200}, {17, 9}};
  for (const cv::Size &s : sizes) {
    PairSpec spec;
    spec.size = s;
    const auto p = makePair(spec);
    for (Method m : {Method::Fusion, Method::Hsv}) {
      const cv::Mat out = merge(p.long_img, p.short_img, m);
      ASSERT_EQ(out.size(), s);
      const cv::Mat same = merge(p.long_img, p.long_img, m);
      EXPECT_LE(maxAbsDiff(same, p.long_img), 1.0) << s;
    }
  }
}

TEST(MefSsim, SanityOfTheMetric) {
  /* a textured image: itself scores 1, a blurred copy less, an unrelated image far less */
  cv::Mat tex(360, 640, CV_8UC3), other(360, 640, CV_8UC3);
  cv::randu(tex, 0, 255);
  cv::GaussianBlur(tex, tex, cv::Size(0, 0), 1.5);
  cv::randu(other, 0, 255);
  cv::GaussianBlur(other, other, cv::Size(0, 0), 1.5);
  const std::vector<cv::Mat> one{tex};
  EXPECT_NEAR(sfhdrtest::mefSsim(one, tex), 1.0, 1e-3);
  cv::Mat blur;
  cv::GaussianBlur(tex, blur, cv::Size(0, 0), 2.0);
  EXPECT_LT(sfhdrtest::mefSsim(one, blur), 0.9);
  EXPECT_LT(sfhdrtest::mefSsim(one, other), 0.5);
  /* two sources: the higher-contrast one scores better than the flattened one */
  cv::Mat flat = tex * 0.3 + cv::Scalar::all(90);
  const std::vector<cv::Mat> two{tex, flat};
  EXPECT_GT(sfhdrtest::mefSsim(two, tex), sfhdrtest::mefSsim(two, flat) + 0.1);
}

/* The AVX2 build of the fusion row kernels must give exactly the portable build's output
 * (same integer maths), on whole frames of every layout, with motion and clipping, on sizes
 * that exercise the 32- and 16-pixel steps and the scalar tails. */
TEST(FusionKernels, Avx2EqualsPortableBitExact) {
  const FusionKernels *avx2 = fusionKernelsAvx2();
  if (!avx2)
    GTEST_SKIP() << "no AVX2 build or CPU without AVX2";
  struct Case {
    cv::Size size;
    int motion;
  };
  for (const Case c : {Case{{640, 360}, 0}, Case{{640, 360}, 20}, Case{{321, 97}, 0},
                       Case{{47, 33}, 8}, Case{{1, 1}, 0}}) {
    PairSpec spec;
    spec.size = c.size;
    spec.motion_px = c.motion;
    spec.ratio = 8.0;
    const auto pair = makePair(spec);
    for (const auto &[nch, off] : {std::pair<int, int>{3, 0}, {4, 0}, {4, 1}}) {
      const cv::Mat l =
          nch == 3 ? pair.long_img : sfhdrtest::toLayout(pair.long_img, 4, off, false);
      const cv::Mat s =
          nch == 3 ? pair.short_img : sfhdrtest::toLayout(pair.short_img, 4, off, false);
      cv::Mat o1(l.size(), l.type()), o2(l.size(), l.type());
      HdrMerger a, b;
      MergeParams p;
      p.method = Method::Fusion;
      a.useFusionKernels(&fusionKernelsBaseline());
      b.useFusionKernels(avx2);
      a.merge(l, s, off, p, o1);
      b.merge(l, s, off, p, o2);
      EXPECT_EQ(maxAbsDiff(o1, o2), 0.0)
          << c.size << " motion " << c.motion << " channels " << nch << " offset " << off;
    }
  }
  /* the kernels one by one, on random data with odd lengths */
  cv::RNG rng(5);
  for (int n : {1, 15, 16, 17, 31, 32, 33, 100, 1921}) {
    std::vector<int16_t> x(n), y(n), d1(n), d2(n);
    for (int i = 0; i < n; ++i) {
      x[i] = static_cast<int16_t>(rng.uniform(-2000, 2000));
      y[i] = static_cast<int16_t>(rng.uniform(-2000, 2000));
    }
    for (int t : {0, 1, 77, 128, 255}) {
      fusionKernelsBaseline().lerp(x.data(), y.data(), t, d1.data(), n);
      avx2->lerp(x.data(), y.data(), t, d2.data(), n);
      EXPECT_EQ(d1, d2) << n << " " << t;
    }
    std::vector<uint8_t> src(n);
    for (auto &v : src)
      v = static_cast<uint8_t>(rng.uniform(0, 256));
    std::vector<uint16_t> a1(n, 7), a2(n, 7);
    fusionKernelsBaseline().accumulate(src.data(), a1.data(), n);
    avx2->accumulate(src.data(), a2.data(), n);
    EXPECT_EQ(a1, a2) << n;
  }
}

/* blockThumbnail (SIMD cell sums for 8-pixel cells, scalar for partial cells) against a plain
 * per-cell mean of the same rows, for every layout and widths with and without a partial last
 * cell; also the motion pass's per-cell clip fractions against a direct count. */
TEST(PairAnalysis, ThumbnailAndClipFractionsMatchDirectSums) {
  cv::RNG rng(11);
  for (const cv::Size sz : {cv::Size(64, 16), cv::Size(321, 37), cv::Size(9, 8), cv::Size(7, 5)}) {
    cv::Mat bgr(sz, CV_8UC3);
    rng.fill(bgr, cv::RNG::UNIFORM, 0, 256);
    for (const auto &[nch, off] : {std::pair<int, int>{3, 0}, {4, 0}, {4, 1}}) {
      const cv::Mat img = nch == 3 ? bgr : sfhdrtest::toLayout(bgr, 4, off, false);
      for (int row_step : {1, 2}) {
        cv::Mat thumb;
        blockThumbnail(img, off, 8, thumb, row_step);
        ASSERT_EQ(thumb.size(), cv::Size((sz.width + 7) / 8, (sz.height + 7) / 8));
        for (int cy = 0; cy < thumb.rows; ++cy)
          for (int cx = 0; cx < thumb.cols; ++cx) {
            const int y0 = 8 * cy, y1 = std::min(sz.height, y0 + 8);
            const int x0 = 8 * cx, x1 = std::min(sz.width, x0 + 8);
            double sum[3] = {0, 0, 0};
            int n = 0;
            for (int y = y0 + (y1 - y0 > row_step / 2 ? row_step / 2 : 0); y < y1; y += row_step)
              for (int x = x0; x < x1; ++x, ++n)
                for (int c = 0; c < 3; ++c)
                  sum[c] += img.ptr<uint8_t>(y)[nch * x + off + c];
            for (int c = 0; c < 3; ++c)
              EXPECT_NEAR(thumb.ptr<float>(cy)[3 * cx + c], sum[c] / n, 1e-3)
                  << sz << " nch " << nch << " off " << off << " step " << row_step << " cell "
                  << cx << "," << cy << " c " << c;
          }
      }
    }
  }
  /* clip fractions: every second pixel of rows 1, 5, 9, ...; half the cells clipped */
  cv::Mat l(48, 100, CV_8UC3, cv::Scalar::all(100)), s(48, 100, CV_8UC3, cv::Scalar::all(20));
  for (int y = 0; y < l.rows; ++y)
    for (int x = 0; x < l.cols; ++x)
      if (((x / 8) + (y / 8)) % 2 == 0 && x % 4 == 0)
        l.at<cv::Vec3b>(y, x)[1] = 255;
  PairAnalyzer an;
  PairAnalysis a;
  an.analyze(l, s, 0, PairAnalysisParams{}, true, a);
  for (int cy = 0; cy < a.low.height; ++cy)
    for (int cx = 0; cx < a.low.width; ++cx) {
      int n = 0, clipped = 0;
      for (int y = 8 * cy + 1; y < std::min(l.rows, 8 * cy + 8); y += 4)
        for (int x = 8 * cx; x < std::min(l.cols, 8 * cx + 8); x += 2, ++n)
          clipped += l.at<cv::Vec3b>(y, x)[1] >= 250;
      EXPECT_FLOAT_EQ(a.long_clip.at<float>(cy, cx), static_cast<float>(clipped) / n)
          << cx << "," << cy;
    }
}
