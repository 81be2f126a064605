// The detector on video (temporal_start, edge_prediction.h): edges that last frame's rings
// explain start from those edges instead of RANSAC. On moving benchmark scenes (src/synth, exact
// truth) the tracked path must meet the goals as the full search does (3-D centre
// <= 0.3 mm RMS and normal <= 2 deg RMS at 40-80 mm, every ring with >= 40 % visible found, no
// false ring), must actually be taken, and must fall back to the full search when the view
// jumps.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <opencv2/imgproc.hpp>

#include "bench_scenes.h"
#include "ring/ring_detector.h"
#include "ring_scene.h"
#include "synth/scene_renderer.h"

using namespace sf::ring;

namespace {

struct Tally {
  double c2 = 0, n2 = 0;
  int posed = 0, visible = 0, found = 0, unmatched = 0;
  int predicted = 0, searched = 0, last_edges = 0; // after the first frame
  double centre() const { return std::sqrt(c2 / std::max(1, posed)); }
  double normal() const { return std::sqrt(n2 / std::max(1, posed)); }
};

void score(const sf::synth::RenderedFrame &fr, const std::vector<RingDetection> &det, Tally &t) {
  std::vector<bool> used(det.size(), false);
  for (const auto &r : fr.truth.rings) {
    if (!r.in_view)
      continue;
    int m = -1;
    for (size_t i = 0; i < det.size(); ++i)
      if (cv::norm(det[i].image_center - r.projected_center) < 15)
        m = static_cast<int>(i);
    if (m >= 0)
      used[m] = true;
    if (r.visible_fraction < 0.4)
      continue;
    ++t.visible;
    if (m < 0)
      continue;
    ++t.found;
    const RingDetection &d = det[m];
    if (d.has_pose && cv::norm(r.center) >= 40 && cv::norm(r.center) <= 80) {
      t.c2 += std::pow(cv::norm(d.center - r.center), 2);
      t.n2 += std::pow(axisAngleDeg(d.normal, r.normal), 2);
      ++t.posed;
    }
  }
  for (bool u : used)
    t.unmatched += !u;
}

RingDetectorParams paramsFor(const sf::synth::Scene &s, bool temporal) {
  RingDetectorParams p;
  p.ring_diameter_mm = s.arm.diameter;
  p.band_width_mm = s.arm.ring_width;
  p.temporal_start = temporal;
  return p;
}

// 12 consecutive frames (25 Hz) of benchmark scene k at dist, with a camera that moves by 2-3 px
// per frame (2 mm of wobble over 4 s: 3 mm/s at 60 mm; a hand-held endoscope).
void runSequence(double dist, int k, bool temporal, Tally &t) {
  sf::synth::Scene s = sftest::benchArmScene(dist, k);
  s.camera.wobble_mm = 2;
  s.camera.wobble_period_s = 4;
  sf::synth::SceneRenderer ren;
  sf::synth::RenderedFrame fr;
  sf::synth::RenderOptions ro;
  ro.mask = false;
  ren.configure(s, 1920, 1080);
  RingDetector rd;
  rd.setCamera(&ren.camera());
  rd.setParams(paramsFor(s, temporal));
  std::vector<RingDetection> det;
  int lastEdges = 0;
  for (int f = 0; f < 12; ++f) {
    ren.render(f, 0.4 * k + 0.04 * f, fr, ro);
    rd.detect(sftest::packedView(fr.bgr, PixelLayout::BGR), det);
    score(fr, det, t);
    if (f > 0) {
      t.predicted += rd.stats().edges_predicted_start;
      t.searched += rd.stats().edges_fitted;
      t.last_edges += lastEdges;
    }
    // The edges that may seed the next frame: of rings with a pose known to
    // predict_max_sigma_mm, not thinner than predict_min_axis_ratio.
    lastEdges = 0;
    const RingDetectorParams &q = rd.params();
    for (const auto &d : det) {
      if (!d.has_pose)
        continue;
      if (d.has_cov) {
        cv::Matx31d ev;
        cv::eigen(d.center_cov, ev);
        if (ev(0) > q.predict_max_sigma_mm * q.predict_max_sigma_mm)
          continue;
      }
      for (int e = 0; e < d.n_own_edges; ++e)
        lastEdges += d.own_edges[e].b >= q.predict_min_axis_ratio * d.own_edges[e].a;
    }
    if (std::getenv("RING_TEST_VERBOSE"))
      std::printf("k %d f %d: %zu rings, predicted %d searched %d\n", k, f, det.size(),
                  rd.stats().edges_predicted_start, rd.stats().edges_fitted);
  }
}

} // namespace

