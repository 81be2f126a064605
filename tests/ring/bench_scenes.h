// The arm scenes and the ring-free views of bench_ringdetect (src/synth, exact truth), shared
// with the tests that check single benchmark cases, so that both always render the same views.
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

// Ring-free view v (0..3) of the false-ring measurement: looking away from the arm, each with a
// differently coloured, swaying green-ish instrument at its own distance and exposure.
inline sf::synth::Scene backgroundScene(int v) {
  struct View {
    cv::Vec3d target, position, tip, dir, albedo;
    double light;
  };
  const View views[4] = {
      {{0, 200, 60}, {-60, 160, 0}, {-10, 200, 55}, {-0.2, 0.9, -0.3}, {0.25, 0.45, 0.28}, 1.0},
      {{40, 180, 90}, {10, 120, 40}, {30, 175, 80}, {0.5, 0.6, -0.4}, {0.20, 0.50, 0.35}, 0.5},
      {{-60, 220, 20},
       {-120, 200, -30},
       {-70, 215, 15},
       {0.1, -0.8, -0.5},
       {0.30, 0.42, 0.20},
       2.0},
      {{20, 260, 120}, {0, 190, 60}, {15, 250, 110}, {-0.7, 0.2, -0.6}, {0.18, 0.40, 0.30}, 0.3}};
  sf::synth::Scene s;
  s.seed = 77 + v;
  s.sensor.noise_sigma = 2.0;
  s.camera.target = views[v].target; // looking away from the arm
  s.camera.position = views[v].position;
  s.instrument.enabled = true;
  s.instrument.tip = views[v].tip;
  s.instrument.direction = views[v].dir;
  s.instrument.albedo = views[v].albedo; // green-ish
  s.light.intensity = views[v].light;
  return s;
}

} // namespace sftest
