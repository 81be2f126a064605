/* The two-exposure merge of the STIFF-FLOP design document (section 8.2.3.2), as written, in
 * one pass: in HSV, the white areas of the long ("light") image are found (high value, low
 * saturation); there the value of the short ("dark") image minus the value of its darkest
 * pixel is added to the long value, and the summed value channel is scaled back into range.
 * Hue and saturation come from the exposure that carries the information: the short image
 * inside the white areas, the long one elsewhere (the document leaves this open).
 *
 * The per-pixel work is a 2-D lookup table over (V_long, V_short), built per frame for the
 * frame's darkest level (65536 entries), so no HSV conversion is done explicitly: rescaling
 * RGB by V_out / V_source keeps H and S exactly. */
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace sf {
namespace hdr {

struct HsvMergeParams {
  /* V (max of R, G, B) at or above which a long pixel may be "white". */
  int white_level = 235;
  /* Saturation (max - min) / max at or below which a bright long pixel is "white". */
  float white_saturation = 0.25f;
  /* The short image's "darkest pixel" is taken at this quantile of its V histogram, so that
   * a single dead or noisy pixel does not set it. */
  float dark_quantile = 0.001f;
};

class HsvMerger {
public:
  /* `motion` (optional, CV_8U, one byte per `block` x `block` cell, 255 = moving): white
   * areas inside moving cells keep the long exposure alone. `out` must be allocated with the
   * inputs' size and type (it may not alias an input). Padding bytes (x) are copied from the
   * long image. */
  void merge(const cv::Mat &long_img, const cv::Mat &short_img, int color_offset,
             const HsvMergeParams &params, const cv::Mat *motion, int block, cv::Mat &out);

  /* The darkest short level used by the last merge (0..255). */
  int lastDarkLevel() const { return dark_level_; }
  /* Fraction of pixels of the last merge that were white in the long image. */
  double lastWhiteFraction() const { return white_fraction_; }

private:
  void buildLut(int dark_level);

  std::vector<uint16_t> lut_; /* 256 x 256, index V_long * 256 + V_short, 8.8 fixed point */
  int lut_dark_ = -1;
  uint16_t keep_scale_ = 256; /* scale of non-white pixels, 8.8 fixed point */
  int dark_level_ = 0;
  double white_fraction_ = 0.0;
};

} // namespace hdr
} // namespace sf
