/* Straightforward whole-image OpenCV implementations of the three methods (float images, one
 * OpenCV call per step, no fusion, statistics from the same frame): the speed baseline of the
 * benchmark, and a cross-check of the fast kernels' accuracy. Input BGR/RGB 8UC3; output
 * CV_32FC3 in [0,1], unclipped. */
#pragma once

#include <opencv2/core.hpp>

namespace sf_test {

cv::Mat baselineShenCai(const cv::Mat &img, double nu = 0.5);
cv::Mat baselineMiyazaki(const cv::Mat &img, int radius = 3, double min_sat = 5.0 / 255);
cv::Mat baselineIntensityRatio(const cv::Mat &img, int clusters = 6, double sigma = 1.2);

} // namespace sf_test
