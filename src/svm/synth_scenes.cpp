#include "svm/synth_scenes.h"

#include <cmath>

#include <opencv2/core.hpp>

#include "synth/random_scene.h"
#include "synth/scene.h"
#include "synth/scene_renderer.h"

namespace sf {

TubeScene renderSynthScene(uint64_t seed, int width, int height, SynthVariation variation) {
  // The renderer's own randomisation (arm shape and size, sleeve and tissue, light, noise,
  // camera, instruments), with the camera brought closer in part of the scenes so that the
  // 40-100 mm range of the distance goal is well covered.
  synth::Scene sc = synth::randomScene(seed);
  const double u = synth::seededUnit(seed, 77);
  const double f = 0.45 + 0.55 * u; // 0.45..1 x the renderer's 80..190 mm
  const cv::Vec3d d = sc.camera.position - sc.camera.target;
  const double dist = cv::norm(d);
  sc.camera.position = sc.camera.target + f * d;
  sc.tissue.distance -= (1 - f) * dist; // the tissue stays as far behind the arm
  sc.light.reference_distance *= f;     // and the exposure as good
  if (variation == SynthVariation::kHeldOut) {
    // Outside everything the training scenes draw: darker exposure and a pale green-grey
    // sleeve (not one of the renderer's four sleeve families).
    sc.sensor.exposure *= 0.55;
    sc.arm.sleeve_albedo = {0.62, 0.72, 0.62};
  }
  synth::validateScene(sc, "svm benchmark scene");
  synth::SceneRenderer r;
  r.configure(sc, width, height);
  synth::RenderedFrame fr;
  synth::RenderOptions opt;
  opt.labels = true;
  opt.diffuse = true;
  r.render(seed % 5000, 0.02 * double(seed % 5000), fr, opt);
  TubeScene s;
  s.camera = fr.truth.camera;
  s.diameter_mm = fr.truth.arm_diameter;
  // The truth backbone runs over the bending segments; the tube also covers the straight rigid
  // mount before them and the tip piece after them (same radius, same axis continued), which
  // are seen and measured like the rest: extend the axis over both (1 mm steps, along the end
  // tangents, second-order differences of the ~1 mm truth samples).
  const auto &tb = fr.truth.backbone;
  const size_t nb = tb.size();
  auto pt = [](const cv::Vec3d &v) { return cv::Point3d(v[0], v[1], v[2]); };
  if (nb >= 3) {
    const cv::Vec3d t0 = cv::normalize(-3 * tb[0] + 4 * tb[1] - tb[2]);
    const cv::Vec3d t1 = cv::normalize(3 * tb[nb - 1] - 4 * tb[nb - 2] + tb[nb - 3]);
    const int nbase = int(std::ceil(sc.arm.base_extension)),
              ntip = int(std::ceil(sc.arm.tip_extension));
    for (int k = nbase; k >= 1; --k)
      s.backbone.push_back(pt(tb[0] - (sc.arm.base_extension * k / nbase) * t0));
    for (const auto &b : tb)
      s.backbone.push_back(pt(b));
    for (int k = 1; k <= ntip; ++k)
      s.backbone.push_back(pt(tb[nb - 1] + (sc.arm.tip_extension * k / ntip) * t1));
  } else {
    for (const auto &b : tb)
      s.backbone.push_back(pt(b));
  }
  s.image = fr.bgr.clone();
  s.mask = fr.mask.clone();
  s.has_instrument = sc.instrument.enabled;
  s.instrument = fr.labels == synth::kLabelInstrument;
  cv::Mat spec;
  cv::subtract(fr.bgr, fr.diffuse, spec); // saturates at 0
  cv::Mat ch[3];
  cv::split(spec, ch);
  s.highlight = cv::max(ch[0], cv::max(ch[1], ch[2])) > 40;
  return s;
}

} // namespace sf
