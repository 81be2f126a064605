// Conversion of the renderer's BGR frames to the output formats of armsynthsrc.
#pragma once

#include <opencv2/core.hpp>

namespace sf::synth {

enum class PixelFormat { BGR, RGB, BGRx, RGBx, UYVY };

// Converts a CV_8UC3 BGR image into dst (a view of the output frame with its stride): 3 bytes
// per pixel for BGR/RGB, 4 for BGRx/RGBx (x = 255), 2 for UYVY (4:2:2, chroma of each pixel pair
// averaged). kr/kb are the luma coefficients of the colour matrix (BT.709: 0.2126, 0.0722;
// BT.601: 0.299, 0.114); full_range selects 0..255 instead of 16..235/240.
void convertBgr(const cv::Mat &bgr, cv::Mat &dst, PixelFormat format, double kr = 0.2126,
                double kb = 0.0722, bool full_range = false);

} // namespace sf::synth
