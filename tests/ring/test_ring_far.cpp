// Far and end-on rings of bench_ringdetect's arm scenes (src/synth, exact truth; the same scenes,
// bench_scenes.h): a band whose joint fit has distinct minima of
// similar cost is reported without a pose instead of with a confident, wrong one, and a crescent
// seen end-on whose dark far end has gaps in the mask is still found.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "ring/circle_pose.h"
#include "ring/ring_detector.h"
#include "bench_scenes.h"
#include "ring_scene.h"
#include "synth/scene_renderer.h"
#include <opencv2/imgproc.hpp>

using namespace sf::ring;

namespace {

struct FrameRing {
  bool found = false, has_pose = false, indeterminate = false;
  double err_mm = 0, z_mm = 0;
  double sigma_max_mm = 0; // largest standard deviation of the reported centre (0: no covariance)
  int index = -1;          // the truth ring's index along the arm
};

// Runs one detector over the benchmark's three frames of the scene: every truth ring of every
// frame, out[frame][i] for truth ring i.
// uyvy_filtered: each frame as UYVY with its chroma low-passed before subsampling (toUyvy), read
// in place, as from a capture card.
std::vector<std::vector<FrameRing>> runAll(double dist, int k, const RingDetectorParams &base,
                                           std::uint32_t seed = 0, bool uyvy_filtered = false) {
  const sf::synth::Scene s = sftest::benchArmScene(dist, k);
  sf::synth::SceneRenderer ren;
  sf::synth::RenderedFrame fr;
  sf::synth::RenderOptions ro;
  ro.mask = false;
  ren.configure(s, 1920, 1080);
  RingDetector rd;
  if (seed)
    rd.setSeed(seed);
  rd.setCamera(&ren.camera());
  RingDetectorParams p = base;
  p.ring_diameter_mm = s.arm.diameter;
  p.band_width_mm = s.arm.ring_width;
  rd.setParams(p);
  std::vector<RingDetection> det;
  std::vector<std::vector<FrameRing>> out(3);
  for (int f = 0; f < 3; ++f) {
    ren.render(f, 0.4 * k + 0.04 * f, fr, ro);
    ImageView view = sftest::packedView(fr.bgr, PixelLayout::BGR);
    std::vector<std::uint8_t> uyvy;
    cv::Mat rgb;
    if (uyvy_filtered) {
      cv::cvtColor(fr.bgr, rgb, cv::COLOR_BGR2RGB); // the test converter takes RGB
      uyvy = sftest::toUyvy(rgb, fr.bgr.cols * 2, true);
      view.layout = PixelLayout::UYVY;
      view.plane[0] = uyvy.data();
      view.stride[0] = fr.bgr.cols * 2;
    }
    rd.detect(view, det);
    // Whatever decided the branch (band edges, previous frame, chain neighbours), the reported
    // image centre is the projection of the reported 3-D centre.
    // A ring without a pose (band fit indeterminate) is reported in pixels: its edges' own
    // centre, not the projection of a rough pose (a border band's was 48 px off before).
    for (const auto &d : det)
      if (d.has_pose) {
        EXPECT_LT(cv::norm(d.image_center - projectUndistorted(ren.camera(), d.center)), 1e-6)
            << "scene " << dist << "/" << k << " frame " << f;
      } else {
        EXPECT_EQ(d.image_center, d.fitted_center)
            << "scene " << dist << "/" << k << " frame " << f;
      }
    for (const auto &t : fr.truth.rings) {
      FrameRing r;
      r.index = t.index;
      r.z_mm = cv::norm(t.center);
      for (const auto &d : det)
        if (cv::norm(d.image_center - t.projected_center) < 15) {
          r.found = true;
          r.has_pose = d.has_pose;
          r.indeterminate = d.pose_indeterminate;
          r.err_mm = d.has_pose ? cv::norm(d.center - t.center) : 0;
          if (d.has_pose && d.has_cov) {
            cv::Mat ev;
            cv::eigen(cv::Mat(d.center_cov), ev);
            r.sigma_max_mm = std::sqrt(std::max(0.0, ev.at<double>(0)));
          }
        }
      out[f].push_back(r);
    }
  }
  return out;
}

// The same, truth ring `ring` (by its index along the arm) of each frame.
std::vector<FrameRing> run(double dist, int k, int ring, const RingDetectorParams &base,
                           std::uint32_t seed = 0, bool uyvy_filtered = false) {
  std::vector<FrameRing> out(3);
  const std::vector<std::vector<FrameRing>> all = runAll(dist, k, base, seed, uyvy_filtered);
  for (int f = 0; f < 3; ++f)
    for (const FrameRing &r : all[f])
      if (r.index == ring)
        out[f] = r;
  return out;
}

} // namespace

