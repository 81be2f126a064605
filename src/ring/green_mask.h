// Step 1 of ringdetect: which pixels are marker green, and how green (for sub-pixel edges).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "ring/image_view.h"

namespace sf {
namespace ring {

// HSV-style thresholds, evaluated without an HSV conversion: a pixel is green when green is its
// largest channel, its hue lies in [hue_min, hue_max], its saturation (max-min)/max is at least
// sat_min and its value (max) is at least val_min. Hue 120 is pure green; green being the largest
// channel means hue in [60, 180], so the hue limits are clamped to that range.
// A specular highlight on the band loses saturation and, where green and blue clip, drifts
// towards cyan; pixels brighter than highlight_val with at least highlight_sat saturation, green
// largest and hue in [hue_min, 180] count as band too, so that a highlight does not cut the band
// in two. White tissue highlights are reddish (red is their largest channel) and stay out.
// Dark pixels (value below val_min) are judged on the mean of the 2x2 pixels at the sample (the
// sample and its right, lower and lower-right neighbours; clamped at the frame border): green
// when that mean's green exceeds both its red and its blue by dark_margin DN and its hue lies in
// [hue_min, hue_max]. An absolute value threshold cannot tell a dark band from dark tissue at 2 DN
// of sensor noise, a margin of several noise sigmas over the other channels can: a near-frontal
// band at 86-95 mm is G ~ 8-14 DN with R and B ~ 1-4 DN, grey tube and reddish tissue have no green
// excess. The noise sigma of the 2x2 mean's G - R is sigma * sqrt(2) / 2 (1.41 DN at 2 DN noise).
// The rule covers means below min(val_min, 64) DN (above, the value test is reliable anyway);
// dark_margin 0 turns it off.
struct GreenThresholds {
  double hue_min = 75.0;        // degrees
  double hue_max = 165.0;       // degrees
  double sat_min = 0.30;        // 0..1
  double val_min = 35.0;        // 0..255
  double highlight_val = 200.0; // 0..255 (255 disables the highlight rule)
  double highlight_sat = 0.10;  // 0..1
  double dark_margin = 0.0;     // DN of the 2x2 mean (0: off)
};

// Fixed-point form of the thresholds used by the per-pixel test.
struct GreenTest {
  explicit GreenTest(const GreenThresholds &t);
  int hue_lo, hue_hi; // hue - 120 in degrees, compared against 60 * (b - r) / (g - min)
  int sat_num;        // sat_min * 256
  int val_min;
  int hl_val, hl_sat_num;
  int dark_margin4; // dark_margin * 4 (sums of 4 pixels), 0 = off
  int dark_max4;    // sums of green below this are dark: 4 * min(val_min, 64)
  inline bool operator()(int r, int g, int b) const {
    if (g < r || g < b || g < val_min)
      return false;
    const int mn = r < b ? r : b;
    const int c = g - mn; // chroma
    if (c == 0)
      return false;
    const int h = 60 * (b - r); // (hue - 120 deg) * chroma
    if (c * 256 >= sat_num * g)
      return h >= hue_lo * c && h <= hue_hi * c;
    // Highlight on the band: bright, weakly saturated; clipping green and blue shifts its hue
    // towards cyan, so the upper hue limit is 180 deg there.
    return g >= hl_val && c * 256 >= hl_sat_num * g && h >= hue_lo * c && h <= 60 * c;
  }
  // The dark rule on the sums (rs, gs, bs) of a 2x2 block (each 0..1020).
  inline bool dark(int rs, int gs, int bs) const {
    if (gs >= dark_max4)
      return false;
    const int mx = rs > bs ? rs : bs, mn = rs < bs ? rs : bs;
    if (gs - mx < dark_margin4)
      return false;
    const int c = gs - mn, h = 60 * (bs - rs);
    return h >= hue_lo * c && h <= hue_hi * c;
  }
};

// The dark rule on n 2x2-block sums given as planes (SSE2, 16 at a time): out[i] = 255 where
// GreenTest::dark passes, out[i] unchanged elsewhere; bit-identical to the scalar rule.
void greenDarkRun(const GreenTest &t, const std::uint16_t *r, const std::uint16_t *g,
                  const std::uint16_t *b, int n, std::uint8_t *out);

// Mask of green pixels at 1/step resolution: mask(j, i) = 255 when frame pixel
// (roi.x + i*step, roi.y + j*step) is green (or, with dark_margin, its 2x2 block is). roi is
// clipped to the frame; mask is reallocated only when its size changes. simd: the sample gather of
// packed RGB layouts uses AVX2 gathers where the CPU has them (false: the portable loop; same
// mask).
void greenMask(const ImageView &img, const GreenThresholds &t, const cv::Rect &roi, int step,
               cv::Mat &mask, bool simd = true);

// The same mask as greenMask over the whole frame, computed coarse to fine: a pass at
// 1/(2*step) resolution marks the tile_px x tile_px tiles that hold any green sample; the
// 1/step mask is then computed only in those tiles and their 8 neighbours (the rest is 0).
// Identical to greenMask unless a green region lies more than one tile away from every
// coarse sample that is green (a band thinner than 2*step px running between the coarse
// samples for a whole tile); on the rendered scenes of the tests and benchmark it is identical.
// coarse and tiles are scratch, reused across frames.
void greenMaskTiled(const ImageView &img, const GreenThresholds &t, int step, int tile_px,
                    cv::Mat &mask, cv::Mat &coarse, std::vector<std::uint8_t> &tiles,
                    bool simd = true);

// The second half of greenMaskTiled: the mask at 1/step in the tiles marked in `tiles` (as
// greenMaskTiled leaves it, for the same step and tile_px) and, with neighbours, their 8
// neighbours; 0 elsewhere. The detector's dark rule runs in the ordinary mask's marked tiles.
void greenMaskInTiles(const ImageView &img, const GreenThresholds &t, int step, int tile_px,
                      const std::vector<std::uint8_t> &tiles, cv::Mat &mask, bool simd = true,
                      bool neighbours = true);

// "Greenness" 2G - R - B (float, full resolution) over roi: linear in the pixel colour, so an
// anti-aliased edge crosses the mid-level between band and background exactly at the edge. For
// YUV input it is computed from the chroma planes, bilinearly interpolated at each luma sample
// with the view's chroma siting (ImageView::chroma_h_cosited, _v_cosited); in co-sited packed
// 4:2:2 (UYVY, YUY2) an odd column's chroma is instead placed between its two chroma samples by
// the luma step across the pixel, where that step is at least 8 DN (an edge pixel's own mix of
// the two colours; green_mask.cpp); in 4:2:0 (I420, NV12) and centred 4:2:2 every pixel's
// bilinear chroma is moved along the chroma-luma slope of its nearest chroma sites to its own luma
// (regularised: flat regions keep the bilinear value; ImageView::chroma_from_luma).
void greenness(const ImageView &img, const cv::Rect &roi, cv::Mat &out);

// The sub-pixel edge search's image before the blur: greenness plus luma_weight x the darkness
// 255 - (R + G + B) / 3 (float, over roi; YUV through the same matrix as pixelRgb, unclamped).
// Why: the arm's sleeve is light grey and its ring bands are darker than it (0.78/0.76/0.72
// against 0.10/0.62/0.22 linear albedo in src/synth), so a band edge is a step in brightness as
// well as in colour. Greenness alone keeps the colour step and throws the brightness step away:
// with the same noise in each channel the weight-2 image's noise is 1.106x the greenness's, its
// step on the benchmark's colours in shade 2.1x as high (test_subpixel_edges,
// DarknessInTheEdgeImageCutsThePointScatter: the points' scatter 1.91x lower). Still linear
// in the pixel colour, so an anti-aliased edge still crosses the mid-level at the edge. 0: the
// greenness alone. The colour mask does not use it (white highlights have no greenness but
// are bright).
void edgeImage(const ImageView &img, const cv::Rect &roi, double luma_weight, cv::Mat &out);
// greenness and edgeImage over the same roi at once (one pass over RGB pixels).
void greennessAndEdgeImage(const ImageView &img, const cv::Rect &roi, double luma_weight,
                           cv::Mat &green, cv::Mat &edge);

// The sub-pixel edge search's image: edgeImage (greenness and luma_weight x darkness) blurred
// with the 5x5 sigma-0.8 Gaussian
// (BORDER_REPLICATE) over a box of raw pixels. It is computed over the box grown by 2 px (the
// blur's reach; clipped to the frame, where the frame's own border is replicated), so that no
// value inside the box depends on where the computed area ends; a box that lies inside the area
// computed last (the two edges of one band, a predicted edge) is then a view of it, with the
// same values. reset() at every new frame.
class BlurredGreenness {
public:
  void reset() { area_ = cv::Rect(); }
  // edgeImage's luma_weight; a change drops what was computed.
  void setLumaWeight(double w) {
    if (w != luma_weight_) {
      luma_weight_ = w;
      reset();
    }
  }
  // View of the blurred edge image over box (clipped to the frame), valid until the next call.
  // When it must be computed, it is computed over box | also (the box of a later call, e.g. the
  // band's other edge).
  const cv::Mat &over(const ImageView &img, const cv::Rect &box, const cv::Rect &also = cv::Rect());
  // With a luma weight > 0: the blurred greenness alone over the same box (empty at weight 0,
  // where the view is the greenness).
  const cv::Mat &greennessView() const { return view_g_; }
  bool reused() const { return reused_; } // the last call reused the previous area
private:
  cv::Rect area_;
  cv::Mat green_, green_g_, blur_, view_, blur_g_, view_g_;
  double luma_weight_ = 0.0;
  bool reused_ = false;
};

// Frame pixel (x, y) as 8-bit RGB (YUV converted with the view's matrix). For tests and debug.
void pixelRgb(const ImageView &img, int x, int y, int &r, int &g, int &b);

} // namespace ring
} // namespace sf