TEST(RingTemporal, TrackedEdgesMeetTheGoalsAsTheFullSearchDoes) {
  Tally on, off;
  for (int k = 0; k < 3; ++k) {
    runSequence(60, k, true, on);
    runSequence(60, k, false, off);
  }
  // The tracked path is taken for nearly every edge that last frame's rings may seed (other
  // green arcs, e.g. bands too little visible to be rings, are searched in every frame).
  EXPECT_GE(on.predicted, 0.9 * on.last_edges)
      << on.predicted << " predicted, " << on.searched << " searched";
  EXPECT_EQ(off.predicted, 0);
  // Goals of issue #4.
  ASSERT_GT(on.posed, 20);
  EXPECT_LE(on.centre(), 0.3);
  EXPECT_LE(on.normal(), 2.0);
  EXPECT_EQ(on.unmatched, 0) << "false rings";
  EXPECT_GE(on.found, off.found) << "the tracked path lost rings the full search finds";
  EXPECT_GE(on.found, 0.99 * on.visible) << off.found << " found by the full search";
}

TEST(RingTemporal, AJumpInTheViewFallsBackToTheFullSearch) {
  // Frame of one view, then frames of another (a cut, or a seek without DISCONT): last frame's
  // edges explain nothing, so every edge is searched, and the rings are right.
  const sf::synth::Scene a = sftest::benchArmScene(50, 0), b = sftest::benchArmScene(70, 4);
  sf::synth::SceneRenderer ra, rb;
  sf::synth::RenderedFrame fa, fb;
  sf::synth::RenderOptions ro;
  ro.mask = false;
  ra.configure(a, 1920, 1080);
  rb.configure(b, 1920, 1080);
  ASSERT_EQ(a.arm.diameter, b.arm.diameter);
  ra.render(0, 0.0, fa, ro);
  rb.render(0, 1.6, fb, ro);
  // One camera model for both views (the same endoscope).
  RingDetector rd;
  rd.setCamera(&ra.camera());
  rd.setParams(paramsFor(a, true));
  std::vector<RingDetection> det;
  rd.detect(sftest::packedView(fa.bgr, PixelLayout::BGR), det);
  ASSERT_FALSE(det.empty());
  Tally t;
  rd.detect(sftest::packedView(fb.bgr, PixelLayout::BGR), det);
  score(fb, det, t);
  EXPECT_EQ(rd.stats().edges_predicted_start, 0);
  EXPECT_GT(rd.stats().edges_fitted, 0);
  EXPECT_EQ(t.found, t.visible);
  EXPECT_EQ(t.unmatched, 0);
  EXPECT_LE(t.centre(), 0.3);
  // The same frame again: now predicted; forgetLastFrame (a DISCONT) searches again.
  rd.detect(sftest::packedView(fb.bgr, PixelLayout::BGR), det);
  EXPECT_GT(rd.stats().edges_predicted_start, 0);
  rd.forgetLastFrame();
  rd.detect(sftest::packedView(fb.bgr, PixelLayout::BGR), det);
  EXPECT_EQ(rd.stats().edges_predicted_start, 0);
}

// RANSAC draws come from each edge's own contour (ring_detector.cpp, edgeSeed): a ring's fit
// does not depend on which other edges were fitted before it (here a green blob in the top-left
// corner, whose contour is fitted too), nor on what the detector saw in earlier frames (with
// the draws of one running sequence, the second check fails).
TEST(RingTemporal, ARingsFitDoesNotDependOnOtherEdgesOrEarlierFrames) {
  sf::synth::Scene s = sftest::benchArmScene(80, 0);
  sf::synth::SceneRenderer ren;
  sf::synth::RenderedFrame a;
  sf::synth::RenderOptions ro;
  ro.mask = false;
  ren.configure(s, 1920, 1080);
  ren.render(0, 0.0, a, ro);
  cv::Mat b = a.bgr.clone();
  cv::ellipse(b, cv::Point(170, 150), cv::Size(60, 40), 10, 0, 360, cv::Scalar(75, 175, 40), -1,
              cv::LINE_AA);
  const RingDetectorParams p = paramsFor(s, false);
  RingDetector fresh, other;
  fresh.setCamera(&ren.camera());
  other.setCamera(&ren.camera());
  fresh.setParams(p);
  other.setParams(p);
  std::vector<RingDetection> da, db;
  fresh.detect(sftest::packedView(a.bgr, PixelLayout::BGR), da);
  ASSERT_GE(da.size(), 1u);
  auto expectSame = [&](const char *what) {
    for (const RingDetection &r : da) {
      const RingDetection *m = nullptr;
      for (const RingDetection &q : db)
        if (cv::norm(q.image_center - r.image_center) < 2)
          m = &q;
      ASSERT_NE(m, nullptr) << what << ": ring at " << r.image_center;
      ASSERT_EQ(r.n_edges, m->n_edges) << what;
      EXPECT_EQ(r.has_pose, m->has_pose) << what;
      for (int e = 0; e < r.n_edges; ++e) {
        EXPECT_EQ(r.edges[e].ellipse.cx, m->edges[e].ellipse.cx) << what;
        EXPECT_EQ(r.edges[e].ellipse.cy, m->edges[e].ellipse.cy) << what;
        EXPECT_EQ(r.edges[e].ellipse.a, m->edges[e].ellipse.a) << what;
      }
      for (int c = 0; c < 3; ++c)
        EXPECT_EQ(r.center[c], m->center[c]) << what;
    }
  };
  other.detect(sftest::packedView(b, PixelLayout::BGR), db);
  EXPECT_GT(other.stats().edges_fitted, fresh.stats().edges_fitted); // the blob was fitted too
  expectSame("with another green object");
  // The same frame again as a first frame (setCamera drops the tracks and last frame's edges,
  // not the random generator).
  other.setCamera(&ren.camera());
  other.detect(sftest::packedView(a.bgr, PixelLayout::BGR), db);
  expectSame("after another frame");
}