// The tip ring at 155 mm (b/a 0.76) in a corner of the image, its visible arcs only 0.2-0.28 of
// the edges: the joint fit from the per-edge closed-form starts ends in minima 2-5 mm apart at
// cost ratios 1.15-1.2, both 1.7-3.6 mm off. The ring stays detected but without a pose; with
// the rule off the detector gives confident poses that far off. With the contrast weights
// (contrastWeighted()) the minima are 4-7 mm apart at cost ratios 1.15-1.35, or (frame 2) all
// starts end in one minimum 2.0 mm off whose model covariance says 2.9 mm (1.9 % of the
// distance): the covariance rule (band_max_sigma_fraction) is then what withholds it.
// The 155 mm ring of scene 80/3: found; a pose, when given, is right to 1 % of the distance (the
// goal's 0.3 mm at 40-80 mm scaled to the distance would be 0.6-1.2 mm; 1 % leaves room for the
// far arcs' noise), else it is withheld as indeterminate.
void expectFarRingRightOrWithheld(const FrameRing &r, bool weighted) {
  EXPECT_TRUE(r.found) << weighted;
  EXPECT_NEAR(r.z_mm, 155, 2);
  if (r.has_pose) {
    EXPECT_LT(r.err_mm, 0.01 * r.z_mm) << weighted;
  } else {
    EXPECT_TRUE(r.indeterminate) << weighted;
  }
}

// These scenes were found as hard cases of the greenness edge image (edge_luma_weight 0), where
// the rules are shown; with the default image (twelfth session) every pose the detector gives
// here is right to 1 % with the rules on (checked below), and the rules off reach 0.86-0.96 %.
TEST(RingFar, IndeterminateBandFitGivesNoPoseByDefault) {
  for (bool weighted : {false, true}) {
    const RingDetectorParams p0 =
        weighted ? sf::ring::contrastWeighted(RingDetectorParams()) : RingDetectorParams();
    for (const auto &r : run(80, 3, 2, p0))
      expectFarRingRightOrWithheld(r, weighted);
  }
}

TEST(RingFar, IndeterminateBandFitGivesNoPose) {
  for (bool weighted : {false, true}) {
    RingDetectorParams green;
    green.edge_luma_weight = 0;
    const RingDetectorParams p0 = weighted ? sf::ring::contrastWeighted(green) : green;
    const std::vector<FrameRing> on = run(80, 3, 2, p0);
    int withheld = 0;
    for (const auto &r : on) {
      expectFarRingRightOrWithheld(r, weighted);
      withheld += !r.has_pose;
    }
    EXPECT_GE(withheld, 1) << weighted;
    RingDetectorParams p = p0;
    if (weighted) {
      RingDetectorParams minimaOnly = p0;
      minimaOnly.band_max_sigma_fraction = 0; // the covariance rule off
      double worstMinimaOnly = 0;
      for (const auto &r : run(80, 3, 2, minimaOnly))
        if (r.has_pose)
          worstMinimaOnly = std::max(worstMinimaOnly, r.err_mm);
      EXPECT_GT(worstMinimaOnly, 0.01 * 155);
    }
    p.band_indeterminate_spread = 1e9; // both rules off
    p.band_max_sigma_fraction = 0;
    const std::vector<FrameRing> off = run(80, 3, 2, p);
    double worst = 0;
    for (const auto &r : off) {
      EXPECT_TRUE(r.found && r.has_pose && !r.indeterminate) << weighted;
      worst = std::max(worst, r.err_mm);
    }
    EXPECT_GT(worst, 0.015 * 155) << weighted; // what the rules keep out
  }
}

