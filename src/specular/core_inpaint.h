/* Fill of clipped highlight cores. Where all three channels reach the sensor's white level the
 * pixel carries no colour and every separation method leaves it grey; this replaces such cores
 * (grown by a margin) with the diffuse colour around them, interpolated from 8x8-pixel tile
 * means of the pixels that carried no strong highlight (tiles without any are filled from their
 * neighbours), so the cost follows the area around the cores, not the whole image. */
#pragma once

#include <opencv2/core.hpp>

#include <vector>

namespace sf {
namespace specular {

class CoreInpaint {
public:
  struct Params {
    int clip_level = 250; /* min(R,G,B) at or above this is a clipped core (8-bit levels) */
    int margin = 2;       /* cores are grown by this many pixels before filling */
  };
  void setParams(const Params &p) { params_ = p; }
  const Params &params() const { return params_; }

  /* Finds the cores of @in (before highlight removal). Returns the number of core pixels. */
  int findCores(const cv::Mat &in);
  /* Fills the cores found by findCores() in @img (8-bit, after highlight removal; holes()
   * then marks the filled pixels). The colour comes from pixels outside the grown cores from
   * which less than @clean_below levels were removed according to @removed (CV_8UC1, may be
   * null): pixels that still carried a strong highlight are not trusted as diffuse colour. */
  void fill(cv::Mat &img, const cv::Mat *removed = nullptr, int clean_below = 256);

  const cv::Mat &holes() const { return holes_; }
  cv::Rect roi() const { return roi_; }

private:
  Params params_;
  cv::Mat cores_, holes_, grown_;
  cv::Rect roi_;
  int n_cores_ = 0;
  std::vector<cv::Vec4f> tiles_, next_;
};

} // namespace specular
} // namespace sf
