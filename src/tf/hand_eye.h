/* Hand-eye calibration of the tracked endoscope: from pairs (tracker <- endoscope locator,
 * camera <- calibration board) compute the static link locator <- camera with every method of
 * cv::calibrateHandEye, and judge each by how consistently it places the (fixed) board in the
 * tracker frame. */
#pragma once

#include "common/camera_model.h"
#include "common/camera_model.h"
#include "tf/rigid_pose.h"

#include <opencv2/core.hpp>

#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace sf {
namespace tf {

struct HandEyePair {
  Pose tracker_from_locator; /* the tracker's pose of the endoscope locator */
  Pose camera_from_board;    /* the board's pose in the camera (solvePnP) */
};

struct HandEyeResult {
  std::string method; /* "tsai", "park", "horaud", "andreff", "daniilidis" */
  bool ok = false;
  Pose locator_from_camera;      /* the static link endoscope_locator -> camera */
  double rms_translation_mm = 0; /* RMS spread of the board origin in the tracker frame */
  double rms_rotation_deg = 0;   /* RMS spread of the board orientation in the tracker frame */
  std::string error;
};

/* Runs all five methods (needs >= 3 pairs with non-parallel rotation axes). Results are sorted
 * as the methods are listed above; pick by the residuals. */
std::vector<HandEyeResult> calibrateHandEyeAll(const std::vector<HandEyePair> &pairs);
/* The board's pose spread for a given locator <- camera. */
void handEyeResiduals(const std::vector<HandEyePair> &pairs, const Pose &locator_from_camera,
                      double *rms_translation_mm, double *rms_rotation_deg);

/* The pose of a chessboard (pattern = inner corners, square size in mm; board frame: origin at
 * the first inner corner, x along the rows, z into the board) in the camera, from one image.
 * Returns false with *why when the board is not found. *rms_px: reprojection RMS. */
bool chessboardPose(const cv::Mat &image, cv::Size pattern, double square_mm,
                    const CameraModel &camera, Pose *camera_from_board, double *rms_px,
                    std::string *why);

} // namespace tf
} // namespace sf
