/* Fast two-exposure fusion in the spirit of Mertens, Kautz & Van Reeth (2007):
 * well-exposedness, saturation and contrast weights and a Laplacian-pyramid blend, but all of
 * it on block-mean thumbnails (1/8 of the size in each direction by default). The full-size
 * output is then one pass:
 *
 *   out = S + w (L - S) + d,
 *
 * with w the long image's weight and d the low-frequency correction the thumbnail pyramid
 * blend makes over a plain blend (d = F_thumb - (W L_thumb + (1 - W) S_thumb)), both
 * bilinearly upsampled, and w additionally faded out where the long pixel is clipped.
 * Where the pair analysis marks motion, the weight falls back to the long exposure alone
 * (clipped pixels included) and d is faded out, so a moving object is taken from a single
 * frame and leaves no double edges. */
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "hdr/fusion_kernels.h"
#include "hdr/pair_analysis.h"

namespace sf {
namespace hdr {

struct FusionParams {
  /* Mertens exponents of contrast, saturation and well-exposedness. */
  float contrast_weight = 1.f;
  float saturation_weight = 1.f;
  float exposedness_weight = 1.f;
  /* Width of the well-exposedness Gaussian around mid-grey (0..1 scale). */
  float exposedness_sigma = 0.2f;
  /* Long pixels fade out of the blend between these levels (max of R, G, B). */
  int clip_fade_start = 230;
  int clip_fade_end = 252;
  /* Full-size detail weight = 0.5 + sharpness (W - 0.5), clamped: 1 uses the pyramid weight
   * as is, larger values take fine detail more decisively from one exposure. */
  float detail_sharpness = 2.f;
};

class ExposureFusion {
public:
  /* `analysis` must come from PairAnalyzer::analyze on the same pair (with motion if
   * `deghost`). `out` must be allocated with the inputs' size and type and not alias them.
   * Padding bytes are copied from the long image. */
  void merge(const cv::Mat &long_img, const cv::Mat &short_img, int color_offset,
             const PairAnalysis &analysis, const FusionParams &params, bool deghost, cv::Mat &out);

  /* The thumbnail-resolution long weight of the last merge (CV_32F, 0..1), for tests. */
  const cv::Mat &lastWeight() const { return weight_; }

  /* Row kernels to use (null: fusionKernels(), the build chosen for this CPU). */
  void useKernels(const FusionKernels *k) { kernels_ = k; }

private:
  void lowResolution(const PairAnalysis &a, const FusionParams &p, bool deghost);

  cv::Mat weight_, wl_, ws_, gray_, lap_, expo_, plane_; /* thumbnail size */
  cv::Mat
      wd_; /* CV_32F, per thumbnail row 8 planes of lw: W, d0..2, long - short thumbnail, motion */
  cv::Mat msoft_, hard_;                   /* soft and hard motion weight, thumbnail size */
  std::vector<cv::Mat> gw_, pl_, ps_;      /* pyramids */
  std::vector<cv::Mat> up_, band_, fused_; /* per pyramid level: upsampled, blended, collapsed */
  cv::Mat fixed_;                          /* CV_16S thumbnail rows in fixed point */
  std::vector<int> xi_, xa_;
  std::vector<int16_t> hrow_[2], row_;
  int hrow_y_[2] = {-1, -1};
  std::vector<uint8_t> row_has_motion_, row_is_bright_;
  std::vector<int16_t> zeros_, planar_;
  const FusionKernels *kernels_ = nullptr;
};

} // namespace hdr
} // namespace sf
