// The scene at one instant: commanded and actual (perturbed) arm shapes, camera pose, tracker
// poses and instrument position, all smooth functions of time and the seed.
#pragma once

#include <cstdint>
#include <vector>

#include "synth/pcc_arm.h"
#include "synth/scene.h"

namespace sf::synth {

struct SceneState {
  double time_s = 0;
  std::vector<ArmSegment> commanded_segments, actual_segments;
  PccBackbone commanded, actual;
  RigidTransform base_to_camera; // "sf_base -> camera": camera pose in sf_base
  RigidTransform tracker_to_endoscope_locator;
  RigidTransform tracker_to_base_locator;
  double perturbation_mm = 0; // |actual tip - commanded tip|
  bool instrument = false;
  cv::Vec3d instrument_tip, instrument_dir; // sf_base; dir is unit, from the tip to the shaft
};

SceneState evaluateScene(const Scene &scene, double time_s);

// Deterministic pseudo-random numbers derived from the seed (portable, unlike <random>'s
// distributions): a uniform double in [0, 1) for (seed, tag).
double seededUnit(uint64_t seed, uint64_t tag);
uint64_t mix64(uint64_t x);

// The camera's pose in sf_base from a look-at description (OpenCV axes: y down in the image).
RigidTransform lookAt(const cv::Vec3d &position, const cv::Vec3d &target, const cv::Vec3d &up);

} // namespace sf::synth