// A crescent seen end-on (b/a 0.99 at 104 mm) whose shaded far end has gaps in the mask: found
// (before the contour rule for small holes the gap made the region one closed "edge").
TEST(RingFar, EndOnCrescentWithMaskGapsIsFound) {
  const std::vector<FrameRing> r = run(70, 3, 1, RingDetectorParams());
  int found = 0;
  for (const auto &x : r) {
    EXPECT_NEAR(x.z_mm, 104, 1.5);
    found += x.found && x.has_pose;
    if (x.found && x.has_pose) {
      EXPECT_LT(x.err_mm, 1.0);
    }
  }
  EXPECT_EQ(found, 3);
}

// One edge lost: a band running into the top image border (79 mm) whose second contour run
// follows the border. The other edge is predicted from the band width and found in the image;
// the ring is then fitted as a two-edge band. Without the prediction it is missed. (An edge-on
// band, b/a 0.10 at 95 mm, was the second case while one random sequence ran through the frame:
// its inner edge's draw failed. With per-edge draws it is fitted by every one of 30 seeds, with
// and without the prediction; it stays here as a case the prediction must not break.)
TEST(RingFar, LostEdgeIsPredictedFromTheBandWidthAndFound) {
  struct Case {
    double dist;
    int k, ring, frame;
    double z;
    bool lost_without_prediction;
  } cases[] = {{70, 2, 2, 1, 94.9, false}, {40, 4, 2, 0, 79.4, true}};
  for (const Case &c : cases) {
    // The predicted edge of the 79 mm band is a ~100 px run at the image's top border. With the
    // default edge image (greenness + darkness) its band fit has two minima of one branch: the
    // pose is withheld (pose_indeterminate), and the ring's image centre, the mean of its two
    // edge ellipses' centres, lies 15 px from the projected ring centre, so it counts as missed
    // here (bench_seed_spread.sh: missed with four of five RANSAC seeds, 0.45 mm off with seed
    // 0). What must hold by default: no
    // confident wrong pose. The prediction itself is shown on the greenness edge image
    // (edge_luma_weight 0), where this pose is determined.
    {
      const std::vector<FrameRing> dflt = run(c.dist, c.k, c.ring, RingDetectorParams());
      ASSERT_EQ(dflt.size(), 3u);
      const FrameRing &r = dflt[c.frame];
      if (c.lost_without_prediction) {
        if (r.found && r.has_pose) {
          EXPECT_LT(r.err_mm, 0.6) << "scene " << c.dist << "/" << c.k;
        }
      } else {
        EXPECT_TRUE(r.found && r.has_pose) << "scene " << c.dist << "/" << c.k;
        EXPECT_LT(r.err_mm, 0.6) << "scene " << c.dist << "/" << c.k;
      }
    }
    RingDetectorParams p;
    p.edge_luma_weight = 0;
    const std::vector<FrameRing> on = run(c.dist, c.k, c.ring, p);
    ASSERT_EQ(on.size(), 3u);
    const FrameRing &r = on[c.frame];
    EXPECT_NEAR(r.z_mm, c.z, 0.5);
    EXPECT_TRUE(r.found && r.has_pose) << "scene " << c.dist << "/" << c.k;
    EXPECT_LT(r.err_mm, 0.6) << "scene " << c.dist << "/" << c.k;
    if (!c.lost_without_prediction)
      continue;
    p.predict_edge = false;
    const std::vector<FrameRing> off = run(c.dist, c.k, c.ring, p);
    EXPECT_FALSE(off[c.frame].found) << "scene " << c.dist << "/" << c.k;
  }
}

// An edge-on band (b/a 0.03 at 65 mm): with the random sequence of the whole frame, seed 101
// (bench_seed_spread.sh) started one edge 5.5 px off, and the joint fit then explained only 79 %
// of the points with a pose 5.7 mm off and a small covariance; a fit that leaves > 10 % of the
// points unexplained gives no pose (min_band_inlier_ratio). With per-edge draws no seed of 1-30
// reproduces that start (largest error with the rule off 0.96 mm), so what is checked here is
// the outcome over several seeds: no pose off by more than 1 % of the distance unless its
// covariance says so (error within 4 sigma_max: beyond chi-square(3) at 0.999).
TEST(RingFar, EdgeOnBandGivesNoConfidentWrongPose) {
  for (std::uint32_t seed : {0u, 29u, 101u, 202u}) {
    RingDetectorParams p;
    const std::vector<FrameRing> on = run(40, 2, 2, p, seed);
    ASSERT_EQ(on.size(), 3u);
    EXPECT_NEAR(on[0].z_mm, 65, 1);
    for (const auto &r : on)
      if (r.found && r.has_pose && r.err_mm >= 0.01 * r.z_mm) {
        EXPECT_LT(r.err_mm, 4 * r.sigma_max_mm) << "seed " << seed;
      }
  }
}

