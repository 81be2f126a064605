// An rviz-like 3-D view of the arm base frame (sf_base), drawn with OpenCV: the base axes and a
// floor grid, the control model's arm (a tube through the commanded connectors), the detected
// ring positions and the backbone through them, the arm's detected centre line and the endoscope
// camera frustum, coloured by the deviation state (red in alarm). Plain data in.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "common/camera_model.h"
#include "overlay/overlay_drawer.h"

namespace sf {

struct SceneViewpoint {
  double azimuth_deg = 45;    // around sf_base z, from +x towards +y
  double elevation_deg = 25;  // above the sf_base xy plane
  double distance_mm = 300;   // from the look-at point
  cv::Vec3d target{0, 0, 60}; // look-at point in sf_base (mm)
  double fov_deg = 45;        // horizontal field of view of the virtual camera
};

struct SceneRing {
  int index = -1;
  cv::Vec3d center, normal; // sf_base, mm
};

struct SceneContent {
  std::vector<cv::Vec3d> commanded; // commanded connector positions, sf_base, by index
  double arm_diameter_mm = 14;
  std::vector<SceneRing> rings;          // registered detected rings
  std::vector<cv::Vec3d> arm_centerline; // registered arm centre line
  bool has_camera = false;
  cv::Matx44d camera_to_base = cv::Matx44d::eye();
  CameraModel camera; // for the frustum shape
  DeviationState state = DeviationState::None;
  double level = 0;
};

class SceneView {
public:
  // Projects a point of sf_base to the output image of size @size; false behind the viewer.
  static bool project(const SceneViewpoint &vp, cv::Size size, const cv::Vec3d &p, cv::Point2d *px,
                      double *depth = nullptr);
  // Clears @img (CV_8UC3/CV_8UC4) and draws the scene.
  static void render(cv::Mat &img, bool rgb_order, const SceneViewpoint &vp,
                     const SceneContent &scene);
};

} // namespace sf
