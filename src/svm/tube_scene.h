// A small, self-contained synthetic scene for the svmdetect tests and the benchmark: a shaded
// tube (the arm, a swept sphere around a 3-D backbone) with a braided texture and green ring
// bands over procedural tissue, rendered through a pinhole camera, with the exact arm mask and
// backbone. It is NOT the project's scene renderer (src/synth/); it exists so the classifier
// and geometry can be tested against exact truth without it.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "common/camera_model.h"

namespace sf {

struct TubeSceneParams {
  int width = 640, height = 360;
  double hfov_deg = 80;
  double diameter_mm = 14;
  unsigned seed = 1;
  // Backbone: when empty, a random two-arc (piecewise constant curvature) backbone entering
  // from an image border, at distances in [min_z, max_z].
  std::vector<cv::Point3d> backbone;
  double min_z = 40, max_z = 100;
  bool rings = true;
  bool arm = true;          // false: tissue only
  double noise_sigma = 2.5; // sensor noise (8-bit levels)
  int style = 0;            // appearance family (tissue/arm colours, light), varied by seed
};

struct TubeScene {
  CameraModel camera;
  double diameter_mm = 0;
  std::vector<cv::Point3d> backbone; // camera frame (mm), ~1 mm spacing
  cv::Mat image;                     // 8-bit BGR
  cv::Mat mask;                      // 8-bit, 255 where a pixel centre's ray hits the tube
  // Diagnostics only (empty when the scene source has no such truth): 255 where an occluding
  // instrument is seen, and where a specular highlight adds more than 40 levels.
  cv::Mat instrument, highlight;
  bool has_instrument = false;
};

TubeScene renderTubeScene(const TubeSceneParams &p);

} // namespace sf