// Near-frontal bands in shade (the benchmark's last two misses): the 95 mm band of scene 60/3,
// frame 0, whose bright part is a short arc (its edge fits 17 % small or failed; the dark rule
// around the candidate gives its shaded ends back: retryDark), and the 86 mm band of scene 50/3,
// frame 2, at the right image border, G ~ 8-13 DN with R and B ~ 1-4 DN throughout (no region of
// the ordinary mask: a candidate of the dark rule's own mask, fitted with the dark sub-pixel
// levels). Both are found with a pose right to 1 % of the distance (as above); each rule off
// loses its ring. (The 95 mm band was lost without the dark rule while one random sequence ran
// through the frames; with per-edge draws its own edges fit in frame 0, so only the 86 mm band
// still needs the rule; the retry's case is the next test.)
TEST(RingFar, DarkNearFrontalBandsAreFound) {
  struct Case {
    double dist;
    int k, ring, frame;
    double z;
    bool lost_without;
  } cases[] = {{60, 3, 1, 0, 95.0, false}, {50, 3, 1, 2, 86.4, true}};
  RingDetectorParams off;
  off.colour.dark_margin = 0;
  for (const Case &c : cases) {
    const std::vector<std::vector<FrameRing>> on = runAll(c.dist, c.k, RingDetectorParams());
    const std::vector<std::vector<FrameRing>> without = runAll(c.dist, c.k, off);
    ASSERT_EQ(on.size(), 3u);
    const FrameRing &r = on[c.frame][c.ring];
    EXPECT_NEAR(r.z_mm, c.z, 0.5);
    EXPECT_TRUE(r.found && r.has_pose) << "scene " << c.dist << "/" << c.k;
    EXPECT_LT(r.err_mm, 0.01 * r.z_mm) << "scene " << c.dist << "/" << c.k;
    if (c.lost_without) {
      EXPECT_FALSE(without[c.frame][c.ring].found) << "scene " << c.dist;
    }
    // The dark-rule fits draw from their own generator: every other ring of the scene comes out
    // exactly as without the dark rule, in every frame (also after the one with the dark band).
    // The band itself may take the dark retry in its other frames too (since the eighth session
    // the retry also runs where a candidate's two accepted edges cannot be one band's: the 95 mm
    // band in frame 1, 0.34 -> 0.24 mm): there it must keep a pose right to 1 %.
    for (int f = 0; f < 3; ++f)
      for (size_t i = 0; i < on[f].size(); ++i) {
        if (static_cast<int>(i) == c.ring) {
          if (f != c.frame && without[f][i].has_pose) {
            EXPECT_TRUE(on[f][i].has_pose) << c.dist << " frame " << f;
            EXPECT_LT(on[f][i].err_mm, 0.01 * on[f][i].z_mm) << c.dist << " frame " << f;
          }
          continue;
        }
        EXPECT_EQ(on[f][i].found, without[f][i].found) << c.dist << " frame " << f << " ring " << i;
        EXPECT_EQ(on[f][i].has_pose, without[f][i].has_pose) << c.dist << " frame " << f;
        EXPECT_EQ(on[f][i].err_mm, without[f][i].err_mm)
            << c.dist << " frame " << f << " ring " << i;
      }
  }
  RingDetectorParams noDarkCandidates;
  noDarkCandidates.dark_candidates = false;
  EXPECT_FALSE(run(50, 3, 1, noDarkCandidates)[2].found);
  RingDetectorParams ordinaryLevels;
  ordinaryLevels.dark_min_band_level = ordinaryLevels.edges.min_band_level;
  ordinaryLevels.dark_min_contrast = ordinaryLevels.edges.min_contrast;
  EXPECT_FALSE(run(50, 3, 1, ordinaryLevels)[2].found);
}

