// The synthetic endoscopic scene: everything armsynthsrc and the dataset exporter render.
// All lengths in millimetres, angles in degrees, times in seconds. Frames: "sf_base" (arm base,
// z along the unbent arm), "camera" (OpenCV: x right, y down, z forward), "tracker",
// "endoscope_locator", "base_locator" (docs/pose-streams.md). The JSON schema of a scene file
// is documented in docs/synthetic-scenes.md; parseScene() is its reader.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "synth/pcc_arm.h"

namespace sf::synth {

// A rigid transform "parent -> child": maps child coordinates to parent coordinates.
struct RigidTransform {
  cv::Matx33d R = cv::Matx33d::eye();
  cv::Vec3d t{0, 0, 0};
  cv::Vec3d apply(const cv::Vec3d &p) const { return R * p + t; }
  RigidTransform inverse() const { return {R.t(), -(R.t() * t)}; }
  RigidTransform operator*(const RigidTransform &o) const { return {R * o.R, R * o.t + t}; }
  cv::Matx44d matrix() const;
  // Unit quaternion [w, x, y, z] (w >= 0).
  std::array<double, 4> quaternion() const;
  static RigidTransform fromQuaternion(const cv::Vec3d &t, double w, double x, double y, double z);
};

// value(t) = amplitude * sin(2 pi t / period + phase); phase < -360 means "from the seed".
struct Oscillation {
  double amplitude = 0;
  double period_s = 5;
  double phase_deg = -1000;
};

struct SegmentMotion {
  Oscillation curvature; // 1/mm
  Oscillation phi;       // degrees
};

struct ArmSpec {
  std::vector<ArmSegment> segments;  // 1..4
  std::vector<SegmentMotion> motion; // same size as segments (commanded shape over time)
  double diameter = 14.0;
  double ring_width = 3.0;
  double base_extension = 30.0;              // straight rigid mount before the base ring
  double tip_extension = 4.0;                // straight tip piece after the last connector
  cv::Vec3d sleeve_albedo{0.78, 0.76, 0.72}; // linear RGB
  cv::Vec3d ring_albedo{0.10, 0.62, 0.22};
  double sleeve_specular = 0.18, sleeve_shininess = 12;
  double ring_specular = 0.35, ring_shininess = 40;
  double braid_pitch = 4.0; // braided-sleeve pattern period along the arm (mm)
  double braid_contrast = 0.25;
};

struct CameraSpec {
  std::string calibration; // OpenCV / ROS YAML; empty: use hfov_deg
  double hfov_deg = 70.0;
  std::array<double, 5> distortion{{0, 0, 0, 0, 0}}; // k1 k2 p1 p2 k3 when no calibration
  cv::Vec3d position{-100, -40, -20};                // sf_base
  cv::Vec3d target{0, 5, 40};
  cv::Vec3d up{-1, 0, 0};  // direction that appears up in the image
  double wobble_mm = 2.0;  // smooth camera motion amplitude (translation)
  double wobble_deg = 1.0; // rotation amplitude
  double wobble_period_s = 7.0;
};

struct TissueSpec {
  double distance = 215.0;         // from the initial camera position along its optical axis
  double curvature_radius = 260.0; // the wall curves towards the camera (concave cavity)
  double fold_amplitude = 5.0;     // smooth folds (mm)
  double fold_wavelength = 45.0;
  cv::Vec3d albedo{0.80, 0.33, 0.30}; // linear RGB of the tissue base colour
  double color_variation = 0.35;
  double vessel_density = 1.0; // relative number of vessels
  double specular = 0.9, shininess = 28;
  double wetness = 0.5; // fraction of the surface with strong wet highlights
  double texel_mm = 0.12;
  int texture_size = 2048;
};

struct InstrumentSpec {
  bool enabled = false;
  cv::Vec3d tip{-25, 30, 60};           // sf_base
  cv::Vec3d direction{-0.3, 0.9, -0.2}; // from the tip towards the shaft
  double diameter = 5.0;
  double length = 250.0;
  cv::Vec3d albedo{0.45, 0.46, 0.48};
  double specular = 1.2, shininess = 60;
  double sway_mm = 4.0, sway_period_s = 5.0;
};

struct LightSpec {
  double intensity = 1.0; // irradiance at reference_distance, relative to full scale
  double reference_distance = 120.0;
  double specular = 1.0;    // global gain of the specular lobes
  double vignetting = 0.35; // 0 = none, 1 = full cos^4 fall-off
};

struct SensorSpec {
  double noise_sigma = 1.5; // DN (8-bit)
  double exposure = 1.0;
  bool alternate = false; // even frames long (exposure), odd frames short (exposure / ratio)
  double exposure_ratio = 4.0;
  int motion_blur = 1;  // sub-frames averaged per frame (1 = off)
  double shutter = 0.5; // exposure time as a fraction of the frame period (motion blur)
};

// Scripted deviation of the real arm from the commanded shape (an external force).
struct Perturbation {
  double start_s = 0, end_s = 0; // active in [start, end]
  double ramp_s = 0.2;           // smooth onset and release
  double amount_mm = 5.0;        // tip displacement at full strength
  double direction_deg = 90.0;   // direction of the extra bending, about sf_base z
  int segment = -1;              // -1: all segments bend; else only this one (0-based)
};

// Static transforms of the tracking setup (docs/pose-streams.md).
struct TrackingSpec {
  RigidTransform tracker_to_base_locator;     // base locator on the rack (fixed)
  RigidTransform base_locator_to_sf_base;     // base registration
  RigidTransform endoscope_locator_to_camera; // hand-eye calibration
  cv::Vec3d volume_min{-400, -400, 900}, volume_max{400, 400, 2400};
  TrackingSpec();
};

struct Scene {
  uint64_t seed = 1;
  bool animate = true;
  ArmSpec arm;
  CameraSpec camera;
  TissueSpec tissue;
  InstrumentSpec instrument;
  LightSpec light;
  SensorSpec sensor;
  std::vector<Perturbation> perturbations;
  TrackingSpec tracking;

  Scene(); // the default scene (2 segments, 3 rings)
  // Sets the number of segments, keeping existing ones and filling new ones with defaults.
  void setSegmentCount(int n);
};

// Parses a JSON scene (text); fields not given keep their defaults. Throws std::runtime_error
// "<what>: field 'arm.segments[1].curvature' ..." naming the offending field.
Scene parseScene(const std::string &json_text, const std::string &what = "scene");
Scene loadScene(const std::string &path);
// Checks ranges and geometric consistency (e.g. curvature * radius < 1); throws like parseScene.
void validateScene(const Scene &scene, const std::string &what = "scene");
// The scene as JSON (the same schema parseScene reads), e.g. to store randomised scenes.
std::string sceneToJson(const Scene &scene);

} // namespace sf::synth
