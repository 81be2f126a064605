// The temporal choice of the circle-pose ambiguity branch (issue 9's false alarms), on the
// default armsynthsrc scene (src/synth, exact truth per frame) at 1920x1080 with one detector over
// consecutive frames, as in the element. In this scene the closed-form edge poses pick the wrong
// branch of the grazing base ring (b/a ~0.18 at 108 mm, the wrong normal ~21 deg off) and of
// the near-frontal tip ring (170-179 mm, wrong normal 70-89 deg off, closed-form margin 20-30
// deg) in most frames; the band-fit cost ratio of the two branches is only 0.6-0.9 per frame.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "ring/ring_detector.h"
#include "ring_scene.h"
#include "synth/scene_renderer.h"

using namespace sf::ring;

namespace {

struct BranchCount {
  int rings = 0, wrong = 0, wrong_late = 0, big = 0;
  int alt_fits = 0, alt_carried = 0;
  std::vector<cv::Vec3d> normals; // per frame and true ring (zero: not measured)
};

// Wrong branch: the normal is > 10 deg off the truth and the other branch is closer to it.
BranchCount runSequence(const RingDetectorParams &base, int frames, int late_from) {
  sf::synth::Scene s;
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
  BranchCount c;
  for (int f = 0; f < frames; ++f) {
    ren.render(f, f / 25.0, fr, ro);
    rd.detect(sftest::packedView(fr.bgr, PixelLayout::BGR), det);
    for (const auto &t : fr.truth.rings) {
      const RingDetection *d = nullptr;
      double bd = 15;
      for (const auto &x : det)
        if (cv::norm(x.image_center - t.projected_center) < bd) {
          bd = cv::norm(x.image_center - t.projected_center);
          d = &x;
        }
      c.normals.push_back(d && d->has_pose ? d->normal : cv::Vec3d(0, 0, 0));
      if (!d || !d->has_pose)
        continue;
      ++c.rings;
      const double ne = axisAngleDeg(d->normal, t.normal);
      if (ne > 10 && axisAngleDeg(d->alt_normal, t.normal) < ne) {
        ++c.wrong;
        if (f >= late_from)
          ++c.wrong_late;
      }
      if (cv::norm(d->center - t.center) > 2.0)
        ++c.big;
    }
    c.alt_fits += rd.stats().alt_fits;
    c.alt_carried += rd.stats().alt_fits_carried;
  }
  return c;
}

} // namespace

TEST(RingBranch, TrackedRingsKeepTheRightBranch) {
  const int frames = 40, late = 12;
  // On the greenness edge image (edge_luma_weight 0) the frame-by-frame rule shows the problem
  // in this scene; with the default image (the band's brightness step too) its poses are good
  // enough that it rarely does (2 late wrong branches), so the rules are shown on the former
  // and the default is held to the same result.
  RingDetectorParams greenOnly;
  greenOnly.edge_luma_weight = 0;
  RingDetectorParams off = greenOnly;
  off.max_normal_jump_deg = 180;     // no jump test
  off.overwhelming_cost_ratio = 1e9; // no evidence over frames
  off.max_chord_angle_deg = 180;     // no chord plausibility
  off.temporal_start = false;        // each frame's edges fitted from scratch
  const BranchCount before = runSequence(off, frames, late);
  const BranchCount after = runSequence(greenOnly, frames, late);
  const BranchCount dflt = runSequence(RingDetectorParams(), frames, late);
  std::printf("frame-by-frame rule: %d of %d ring poses on the wrong branch (%d from frame %d), "
              "%d centres > 2 mm off\n",
              before.wrong, before.rings, before.wrong_late, late, before.big);
  std::printf("temporal rule:       %d of %d ring poses on the wrong branch (%d from frame %d), "
              "%d centres > 2 mm off\n",
              after.wrong, after.rings, after.wrong_late, late, after.big);
  std::printf("temporal rule, default edge image: %d of %d on the wrong branch (%d late), %d "
              "centres > 2 mm off\n",
              dflt.wrong, dflt.rings, dflt.wrong_late, dflt.big);
  // The scene must show the problem, else this test proves nothing (18 late wrong branches
  // before the per-edge restarts of the band fit, 5 with them).
  EXPECT_GT(before.wrong_late, 3);
  for (const BranchCount *c : {&after, &dflt}) {
    ASSERT_GT(c->rings, 2 * frames); // at least two rings per frame on average are measured
    // The evidence needs a few frames (the base ring's cost ratio is 0.6-0.9): none after that.
    EXPECT_EQ(c->wrong_late, 0);
    EXPECT_LE(c->wrong, late);
    EXPECT_LE(c->big, before.big);
  }
}

// Speed (alt_refit_frames): a settled track fits the other branch only every third frame and
// carries its cost ratio in between; the branch of every ring in every frame must be the one
// that fitting it every frame gives.
TEST(RingBranch, CarryingTheOtherBranchKeepsEveryDecision) {
  const int frames = 40;
  RingDetectorParams every;
  every.alt_refit_frames = 1;
  const BranchCount ref = runSequence(every, frames, 12);
  const BranchCount carried = runSequence(RingDetectorParams(), frames, 12);
  std::printf("other branch fitted every frame: %d fits; carried: %d fits, %d carried\n",
              ref.alt_fits, carried.alt_fits, carried.alt_carried);
  EXPECT_EQ(ref.alt_carried, 0);
  EXPECT_GE(carried.alt_carried, frames / 4); // the rule must actually skip fits here
  EXPECT_LT(carried.alt_fits, ref.alt_fits);
  ASSERT_EQ(ref.normals.size(), carried.normals.size());
  EXPECT_EQ(ref.rings, carried.rings);
  EXPECT_EQ(ref.wrong, carried.wrong);
  int differ = 0;
  for (size_t i = 0; i < ref.normals.size(); ++i) {
    const bool a = cv::norm(ref.normals[i]) > 0, b = cv::norm(carried.normals[i]) > 0;
    if (a != b || (a && axisAngleDeg(ref.normals[i], carried.normals[i]) > 1.0))
      ++differ;
  }
  EXPECT_EQ(differ, 0) << "rings whose normal moved by > 1 deg (another branch)";
}
