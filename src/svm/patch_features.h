// Patch features for the arm/background classifier: colour statistics in CIE Lab and texture
// (gradient statistics, rotation-invariant LBP), computed on a subsampled grid of each patch.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace sf {

// Bumped whenever the meaning or order of the features changes: a model records the version it
// was trained with and is refused by code of another version.
constexpr int kPatchFeatureVersion = 1;
constexpr int kPatchFeatureCount = 30;
constexpr int kGreenFractionFeature = 12; // index of "green_fraction" (ring-band colour)

struct PatchFeatureConfig {
  int patch_size = 25; // square patches (px)
  int sample_step = 3; // features use every sample_step-th pixel in x and y
  // Samples per patch side: ceil(patch_size / sample_step).
  int samplesPerSide() const { return (patch_size + sample_step - 1) / sample_step; }
  // Throws std::invalid_argument when the configuration cannot give meaningful texture features.
  void validate() const;
};

const std::vector<std::string> &patchFeatureNames();

// Patch grid of a frame: patch (r, c) covers [origin_x + c*stride, +patch_size) x [...).
struct PatchGrid {
  int patch_size = 0, stride = 0;
  int origin_x = 0, origin_y = 0;
  int cols = 0, rows = 0;
  int count() const { return cols * rows; }
  cv::Rect rect(int r, int c) const {
    return {origin_x + c * stride, origin_y + r * stride, patch_size, patch_size};
  }
  // Grid centred in a width x height frame; empty (0 patches) when the frame is smaller than
  // one patch.
  static PatchGrid centred(int width, int height, int patch_size, int stride);
};

// Channel layout of the pixels handed in (so RGB/BGR/RGBx frames need no conversion).
struct PixelLayout {
  int channels = 3;        // bytes per pixel: 3 or 4
  int r = 2, g = 1, b = 0; // byte offsets of red, green, blue (default: BGR)
  static PixelLayout bgr() { return {3, 2, 1, 0}; }
  static PixelLayout rgb() { return {3, 0, 1, 2}; }
};

// Computes features of many patches at once. Holds its scratch buffers: reuse one instance per
// stream so nothing is allocated per frame once the sizes are stable.
class PatchFeatureExtractor {
public:
  explicit PatchFeatureExtractor(const PatchFeatureConfig &cfg = {});
  const PatchFeatureConfig &config() const { return cfg_; }

  // Features of the patches at the top-left corners @tl (each patch must lie inside @image).
  // @out is resized to tl.size() x kPatchFeatureCount (CV_32F, one row per patch).
  void compute(const cv::Mat &image, const PixelLayout &layout, const std::vector<cv::Point> &tl,
               cv::Mat &out);
  // Features of every patch of @grid, in row-major grid order.
  void computeGrid(const cv::Mat &image, const PixelLayout &layout, const PatchGrid &grid,
                   cv::Mat &out);

private:
  void gatherAndConvert(const cv::Mat &image, const PixelLayout &layout,
                        const std::vector<cv::Point> &tl);
  PatchFeatureConfig cfg_;
  std::vector<cv::Point> grid_tl_;
  cv::Mat mosaic_lab_; // Lab samples, one n x n block per patch
};

} // namespace sf
