// The arm scenes of bench_ringdetect (src/synth, exact truth), shared with the tests that check
// single benchmark cases, so that both always render the same views.
#pragma once

#include <cmath>

#include <opencv2/core.hpp>

#include "synth/scene.h"

namespace sftest {

// A scene whose camera looks at ring `aim` from `dist` mm, from a direction varied by k.
inline sf::synth::Scene benchSceneAt(double dist, int k, int aim) {
  sf::synth::Scene s;
  s.seed = 1000 + k;
  s.sensor.noise_sigma = 2.0;
  const double a = 0.6 * k;
  const cv::Vec3d target(0, 4, 50.0 * aim);
  const cv::Vec3d dir = cv::normalize(
      cv::Vec3d(-100 + 30 * std::sin(a), -45 + 40 * std::cos(a), -40 + 25 * std::sin(1.7 * a)));
  s.camera.target = target;
  s.camera.position = target + dist * dir;
  s.camera.wobble_mm = 0.5;
  // The endoscope's auto exposure: the light is scaled so that the arm is not clipped at close
  // range (the renderer's irradiance falls with 1/d^2 from its 120 mm reference).
  s.light.intensity = std::pow(dist / s.light.reference_distance, 2.0);
  return s;
}

// Arm scene k at `dist` of the benchmark's accuracy table: aimed at ring k % 3, with the
// instrument partly occluding in every third scene.
inline sf::synth::Scene benchArmScene(double dist, int k) {
  sf::synth::Scene s = benchSceneAt(dist, k, k % 3);
  s.instrument.enabled = (k % 3 == 2);
  return s;
}

} // namespace sftest
