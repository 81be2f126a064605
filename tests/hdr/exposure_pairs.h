/* Test inputs for hdr: a synthetic radiance map (tissue-like texture, a dark vignetted corner,
 * bright specular highlights with structure inside, and a banded "arm" that can move) rendered
 * to a long and a short exposure with clipping, gamma 1/2.2 and sensor noise. */
#pragma once

#include <opencv2/core.hpp>

namespace sfhdrtest {

struct PairSpec {
  cv::Size size{640, 360};
  double ratio = 6.0; /* exposure ratio long / short (radiance domain) */
  double noise = 1.5; /* Gaussian noise, 8-bit levels */
  int motion_px = 0;  /* arm displacement (x) in the short frame relative to the long */
  unsigned seed = 1;
};

struct Pair {
  cv::Mat radiance;            /* CV_32FC3, scene radiance at the short frame's time */
  cv::Mat long_img, short_img; /* CV_8UC3, BGR */
  cv::Mat arm_long, arm_short; /* CV_8U masks of the arm in each frame */
};

/* Renders one exposure: 255 * (e * R)^(1/2.2), clipped, plus noise. */
cv::Mat exposeRadiance(const cv::Mat &radiance, double exposure, double noise, cv::RNG &rng);

Pair makePair(const PairSpec &spec);

/* Fraction of pixels with any channel >= 254 (over) or all channels <= 2 (under). */
double overFraction(const cv::Mat &img);
double underFraction(const cv::Mat &img);

/* Converts a BGR/RGB image to another packed layout (channels 3 or 4, colour offset). */
cv::Mat toLayout(const cv::Mat &bgr, int channels, int color_offset, bool swap_rb);

} // namespace sfhdrtest
