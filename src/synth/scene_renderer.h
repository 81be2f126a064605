// SceneRenderer: renders frames of a synthetic endoscopic scene (src/synth/scene.h) with exact
// ground truth. Shared by the armsynthsrc element and the sf-synth-export tool.
//
// Image formation (linear sensor, 8-bit):
//   DN = clip(exposure * vignetting * E(d) * (albedo * cos + specular * gloss * cos^n)) + noise
// with a point light at the camera centre (the endoscope tip), E(d) = intensity * (d0 / d)^2.
// Geometry: the arm tube (radius D/2 around the PCC backbone, hemispherical end caps) and the
// instrument are triangle meshes rasterised with a z-buffer; every pixel next to a boundary is
// then re-classified and anti-aliased with its exact analytic signed distance (band edges: the
// projected edge-circle conics; silhouettes: distance of the pixel ray from the backbone curve).
// So the mask and the ring bands agree with the analytic truth at pixel centres, and the
// anti-aliased edge (coverage 0.5) lies on the truth to first order. The tissue wall is ray-cast
// exactly on an 8-pixel grid and interpolated in between (smooth surface, not part of the truth).
//
// Pixel coordinates are edge-based (centre of pixel (0,0) is (0.5, 0.5)); the camera follows
// CameraModel's conventions. With lens distortion the frame is rendered on an undistorted
// canvas and remapped; truth ellipses are then in undistorted pixel coordinates of the output
// camera and points (backbone_px, projected_center) are distorted (CameraModel::project()).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "common/camera_model.h"
#include "synth/circle_projection.h"
#include "synth/scene.h"
#include "synth/scene_motion.h"

namespace sf::synth {

// Labels of the label image (RenderedFrame::labels).
enum : uint8_t {
  kLabelBackground = 0,
  kLabelSleeve = 1,   // arm body, caps and mount
  kLabelRingBase = 2, // ring band k has label kLabelRingBase + k (k = 0..4)
  kLabelInstrument = 8,
};
inline bool isArmLabel(uint8_t l) {
  return l >= kLabelSleeve && l < kLabelInstrument;
}

struct TruthRing {
  int index = 0;
  double s = 0;                 // arc length of the band centre (mm)
  cv::Vec3d center, normal;     // camera frame
  ProjectedEllipse edges[2];    // [0] base-side edge, [1] tip-side edge (undistorted pixels)
  cv::Point2d projected_center; // CameraModel::project(center) (NaN if behind the camera)
  double visible_fraction = 0;  // of the band's mid circle: in the image, facing, unoccluded
  bool in_view = false;         // any part of the band's edge circles inside the image
};

struct TruthConnector {
  int index = 0;
  cv::Vec3d commanded, actual; // sf_base (mm)
  cv::Vec3d commanded_normal, actual_normal;
  RigidTransform commanded_pose, actual_pose; // sf_base -> connector frame
};

struct FrameTruth {
  uint64_t frame_number = 0;
  double time_s = 0;
  CameraModel camera;
  int width = 0, height = 0;
  bool arm_in_view = false;
  double arm_diameter = 0;
  std::vector<cv::Vec3d> backbone;      // camera frame, s from 0 to the tip, ~1 mm apart
  std::vector<cv::Point2d> backbone_px; // projections (NaN behind the camera)
  std::vector<TruthRing> rings;
  std::vector<TruthConnector> connectors;
  RigidTransform camera_to_base; // maps camera coordinates to sf_base (camera pose in sf_base)
  RigidTransform tracker_to_endoscope_locator, tracker_to_base_locator;
  double exposure = 1.0;
  bool exposure_long = false;
  double perturbation_mm = 0;
  uint64_t arm_pixel_count = 0;
};

struct RenderOptions {
  bool mask = true;               // fill RenderedFrame::mask
  bool diffuse = false;           // fill RenderedFrame::diffuse (noise-free, specular-free)
  bool labels = false;            // fill RenderedFrame::labels
  bool noise = true;              // add sensor noise to bgr
  double frame_duration_s = 0.02; // frame period, for the motion-blur shutter
};

struct RenderedFrame {
  cv::Mat bgr;     // CV_8UC3, width x height (owned by the caller, reused)
  cv::Mat mask;    // CV_8UC1, 255 = arm (pixel centre inside the arm)
  cv::Mat diffuse; // CV_8UC3
  cv::Mat labels;  // CV_8UC1, see the label enum
  FrameTruth truth;
};

class SceneRenderer {
public:
  SceneRenderer();
  ~SceneRenderer();
  SceneRenderer(const SceneRenderer &) = delete;
  SceneRenderer &operator=(const SceneRenderer &) = delete;

  // Prepares textures, tables and buffers. The camera is the scene's calibration file (its size
  // must match) or a pinhole from its field of view; pass `camera` to override both.
  // Throws std::runtime_error for impossible set-ups (message names the field).
  void configure(const Scene &scene, int width, int height, const CameraModel *camera = nullptr);
  bool configured() const;
  const Scene &scene() const;
  const CameraModel &camera() const;
  int width() const;
  int height() const;

  // Changes the exposure between frames (cheap; everything else needs configure()).
  void setExposure(double exposure);

  // Relative exposure and long/short flag of frame `index` (sensor.alternate).
  double frameExposure(uint64_t index, bool *is_long = nullptr) const;

  // Renders frame `index` at scene time `time_s` (seconds). Deterministic: the same scene,
  // seed, size, index and time give bit-identical output.
  void render(uint64_t index, double time_s, RenderedFrame &out,
              const RenderOptions &options = RenderOptions());

  // Truth only (no pixels): geometry, connectors, poses; visibility fields need a render.
  FrameTruth truthOnly(uint64_t index, double time_s) const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

} // namespace sf::synth