// The dark retry (a candidate with fewer than two accepted edges re-segmented with the dark
// rule): the tip ring at 79 mm running into the top image border (scene 40/4, frame 1) gets its
// pose from it, 0.05 mm off; without the retry it is reported without a pose. (With the
// contrast weights, contrastWeighted(), 0.16 mm off, and without the retry 1.03 mm off with its
// branch not separated: no pose right to 1 % of the distance.) (Over 5
// scenes x 8 seeds the retry gave 4 rings a pose or a detection and took one away: scene 40/4, seed
// 202, frame 0.)
// The default edge image poses this ring right without the dark retry as well (twelfth session);
// the retry is shown on the greenness edge image (edge_luma_weight 0), where it is needed.
TEST(RingFar, DarkRetryGivesTheBorderRingItsPose) {
  for (int image = 0; image < 3; ++image) {
    const bool weighted = image == 1, dflt = image == 2;
    RingDetectorParams base;
    if (!dflt)
      base.edge_luma_weight = 0;
    const RingDetectorParams p = weighted ? sf::ring::contrastWeighted(base) : base;
    const std::vector<std::vector<FrameRing>> on = runAll(40, 4, p);
    RingDetectorParams noRetry = p;
    noRetry.dark_retry_min_growth = 1e9;
    const std::vector<std::vector<FrameRing>> off = runAll(40, 4, noRetry);
    ASSERT_EQ(on.size(), 3u);
    ASSERT_GE(on[1].size(), 3u);
    const FrameRing &r = on[1][2];
    EXPECT_NEAR(r.z_mm, 79.4, 1.0);
    EXPECT_TRUE(r.found && r.has_pose)
        << weighted << " found " << r.found << " pose " << r.has_pose << " indet "
        << r.indeterminate << " err " << r.err_mm << " sigma " << r.sigma_max_mm;
    EXPECT_LT(r.err_mm, 0.01 * r.z_mm) << weighted;
    if (dflt) {
      EXPECT_TRUE(off[1][2].has_pose && off[1][2].err_mm < 0.01 * off[1][2].z_mm)
          << off[1][2].err_mm << " mm";
    } else if (weighted) {
      EXPECT_FALSE(off[1][2].has_pose && off[1][2].err_mm < 0.01 * off[1][2].z_mm)
          << off[1][2].err_mm << " mm";
    } else {
      EXPECT_FALSE(off[1][2].has_pose);
    }
  }
}

// Edge-on bands whose thin edge (b/a 0.04-0.06) RANSAC could not fit with some seeds: its
// integer contour points made every one of the 64 10 % samples a hyperbola or a needle (scene
// 40/2 frame 0 at 65 mm with seed 202, scene 50/2 frame 0 at 75 mm with seed 101; the band was
// then missed, one edge alone is no ring). With the rounds of larger samples that follow a round
// without any ellipse (RansacParams::retry_sample_fraction) both are found with a pose right to
// 1 % of the distance; without them they are lost.
TEST(RingFar, EdgeOnBandsThinEdgeIsFittedWithEveryDraw) {
  struct Case {
    double dist;
    int k;
    std::uint32_t seed;
    double z;
  } cases[] = {{40, 2, 202, 65.0}, {50, 2, 101, 74.8}};
  for (const Case &c : cases) {
    const FrameRing r = run(c.dist, c.k, 2, RingDetectorParams(), c.seed)[0];
    EXPECT_NEAR(r.z_mm, c.z, 1.0);
    EXPECT_TRUE(r.found && r.has_pose) << "scene " << c.dist << "/" << c.k;
    EXPECT_LT(r.err_mm, 0.01 * r.z_mm) << "scene " << c.dist << "/" << c.k;
    RingDetectorParams once;
    once.ransac.retry_sample_fraction = 0;
    EXPECT_FALSE(run(c.dist, c.k, 2, once, c.seed)[0].found) << "scene " << c.dist << "/" << c.k;
  }
}

// The edge-on band of scene 40/2 (b/a 0.04-0.07 at 65 mm) in UYVY with low-passed chroma, frame
// 0: its thin edge's fit is accepted by the edge rules but is no partner of the other edge (size
// ratio). Refitted from its other starts to pair (pair_refit), the band is found; without the
// refit it is lost. Its pose stays indeterminate (reported in pixels only). (The thirteenth
// session's frames had red and blue swapped by the test converter; there the refitted band also
// had a pose, 0.03 mm off.)
TEST(RingFar, EdgeThatDoesNotPairIsRefittedToPair) {
  const FrameRing r = run(40, 2, 2, RingDetectorParams(), 0, true)[0];
  EXPECT_NEAR(r.z_mm, 65.0, 1.0);
  EXPECT_TRUE(r.found);
  RingDetectorParams off;
  off.pair_refit = false;
  EXPECT_FALSE(run(40, 2, 2, off, 0, true)[0].found);
}