namespace {

// Edge-centre errors (px, against the nearer true edge) of ring `ring` in frames 1 and 2 of
// benchmark scene (dist, k), the frames where the temporal start applies: err[f - 1].
std::vector<std::vector<double>> edgeErrors(double dist, int k, int ring,
                                            const RingDetectorParams &base) {
  const sf::synth::Scene s = sftest::benchArmScene(dist, k);
  sf::synth::SceneRenderer ren;
  sf::synth::RenderedFrame fr;
  sf::synth::RenderOptions ro;
  ro.mask = false;
  ren.configure(s, 1920, 1080);
  RingDetector rd;
  rd.setCamera(&ren.camera());
  RingDetectorParams p = base;
  p.ring_diameter_mm = s.arm.diameter;
  p.band_width_mm = s.arm.ring_width;
  rd.setParams(p);
  std::vector<RingDetection> det;
  std::vector<std::vector<double>> err(2);
  for (int f = 0; f < 3; ++f) {
    ren.render(f, 0.4 * k + 0.04 * f, fr, ro);
    rd.detect(sftest::packedView(fr.bgr, PixelLayout::BGR), det);
    if (f == 0)
      continue;
    for (const auto &t : fr.truth.rings)
      if (t.index == ring)
        for (const auto &d : det)
          if (cv::norm(d.image_center - t.projected_center) < 15 && d.has_pose)
            for (int e = 0; e < d.n_edges; ++e)
              err[f - 1].push_back(std::min(std::hypot(d.edges[e].ellipse.cx - t.edges[0].cx,
                                                       d.edges[e].ellipse.cy - t.edges[0].cy),
                                            std::hypot(d.edges[e].ellipse.cx - t.edges[1].cx,
                                                       d.edges[e].ellipse.cy - t.edges[1].cy)));
  }
  return err;
}

double rmsOf(const std::vector<double> &v) {
  double s = 0;
  for (double x : v)
    s += x * x;
  return v.empty() ? 0 : std::sqrt(s / v.size());
}

} // namespace

// The two limits of the temporal start (predict_max_sigma_mm, predict_min_axis_ratio):
// tracked edges must be as good as edges searched afresh. A near-frontal band at 95 mm (scene
// 60/3) has loose edges (2 px off) and a loose pose; carried into the next frame, one pass put an
// edge 12.9 px off. An edge-on band at 75 mm (b/a 0.07, scene 50/2) came out 0.95-1.2 px off after
// one pass from the prediction, 0.5-0.7 px searched afresh.
TEST(RingTemporal, TrackedEdgesAreAsGoodAsSearchedOnes) {
  const struct {
    double dist;
    int k, ring;
  } cases[] = {{60, 3, 1}, {50, 2, 2}};
  for (const auto &c : cases) {
    RingDetectorParams full;
    full.temporal_start = false;
    RingDetectorParams tracked;
    tracked.temporal_start = true;
    const std::vector<std::vector<double>> ff = edgeErrors(c.dist, c.k, c.ring, full);
    const std::vector<std::vector<double>> ft = edgeErrors(c.dist, c.k, c.ring, tracked);
    // The RMS compares the frames in which both find the ring (a frame only the tracked start
    // finds has no searched edges to compare with); the largest error covers every frame.
    std::vector<double> ef, et, efAll, etAll;
    for (int f = 0; f < 2; ++f) {
      efAll.insert(efAll.end(), ff[f].begin(), ff[f].end());
      etAll.insert(etAll.end(), ft[f].begin(), ft[f].end());
      if (!ff[f].empty() && !ft[f].empty()) {
        ef.insert(ef.end(), ff[f].begin(), ff[f].end());
        et.insert(et.end(), ft[f].begin(), ft[f].end());
      }
      EXPECT_TRUE(ff[f].empty() || !ft[f].empty()) << "scene " << c.dist << "/" << c.k;
    }
    const double maxF = efAll.empty() ? 0 : *std::max_element(efAll.begin(), efAll.end());
    const double maxT = etAll.empty() ? 0 : *std::max_element(etAll.begin(), etAll.end());
    std::printf("scene %.0f/%d ring %d: searched RMS %.3f max %.3f px (%zu edges), tracked RMS "
                "%.3f max %.3f px (%zu edges); RMS over %zu edges of the frames both find\n",
                c.dist, c.k, c.ring, rmsOf(efAll), maxF, efAll.size(), rmsOf(etAll), maxT,
                etAll.size(), ef.size());
    EXPECT_LE(maxT, std::max(maxF, 0.5) + 0.5) << "scene " << c.dist << "/" << c.k;
    if (!ef.empty()) {
      EXPECT_LE(rmsOf(et), rmsOf(ef) + 0.15) << "scene " << c.dist << "/" << c.k;
    }
  }
}
