/* Low-resolution analysis of a long/short exposure pair: block-mean thumbnails, the intensity
 * mapping function (IMF) from short to long luma, the exposure ratio and a motion (ghost) map.
 *
 * Images are 8-bit packed colour with 3 or 4 bytes per pixel; the three colour bytes start at
 * `color_offset` (0 for RGB/BGR/RGBx/BGRx, 1 for xRGB/xBGR). Everything here is independent
 * of the channel order (luma is the channel mean), so RGB and BGR share the code. */
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace sf {
namespace hdr {

struct PairAnalysisParams {
  /* Thumbnail cell size in pixels (power of two). */
  int block = 8;
  /* A cell is "moving" when the mean absolute difference between the long luma and the short
   * luma mapped through the IMF exceeds this many 8-bit levels (plus ghost_rel * level). */
  float ghost_abs = 10.f;
  float ghost_rel = 0.12f;
  /* Long pixels at or above this level are treated as clipped. */
  int clip_level = 250;
};

struct PairAnalysis {
  int block = 8;
  cv::Size full;       /* full-resolution size */
  cv::Size low;        /* thumbnail size: ceil(full / block) */
  cv::Mat long_thumb;  /* CV_32FC3 block means of the long image, 0..255 */
  cv::Mat short_thumb; /* CV_32FC3 block means of the short image */
  cv::Mat long_clip;   /* CV_32F fraction of clipped long pixels per cell */
  /* IMF: expected long luma for each short luma level (0..255), monotone. */
  std::array<float, 256> imf{};
  /* Estimated exposure ratio long/short over well-exposed pixels (1 for identical frames). */
  double exposure_ratio = 1.0;
  /* Mean luma of each image (0..255), from the thumbnails. */
  double long_mean = 0.0, short_mean = 0.0;
  /* CV_8U, 255 where the cell is judged moving (after a one-cell dilation). */
  cv::Mat motion;
  /* Fraction of cells marked moving. */
  double motion_fraction = 0.0;
};

/* Block-mean thumbnails of one image (CV_32FC3 result, cells at the right/bottom border are
 * partial), from every `row_step`-th row of each cell (all columns). `img` is CV_8UC3 or
 * CV_8UC4. */
void blockThumbnail(const cv::Mat &img, int color_offset, int block, cv::Mat &thumb,
                    int row_step = 1);

/* Mean luma (channel mean) of an image from a sparse grid (every `step`-th row and column);
 * used to tell the long frame from the short one in an alternating stream. */
double meanLuma(const cv::Mat &img, int color_offset, int step = 4);

class PairAnalyzer {
public:
  /* IMF, exposure ratio and means; with `with_thumbnails` the thumbnails and per-cell clip
   * fractions, with `with_motion` the motion map (the per-cell data come from one extra
   * sparse pass over the full-resolution pair). */
  void analyze(const cv::Mat &long_img, const cv::Mat &short_img, int color_offset,
               const PairAnalysisParams &params, bool with_motion, PairAnalysis &out,
               bool with_thumbnails = true);

private:
  std::array<uint32_t, 64 * 64> joint_{};
  std::vector<uint32_t> cell_n_, cell_clip_, cell_bad_, cell_mad_, cell_pred_;
  std::array<uint8_t, 766> luma_of_sum_{}; /* (b + g + r) / 3 */
  std::array<int16_t, 766> imf_of_sum_{};  /* rounded IMF of (b + g + r) / 3 */
};

} // namespace hdr
} // namespace sf
