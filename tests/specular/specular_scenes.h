/* Synthetic test scenes for the despecular tests and benchmark: diffuse, tissue-like colour
 * regions with shading and noise (the truth), plus white highlight lobes (the input). */
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>

namespace sf_test {

/* Diffuse truth: a few materials (red tissue, pink, yellow fat, a green-ish marker) with smooth
 * shading; @noise is the std of additive Gaussian noise in levels. BGR order. */
inline cv::Mat diffuseScene(int w, int h, double noise, uint64_t seed = 1) {
  cv::Mat img(h, w, CV_8UC3);
  const cv::Vec3f mats[] = {{40, 55, 170}, {90, 100, 200}, {60, 150, 190}, {70, 140, 60}};
  cv::RNG rng(seed);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double u = (double)x / w, v = (double)y / h;
      int m = (u + 0.3 * std::sin(6 * v) < 0.45) ? 0 : (v < 0.5 ? 1 : 2);
      if (std::hypot(u - 0.75, v - 0.3) < 0.08)
        m = 3;
      const double shade = 0.65 + 0.35 * std::cos(3 * (u - 0.5)) * std::cos(2.5 * (v - 0.5));
      cv::Vec3b &p = img.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c)
        p[c] = cv::saturate_cast<uint8_t>(mats[m][c] * shade + rng.gaussian(noise));
    }
  return img;
}

/* Adds white specular lobes (peak @peak levels, Gaussian radius in px) at fixed places;
 * @spec receives the added amount per pixel (CV_32F, levels, before clipping at 255). */
inline cv::Mat addHighlights(const cv::Mat &diffuse, double peak, cv::Mat *spec = nullptr) {
  const int w = diffuse.cols, h = diffuse.rows;
  cv::Mat s(h, w, CV_32F, cv::Scalar(0));
  const double lobes[][3] = {{0.2, 0.3, 0.05},
                             {0.55, 0.6, 0.04},
                             {0.8, 0.75, 0.03},
                             {0.35, 0.8, 0.025},
                             {0.7, 0.25, 0.02}};
  for (const auto &l : lobes) {
    const double cx = l[0] * w, cy = l[1] * h, r = l[2] * std::min(w, h) + 1;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const double d2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (r * r);
        if (d2 < 9)
          s.at<float>(y, x) += (float)(peak * std::exp(-d2));
      }
  }
  cv::Mat out(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        out.at<cv::Vec3b>(y, x)[c] =
            cv::saturate_cast<uint8_t>(diffuse.at<cv::Vec3b>(y, x)[c] + s.at<float>(y, x));
  if (spec)
    *spec = s;
  return out;
}

/* PSNR with peak 1 over all pixels and channels (MATLAB psnr on [0,1] doubles). */
inline double psnr01(const cv::Mat &a, const cv::Mat &ref) {
  cv::Mat fa, fr;
  a.convertTo(fa, CV_64F, a.depth() == CV_8U ? 1.0 / 255 : 1.0);
  ref.convertTo(fr, CV_64F, ref.depth() == CV_8U ? 1.0 / 255 : 1.0);
  cv::Mat d = fa - fr;
  const cv::Scalar s = cv::sum(d.mul(d));
  const double mse_all = (s[0] + s[1] + s[2] + s[3]) / ((double)d.total() * d.channels());
  return mse_all > 0 ? 10 * std::log10(1.0 / mse_all) : 99.0;
}

} // namespace sf_test
