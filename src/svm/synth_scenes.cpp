#include "svm/synth_scenes.h"

#include <random>

#include "synth/scene.h"
#include "synth/scene_renderer.h"

namespace sf {

TubeScene renderSynthScene(uint64_t seed, int width, int height, SynthVariation variation) {
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + 3);
  std::uniform_real_distribution<double> u(0, 1);
  auto between = [&](double a, double b) { return a + (b - a) * u(rng); };
  synth::Scene sc;
  sc.seed = seed;
  const bool held = variation == SynthVariation::kHeldOut;
  // Camera: around the default pose, looking at a point near the arm, from 0.4 to 1 times the
  // default distance (arm depths of roughly 35 to 170 mm).
  sc.camera.target += cv::Vec3d(between(-10, 10), between(-10, 10), between(-15, 15));
  sc.camera.position += cv::Vec3d(between(-25, 25), between(-20, 20), between(-20, 20));
  sc.camera.position = sc.camera.target + (sc.camera.position - sc.camera.target) * between(0.4, 1.0);
  // Sleeve: greys (training) or a bluish/greenish-grey (held out).
  const double g = between(0.62, 0.86);
  sc.arm.sleeve_albedo = held ? cv::Vec3d(g * 0.85, g * 0.92, g * 1.0)
                              : cv::Vec3d(g, g * between(0.95, 1.0), g * between(0.9, 0.97));
  sc.arm.braid_contrast = between(0.15, 0.35);
  sc.arm.braid_pitch = between(3.0, 5.0);
  // Tissue: red/pink range; held-out scenes darker and more saturated.
  sc.tissue.albedo = held ? cv::Vec3d(between(0.55, 0.7), between(0.18, 0.25), between(0.16, 0.22))
                          : cv::Vec3d(between(0.72, 0.9), between(0.28, 0.42), between(0.25, 0.38));
  sc.tissue.color_variation = between(0.2, 0.5);
  sc.tissue.vessel_density = between(0.5, 1.6);
  sc.tissue.wetness = between(0.2, 0.8);
  sc.light.intensity = held ? between(0.55, 0.7) : between(0.75, 1.3);
  sc.instrument.enabled = u(rng) < 0.3;
  synth::SceneRenderer r;
  r.configure(sc, width, height);
  synth::RenderedFrame f;
  const uint64_t index = seed % 5000;
  r.render(index, between(0, 30), f);
  TubeScene s;
  s.camera = f.truth.camera;
  s.diameter_mm = f.truth.arm_diameter;
  for (const auto &b : f.truth.backbone)
    s.backbone.emplace_back(b[0], b[1], b[2]);
  s.image = f.bgr.clone();
  s.mask = f.mask.clone();
  return s;
}

} // namespace sf
