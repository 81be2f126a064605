// Which end of the ring chain is the arm's base, from the image (tube_continuation): on the
// benchmark's arm scenes (src/synth, exact truth) the tube is seen to continue beyond the base
// ring (the 30 mm mount) and between rings, never beyond the tip ring (a 4 mm tip piece and its
// cap); an axis seen end-on or running out of the image says nothing. And the numbering that
// uses it: the benchmark scene whose base is in view while the tip runs out at the border, which
// the border rule alone numbers the wrong way round.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "bench_scenes.h"
#include "ring/ring_detector.h"
#include "ring/tube_continuation.h"
#include "ring_scene.h"
#include "synth/scene_renderer.h"

using namespace sf::ring;

namespace {

struct Tally {
  int continues = 0, ends = 0, unknown = 0;
  void add(TubeBeyond t) {
    continues += t == TubeBeyond::Continues;
    ends += t == TubeBeyond::Ends;
    unknown += t == TubeBeyond::Unknown;
  }
};

} // namespace

TEST(TubeContinuation, TellsTheBaseMountFromTheTipOnTheBenchmarkScenes) {
  Tally base, tip, between;
  for (double dist : {50.0, 80.0})
    for (int k : {0, 1, 3, 4}) { // the views that show a chain end (2 and 5 show one ring)
      const sf::synth::Scene s = sftest::benchArmScene(dist, k);
      sf::synth::SceneRenderer ren;
      sf::synth::RenderedFrame fr;
      sf::synth::RenderOptions ro;
      ro.mask = false;
      ren.configure(s, 1920, 1080);
      ren.render(0, 0.4 * k, fr, ro);
      const ImageView img = sftest::packedView(fr.bgr, PixelLayout::BGR);
      const int last = static_cast<int>(fr.truth.rings.size()) - 1;
      for (const auto &t : fr.truth.rings) {
        if (t.visible_fraction < 0.3)
          continue;
        auto probe = [&](const cv::Vec3d &axis) {
          return tubeBeyond(img, ren.camera(), t.center, axis, s.arm.diameter, s.arm.ring_width);
        };
        // truth normals point base -> tip
        if (t.index == 0)
          base.add(probe(-t.normal));
        if (t.index == last)
          tip.add(probe(t.normal));
        if (t.index < last)
          between.add(probe(t.normal));
      }
    }
  // Never the wrong answer, and decisive in some views (always Unknown would be no help).
  EXPECT_EQ(base.ends, 0);
  EXPECT_EQ(tip.continues, 0);
  EXPECT_EQ(between.ends, 0);
  std::printf("base: %d continues %d unknown; tip: %d ends %d unknown; between: %d continues %d "
              "unknown\n",
              base.continues, base.unknown, tip.ends, tip.unknown, between.continues,
              between.unknown);
  EXPECT_GE(base.continues, 2) << base.unknown << " unknown";
  EXPECT_GE(tip.ends, 1) << tip.unknown << " unknown";
  EXPECT_GE(between.continues, 4) << between.unknown << " unknown";
}

TEST(TubeContinuation, SaysNothingEndOnOutsideTheImageOrWithoutATube) {
  sftest::SceneParams p;
  p.cam = sf::CameraModel::fromFov(1280, 720, 70);
  p.ring_diameter = 14;
  p.rings = sftest::armRings({-20, 0, 60}, {1, 0, 0}, 2, 25, 0, {0, 0, 1});
  p.lead_in_mm = 60;
  p.tail_mm = 4;
  std::vector<sftest::RingTruth> truth;
  const cv::Mat rgb = sftest::renderScene(p, &truth);
  const ImageView img = sftest::packedView(rgb, PixelLayout::RGB);
  const sf::CameraModel &cam = p.cam;
  const cv::Vec3d n(1, 0, 0);
  // Side view: base continues, tip ends (on RGB and on UYVY read in place).
  EXPECT_EQ(tubeBeyond(img, cam, p.rings[0].center, -n, 14, 3), TubeBeyond::Continues);
  EXPECT_EQ(tubeBeyond(img, cam, p.rings[1].center, n, 14, 3), TubeBeyond::Ends);
  const int stride = 2 * rgb.cols + 8;
  const std::vector<std::uint8_t> uyvy = sftest::toUyvy(rgb, stride);
  ImageView yv;
  yv.layout = PixelLayout::UYVY;
  yv.width = rgb.cols;
  yv.height = rgb.rows;
  yv.plane[0] = uyvy.data();
  yv.stride[0] = stride;
  EXPECT_EQ(tubeBeyond(yv, cam, p.rings[0].center, -n, 14, 3), TubeBeyond::Continues);
  EXPECT_EQ(tubeBeyond(yv, cam, p.rings[1].center, n, 14, 3), TubeBeyond::Ends);
  // An axis within 34 deg of the viewing ray: its continuation projects onto the ring.
  EXPECT_EQ(tubeBeyond(img, cam, p.rings[1].center, cv::normalize(cv::Vec3d(0.3, 0, 1)), 14, 3),
            TubeBeyond::Unknown);
  // A probe that leaves the image.
  EXPECT_EQ(tubeBeyond(img, cam, cv::Vec3d(36, 0, 60), n, 14, 3), TubeBeyond::Unknown);
  // Degenerate input.
  EXPECT_EQ(tubeBeyond(ImageView(), cam, p.rings[0].center, -n, 14, 3), TubeBeyond::Unknown);
  EXPECT_EQ(tubeBeyond(img, cam, cv::Vec3d(0, 0, -10), -n, 14, 3), TubeBeyond::Unknown);
  EXPECT_EQ(tubeBeyond(img, cam, cv::Vec3d(0, 0, 60), cv::Vec3d(0, 0, 1), 14, 3),
            TubeBeyond::Unknown);
}

// Benchmark scene 80 mm / 3 (bench_ringdetect --cases): the arm's base mount is in view at the
// lower left, the tip runs out at the top-right border. The border rule takes the tip end for
// the base; the tube beyond the base ring tells the ends apart, and a fresh detector numbers all
// three rings right in the first frame.
TEST(TubeContinuation, DetectorNumbersTheChainWhoseBaseIsInView) {
  const sf::synth::Scene s = sftest::benchArmScene(80, 3);
  sf::synth::SceneRenderer ren;
  sf::synth::RenderedFrame fr;
  sf::synth::RenderOptions ro;
  ro.mask = false;
  ren.configure(s, 1920, 1080);
  ren.render(0, 0.4 * 3, fr, ro);
  for (bool probe : {true, false}) {
    RingDetector rd;
    rd.setCamera(&ren.camera());
    RingDetectorParams p;
    p.ring_diameter_mm = s.arm.diameter;
    p.band_width_mm = s.arm.ring_width;
    p.base_from_tube = probe;
    rd.setParams(p);
    std::vector<RingDetection> det;
    rd.detect(sftest::packedView(fr.bgr, PixelLayout::BGR), det);
    int right = 0, wrong = 0;
    for (const auto &t : fr.truth.rings)
      for (const auto &d : det)
        if (cv::norm(d.image_center - t.projected_center) < 15 && d.index >= 0)
          (d.index == t.index ? right : wrong)++;
    if (probe) {
      EXPECT_EQ(right, 3);
      EXPECT_EQ(wrong, 0);
    } else {
      EXPECT_EQ(right + wrong, 3); // numbered, by the border rule alone ...
      EXPECT_EQ(wrong, 2);         // ... the wrong way round (ring 1 is right by symmetry)
    }
  }
}