// Near-frontal bands at the image border (b/a 0.9-0.95, 40 % visible, 86-95 mm) that the
// defaults of the ninth session find and the earlier rules lost (bench_ringdetect --cases):
//  - scene 50/3 frame 2 at 86 mm with seed 404: the RANSAC winner of one edge refines to a fit
//    that is not accepted; a runner-up hypothesis (other_starts) gives the accepted edge;
//  - scene 60/3 frame 1 at 95 mm (seed 0): two accepted edges 0.6-0.8 apart in size are no band's
//    two edges (min_edge_size_ratio 0.8), so the candidate takes the dark retry, which finds the
//    pair; with 0.6 the wrong pair blocked it.
// Each is found with a pose right to 1 % of the distance, and lost with the former rule when the
// locator reads the plateau lines independently (the default); with one shading factor per point
// (proportional_shading, opt-in since the eleventh session) they are accepted without the rules.
TEST(RingFar, BorderBandsNeedRunnerUpStartsAndTheSizeRule) {
  // Both with the default locator (independent plateau lines) and with one shading factor per
  // edge point (proportional_shading, opt-in): the rules are needed with the former, the latter
  // finds both rings without them too (and right to 1 % as well).
  // The scenes are hard cases of the greenness edge image (edge_luma_weight 0); the default
  // image (twelfth session) finds both rings right without the rules as well (last pass).
  for (int locator = 0; locator < 3; ++locator) {
    const bool dflt = locator == 2, withoutRules = locator == 0 || dflt;
    RingDetectorParams base;
    if (!dflt) {
      base.edge_luma_weight = 0;
      base.edges.proportional_shading = locator == 0;
    }
    {
      const FrameRing r = run(50, 3, 1, base, 404)[2];
      EXPECT_NEAR(r.z_mm, 86.4, 1.0);
      EXPECT_TRUE(r.found && r.has_pose) << locator;
      EXPECT_LT(r.err_mm, 0.01 * r.z_mm) << locator;
      RingDetectorParams off = base;
      off.other_starts = false;
      const FrameRing o = run(50, 3, 1, off, 404)[2];
      if (withoutRules) {
        EXPECT_TRUE(o.found && o.has_pose);
        EXPECT_LT(o.err_mm, 0.01 * o.z_mm);
      } else {
        EXPECT_FALSE(o.found);
      }
    }
    {
      const FrameRing r = run(60, 3, 1, base)[1];
      EXPECT_NEAR(r.z_mm, 95.1, 1.0);
      EXPECT_TRUE(r.found && r.has_pose) << locator;
      EXPECT_LT(r.err_mm, 0.01 * r.z_mm) << locator;
      RingDetectorParams loose = base;
      loose.other_starts = false;
      loose.min_edge_size_ratio = 0.6;
      // The band-thickness rule (min_band_thickness_fraction) alone drops the wrong pair's edge
      // and finds the ring as well: off here, to show the loss of the former rules.
      loose.min_band_thickness_fraction = 0;
      const FrameRing o = run(60, 3, 1, loose)[1];
      if (withoutRules) {
        EXPECT_TRUE(o.found && o.has_pose);
        EXPECT_LT(o.err_mm, 0.01 * o.z_mm);
      } else {
        // Lost, or (since pose-less rings report their edges' centre) seen without a pose.
        EXPECT_FALSE(o.found && o.has_pose);
      }
    }
  }
}

