// Test-only renderer of ring-marker scenes with exact ground truth: the arm is a chain of
// cylinders through the ring centres, each ring a green band (a cylinder piece of the ring
// diameter and band width) whose far half the arm hides. Pixels are ray cast through the lens
// model (distortion included) and supersampled where objects meet (anti-aliasing); the lighting
// has a specular stripe along the arm (the camera is the light), the tissue a soft texture, and
// sensor noise is added. Used by the unit tests and the benchmark until armsynthsrc exists.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "common/camera_model.h"
#include "ring/ellipse.h"
#include "ring/image_view.h"

namespace sftest {

struct SceneRing {
  cv::Vec3d center; // mm, camera frame (band mid-plane)
  cv::Vec3d normal; // unit, base -> tip
};

struct SceneCylinder { // extra objects (an instrument shaft, ...)
  cv::Vec3d p0, p1;
  double radius;
  cv::Vec3b rgb;
};

struct SceneParams {
  sf::CameraModel cam;
  double ring_diameter = 15.0;
  double band_width = 3.0;
  std::vector<SceneRing> rings; // base first
  bool draw_arm = true;
  double lead_in_mm = 60.0; // arm length before ring 0 (along -normal)
  double tail_mm = 12.0;    // after the last ring
  std::vector<SceneCylinder> extras;
  std::vector<cv::Rect> occluders; // image rectangles covered by a grey instrument in front
  double noise_sigma = 2.0;        // DN
  double specular = 0.8;           // 0 = matte
  bool tissue_highlights = true;   // a few white specular blobs on the tissue
  int supersample = 4;             // per axis, at object boundaries
  std::uint32_t seed = 1;
  cv::Vec3b band_rgb{40, 175, 75};
  cv::Vec3b arm_rgb{175, 178, 186};
};

struct RingTruth {
  sf::ring::Ellipse edges[2];   // undistorted edge-based px: edge at -w/2 (base side), +w/2
  cv::Point2d projected_center; // undistorted px of the true centre
  double visible_fraction = 0;  // of the band's mid circle: front-facing, unoccluded, in image
};

// Renders packed RGB (CV_8UC3). truth gets one entry per ring.
cv::Mat renderScene(const SceneParams &p, std::vector<RingTruth> *truth);

// A typical arm: n rings spaced `spacing` mm starting at `base_center`, bending by
// `bend_deg` per segment about `bend_axis`.
std::vector<SceneRing> armRings(const cv::Vec3d &base_center, const cv::Vec3d &direction, int n,
                                double spacing, double bend_deg, const cv::Vec3d &bend_axis);

// Packs an RGB image into other layouts (for the colour-format tests).
// UYVY (BT.601, limited range) with the chroma of each even column: that pixel's own
// (filter_chroma false) or [1 2 1] / 4 over it and its neighbours (as capture hardware
// low-passes before subsampling).
std::vector<std::uint8_t> toUyvy(const cv::Mat &rgb, int stride, bool filter_chroma = false);
// UYVY whose chroma is each pixel pair's mean, sited between the two (GStreamer's chroma-site
// jpeg, as JPEG 4:2:2 and software encoders subsample).
std::vector<std::uint8_t> toUyvyCentred(const cv::Mat &rgb, int stride);
// 4:2:0 chroma of each 2x2 cell: [1 2 1] / 4 around its even column over both rows (MPEG-2
// siting, the default), or the cell's 2x2 mean (centred both ways, chroma-site jpeg, as JPEG and
// many software encoders average), or its top-left pixel alone (co-sited both ways, without a
// filter: the chroma-from-luma model's filter does not match it).
enum class Chroma420 { Mpeg2Filtered, Box, Point };
// full_range: BT.601 over 0-255 (JPEG, as jpegdec gives it) instead of limited range.
std::vector<std::uint8_t> toI420(const cv::Mat &rgb, int &ystride, int &cstride,
                                 Chroma420 filter = Chroma420::Mpeg2Filtered,
                                 bool full_range = false);
std::vector<std::uint8_t> toNv12(const cv::Mat &rgb, int &ystride, int &cstride,
                                 Chroma420 filter = Chroma420::Mpeg2Filtered,
                                 bool full_range = false);

// A view of a packed 3- or 4-byte cv::Mat (no copy) in the given layout.
sf::ring::ImageView packedView(const cv::Mat &m, sf::ring::PixelLayout layout);
// A view of toI420's or toNv12's bytes (layout I420 or NV12, the strides they returned).
sf::ring::ImageView planarView(const std::vector<std::uint8_t> &buf, sf::ring::PixelLayout layout,
                               int width, int height, int ystride, int cstride);

} // namespace sftest
