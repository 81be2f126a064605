/* Protection of white objects. Every highlight remover here explains a bright achromatic pixel
 * as specular light, so a white instrument or a light arm sleeve would be turned grey. Highlights
 * on tissue are small; a white object is a large connected region of bright, low-saturation
 * pixels. This finds such regions on a sparse grid (every 8th row and column) and restores
 * their pixels after the removal.
 * A lit object is bright only on the side facing the light: its shaded side and the dark
 * threads of a braided sleeve are grey, not bright, and break the bright samples into
 * fragments. So regions are grown with hysteresis: bright achromatic samples seed them, and they
 * take in every connected achromatic sample of at least grow_level; a region counts when its
 * seeds (not its grown area) reach min_area. A tissue highlight's surround is saturated, so its
 * region stays the compact core. */
#pragma once

#include "specular/sparse_components.h"

#include <opencv2/core.hpp>

#include <vector>

namespace sf {
namespace specular {

class WhiteObjectGuard {
public:
  struct Params {
    double min_area = 0.002;      /* fraction of the image a region must cover to be an object */
    double max_saturation = 0.3;  /* (max - min) / max at most this: achromatic */
    int min_level = 96;           /* min(R,G,B) at least this (8-bit levels): bright */
    double relative_level = 2.5;  /* ... or this times the frame's mean min(R,G,B), if lower */
    int grow_level = 16;          /* grown samples: min(R,G,B) at least this (levels) */
    double grow_saturation = 0.3; /* grown samples: (max - min) / max at most this */
    int bridge = 2; /* regions closer than 2 * bridge grid steps (8 px each) are one */
  };
  void setParams(const Params &p) { params_ = p; }
  const Params &params() const { return params_; }

  /* Finds the white objects of @in (before removal) and keeps a copy of their pixels.
   * Returns the number of protected pixels. */
  int protect(const cv::Mat &in);
  /* Puts the protected pixels of @frame back and clears them in @removed (CV_8UC1). */
  void restore(cv::Mat &frame, cv::Mat *removed) const;
  /* Bounding box of all protected pixels (empty when none). */
  cv::Rect box() const { return box_; }
  /* Sets @m (CV_8UC1, frame size) to 0 on the protected pixels; returns how many of them were
   * non-zero. */
  int clear(cv::Mat &m) const;
  int protectedPixels() const { return n_; }
  int seedLevel() const { return seed_level_; } /* of the last protect() */

private:
  Params params_;
  SparseComponents components_;
  cv::Mat grid_, gmin_, bridged_, keep_, saved_;
  std::vector<int> seeds_;     /* seed samples per region */
  std::vector<cv::Rect> runs_; /* protected pixels: 8-row runs of grid cells */
  cv::Size size_;              /* of the frame given to protect() */
  cv::Rect box_;
  int n_ = 0;
  int seed_level_ = 0;
};

} // namespace specular
} // namespace sf
