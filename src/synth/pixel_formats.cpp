#include "synth/pixel_formats.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace sf::synth {

void convertBgr(const cv::Mat &bgr, cv::Mat &dst, PixelFormat format, double kr, double kb,
                bool full_range) {
  CV_Assert(bgr.type() == CV_8UC3 && dst.rows == bgr.rows && dst.cols == bgr.cols);
  switch (format) {
  case PixelFormat::BGR:
    bgr.copyTo(dst);
    return;
  case PixelFormat::RGB:
    cv::cvtColor(bgr, dst, cv::COLOR_BGR2RGB);
    return;
  case PixelFormat::BGRx:
    cv::cvtColor(bgr, dst, cv::COLOR_BGR2BGRA);
    return;
  case PixelFormat::RGBx:
    cv::cvtColor(bgr, dst, cv::COLOR_BGR2RGBA);
    return;
  case PixelFormat::UYVY:
    break;
  }
  CV_Assert(dst.type() == CV_8UC2);
  // Fixed-point (Q14) Y'CbCr; OpenCV 4.6 has no BGR -> UYVY conversion.
  const double kg = 1.0 - kr - kb;
  const double ys = full_range ? 1.0 : 219.0 / 255.0, cs = full_range ? 1.0 : 224.0 / 255.0;
  const int yo = full_range ? 0 : 16;
  const int YR = (int)std::lround(kr * ys * 16384), YG = (int)std::lround(kg * ys * 16384),
            YB = (int)std::lround(kb * ys * 16384);
  // Cb = (B - Y) / (2 (1 - kb)), Cr = (R - Y) / (2 (1 - kr)), on the pair's mean colour.
  const double cb = cs / (2 * (1 - kb)), cr = cs / (2 * (1 - kr));
  const int UR = (int)std::lround(-kr * cb * 16384), UG = (int)std::lround(-kg * cb * 16384),
            UB = (int)std::lround((1 - kb) * cb * 16384);
  const int VR = (int)std::lround((1 - kr) * cr * 16384), VG = (int)std::lround(-kg * cr * 16384),
            VB = (int)std::lround(-kb * cr * 16384);
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t *s = bgr.ptr<uint8_t>(y);
    uint8_t *d = dst.ptr<uint8_t>(y);
    for (int x = 0; x < bgr.cols; x += 2) {
      const int x1 = std::min(x + 1, bgr.cols - 1);
      const int b0 = s[3 * x], g0 = s[3 * x + 1], r0 = s[3 * x + 2];
      const int b1 = s[3 * x1], g1 = s[3 * x1 + 1], r1 = s[3 * x1 + 2];
      const int Y0 = yo + ((YR * r0 + YG * g0 + YB * b0 + 8192) >> 14);
      const int Y1 = yo + ((YR * r1 + YG * g1 + YB * b1 + 8192) >> 14);
      const int rs = r0 + r1, gs = g0 + g1, bs = b0 + b1; // pair sums (x2)
      const int U = 128 + ((UR * rs + UG * gs + UB * bs + 16384) >> 15);
      const int V = 128 + ((VR * rs + VG * gs + VB * bs + 16384) >> 15);
      uint8_t *o = d + 2 * x;
      o[0] = (uint8_t)std::clamp(U, 0, 255);
      o[1] = (uint8_t)std::clamp(Y0, 0, 255);
      if (x + 1 < bgr.cols || dst.step[0] >= (size_t)(2 * x + 4)) { // odd width: padding
        o[2] = (uint8_t)std::clamp(V, 0, 255);
        o[3] = (uint8_t)std::clamp(Y1, 0, 255);
      }
    }
  }
}

} // namespace sf::synth
