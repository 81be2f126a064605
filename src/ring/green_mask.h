// Step 1 of ringdetect: which pixels are marker green, and how green (for sub-pixel edges).
#pragma once

#include <opencv2/core.hpp>

#include "ring/image_view.h"

namespace sf {
namespace ring {

// HSV-style thresholds, evaluated without an HSV conversion: a pixel is green when green is its
// largest channel, its hue lies in [hue_min, hue_max], its saturation (max-min)/max is at least
// sat_min and its value (max) is at least val_min. Hue 120 is pure green; green being the largest
// channel means hue in [60, 180], so the hue limits are clamped to that range.
// A specular highlight on the band keeps the band's hue but loses saturation; pixels brighter
// than highlight_val with at least highlight_sat saturation (and green hue, green largest) count
// as band too, so that a highlight does not cut the band in two. White tissue highlights are
// reddish (red is their largest channel) and stay out.
struct GreenThresholds {
  double hue_min = 75.0;        // degrees
  double hue_max = 165.0;       // degrees
  double sat_min = 0.30;        // 0..1
  double val_min = 35.0;        // 0..255
  double highlight_val = 200.0; // 0..255 (255 disables the highlight rule)
  double highlight_sat = 0.10;  // 0..1
};

// Fixed-point form of the thresholds used by the per-pixel test.
struct GreenTest {
  explicit GreenTest(const GreenThresholds &t);
  int hue_lo, hue_hi; // hue - 120 in degrees, compared against 60 * (b - r) / (g - min)
  int sat_num;        // sat_min * 256
  int val_min;
  int hl_val, hl_sat_num;
  inline bool operator()(int r, int g, int b) const {
    if (g < r || g < b || g < val_min)
      return false;
    const int mn = r < b ? r : b;
    const int c = g - mn; // chroma
    if (c == 0 || (c * 256 < sat_num * g && (g < hl_val || c * 256 < hl_sat_num * g)))
      return false;
    const int h = 60 * (b - r); // (hue - 120 deg) * chroma
    return h >= hue_lo * c && h <= hue_hi * c;
  }
};

// Mask of green pixels at 1/step resolution: mask(j, i) = 255 when frame pixel
// (roi.x + i*step, roi.y + j*step) is green. roi is clipped to the frame; mask is reallocated
// only when its size changes.
void greenMask(const ImageView &img, const GreenThresholds &t, const cv::Rect &roi, int step,
               cv::Mat &mask);

// "Greenness" 2G - R - B (float, full resolution) over roi: linear in the pixel colour, so an
// anti-aliased edge crosses the mid-level between band and background exactly at the edge. For
// YUV input it is computed from the chroma planes, bilinearly interpolated at each luma sample
// with the layout's chroma siting.
void greenness(const ImageView &img, const cv::Rect &roi, cv::Mat &out);

// Frame pixel (x, y) as 8-bit RGB (YUV converted with the view's matrix). For tests and debug.
void pixelRgb(const ImageView &img, int x, int y, int &r, int &g, int &b);

} // namespace ring
} // namespace sf
