// Draws detections onto a video frame (in place, anti-aliased): the arm region outline, its
// centre line (red) and diameters (violet), the distance, ring edge ellipses with centres and
// indices, ring pose axes, the backbone through the rings, the warning level bar and the
// tracker/registration status. Plain data in, so it stays free of GStreamer.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "common/camera_model.h"
#include "fusion/deviation.h"

namespace sf {

struct OverlayEllipse {
  double cx = 0, cy = 0, a = 0, b = 0, angle = 0; // edge-based pixels, degrees
};

struct OverlayRing {
  int index = -1;
  std::vector<OverlayEllipse> edges;
  bool has_pose = false;
  cv::Vec3d center{0, 0, 0}, normal{0, 0, 1}; // camera frame, mm
  double confidence = 0;
};

struct OverlayArm {
  // Patch grid (pixels) and scores (> 0 = arm), row-major.
  double origin_x = 0, origin_y = 0, stride_x = 0, stride_y = 0, patch_w = 0, patch_h = 0;
  int cols = 0, rows = 0;
  std::vector<float> scores;
  std::vector<cv::Point2d> centerline; // edge-based pixels
  std::vector<double> diameter_px;
  bool has_distance = false;
  double distance_mm = 0;
};

enum class DeviationState { None, Unknown, Ok, Warning, Alarm };
// The warning status of the deviation evaluation (src/fusion) as drawn.
DeviationState toDeviationState(fusion::WarningStatus s);

struct OverlayStatus {
  std::string registration = "none"; // registration status string of the meta
  std::string reason;
  DeviationState deviation = DeviationState::None;
  double level = 0; // 0..1, meaningful unless deviation is None/Unknown
  std::string deviation_reason;
};

struct OverlayFrame {
  std::vector<OverlayRing> rings;
  std::vector<OverlayArm> arms;
  CameraModel camera; // valid when intrinsics are known (pose axes need it)
  OverlayStatus status;
};

namespace overlay {
enum Layer : unsigned {
  ARM_OUTLINE = 1u << 0,
  CENTERLINE = 1u << 1,
  DIAMETERS = 1u << 2,
  DISTANCE = 1u << 3,
  RINGS = 1u << 4,
  RING_AXES = 1u << 5,
  BACKBONE = 1u << 6,
  WARNING = 1u << 7,
  STATUS = 1u << 8,
  ALL = (1u << 9) - 1,
};
} // namespace overlay

struct OverlayStyle {
  int line_width = 0;    // px; 0 = from the image height (1 px per 540 lines)
  double font_scale = 0; // 0 = from the image height
  bool rgb_order = true; // channel order of the frame (RGB... vs BGR...)
  double axis_length_mm = 8;
};

// Draws @frame's layers onto @img (CV_8UC3 or CV_8UC4, any stride). Never allocates a frame-sized
// buffer; cost is proportional to what is drawn.
void drawOverlay(cv::Mat &img, const OverlayFrame &frame, unsigned layers,
                 const OverlayStyle &style);

} // namespace sf