// The green-ish instrument of the benchmark's ring-free views (bench_ringdetect part C: looking
// away from the arm, one frame of each view): its long outlines and fringes (500-1000 contour
// points, regions 4-55 px thick) take needle starts (a 400-1000 px, b/a 0.03-0.07) whose refits
// cost ~12 M instructions each, and half of them were accepted as edges. A band edge of that size
// bounds a band 170-440 px wide in the image: the band-thickness rule
// (min_band_thickness_fraction) drops every such start before the sub-pixel passes; without it
// they are refined (RANSAC winners and runner-up starts). The thin edge of an edge-on band (b/a
// 0.04, scene 40/2 at 65 mm, seed 202) lies on a region as thick as its band and is still found.
TEST(RingFar, InstrumentOutlinesAreNoBandEdges) {
  int refined[2] = {0, 0}, dropped[2] = {0, 0}, rings[2] = {0, 0}, drawn[2] = {0, 0};
  for (int rule = 0; rule < 2; ++rule)
    for (int f = 0; f < 4; ++f) {
      const sf::synth::Scene s = sftest::backgroundScene(f);
      sf::synth::SceneRenderer ren;
      sf::synth::RenderedFrame fr;
      sf::synth::RenderOptions ro;
      ro.mask = false;
      ren.configure(s, 1920, 1080);
      ren.render(f, 0.24 * f, fr, ro);
      RingDetector rd;
      rd.setCamera(&ren.camera());
      RingDetectorParams p;
      p.ring_diameter_mm = s.arm.diameter;
      p.band_width_mm = s.arm.ring_width;
      if (!rule) {
        p.min_band_thickness_fraction = 0;
        p.min_retry_thickness_fraction = 0;
      }
      rd.setParams(p);
      std::vector<RingDetection> det;
      rd.detect(sftest::packedView(fr.bgr, PixelLayout::BGR), det);
      refined[rule] += rd.stats().starts_refined;
      dropped[rule] += rd.stats().starts_thin_region;
      drawn[rule] += rd.stats().hypotheses;
      rings[rule] += static_cast<int>(det.size());
    }
  EXPECT_GE(refined[0], 10);
  EXPECT_EQ(dropped[0], 0);
  EXPECT_EQ(refined[1], 0);
  EXPECT_GT(dropped[1], 0);
  // Nor are RANSAC's retry rounds drawn on them (min_retry_thickness_fraction): without the rule
  // they are, with samples of 30 % and 60 % of these long contours.
  EXPECT_GT(drawn[0], 2 * drawn[1]);
  EXPECT_EQ(drawn[1] % RansacParams().iterations, 0); // first rounds only
  EXPECT_EQ(rings[0], 0);
  EXPECT_EQ(rings[1], 0);
  const FrameRing r = run(40, 2, 2, RingDetectorParams(), 202)[0];
  EXPECT_NEAR(r.z_mm, 65.0, 1.0);
  EXPECT_TRUE(r.found && r.has_pose);
  EXPECT_LT(r.err_mm, 0.01 * r.z_mm);
}

// The half arcs of rings beyond the working distance (the benchmark's worst: 86-155 mm, end-on
// and side-on) end at the tube's outline, where the edge points are located worst. Weighing the
// points by their distance from it (outline_weight_px 12, opt-in) must bring these rings' 3-D
// centres nearer the truth than equal weights (the default), over every posed ring beyond 80 mm
// of these scenes' frames.
TEST(RingFar, OutlineWeightsBringFarHalfArcRingsNearer) {
  const double scenes[][2] = {{50, 4}, {50, 3}, {60, 3}, {70, 3}, {70, 4}, {80, 3}};
  const RingDetectorParams off;
  ASSERT_EQ(off.outline_weight_px, 0);
  RingDetectorParams on;
  on.outline_weight_px = 12;
  double ss[2] = {0, 0};
  int n[2] = {0, 0};
  for (const auto &sc : scenes)
    for (int w = 0; w < 2; ++w)
      for (const auto &frame : runAll(sc[0], static_cast<int>(sc[1]), w ? on : off))
        for (const FrameRing &r : frame)
          if (r.has_pose && r.z_mm > 80) {
            ss[w] += r.err_mm * r.err_mm;
            ++n[w];
          }
  ASSERT_GT(n[0], 10);
  ASSERT_GT(n[1], 10);
  const double rms_off = std::sqrt(ss[0] / n[0]), rms_on = std::sqrt(ss[1] / n[1]);
  std::printf("posed rings beyond 80 mm: 3-D centre RMS %.3f mm (n=%d) with outline weights, "
              "%.3f mm (n=%d) without\n",
              rms_on, n[1], rms_off, n[0]);
  EXPECT_LT(rms_on, rms_off);
}
