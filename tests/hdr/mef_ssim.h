/* MEF-SSIM (Ma, Zeng & Wang, "Perceptual Quality Assessment for Multi-Exposure Image Fusion",
 * IEEE TIP 24(11), 2015), written from the paper's definitions for the hdr benchmark and tests:
 * per 11x11 Gaussian window (sigma 1.5) the desired patch has the largest source contrast and
 * the structure of the sources weighted by contrast^4; it is compared with the fused patch by
 * the SSIM contrast-structure term; three scales, weights 0.0448/0.2856/0.3001 (normalised),
 * combined as a product of powers. Luma of BGR images. */
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace sfhdrtest {

double mefSsim(const std::vector<cv::Mat> &sources_bgr, const cv::Mat &fused_bgr);

/* Single scale quality map mean (for tests of the metric itself). */
double mefSsimSingleScale(const std::vector<cv::Mat> &sources_gray, const cv::Mat &fused_gray);

} // namespace sfhdrtest
