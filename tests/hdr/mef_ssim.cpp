#include "mef_ssim.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

namespace sfhdrtest {

namespace {

cv::Mat luma(const cv::Mat &bgr) {
  cv::Mat g;
  cv::Mat f;
  bgr.convertTo(f, CV_32FC3);
  cv::transform(f, g, cv::Matx13f(0.114f, 0.587f, 0.299f));
  return g;
}

cv::Mat blurW(const cv::Mat &m) {
  cv::Mat o;
  cv::GaussianBlur(m, o, cv::Size(11, 11), 1.5, 1.5, cv::BORDER_REFLECT);
  return o;
}

cv::Mat down2(const cv::Mat &m) {
  cv::Mat o;
  cv::resize(m, o, cv::Size(std::max(1, m.cols / 2), std::max(1, m.rows / 2)), 0, 0,
             cv::INTER_AREA);
  return o;
}

} // namespace

double mefSsimSingleScale(const std::vector<cv::Mat> &src, const cv::Mat &y) {
  const double C2 = (0.03 * 255) * (0.03 * 255);
  const int K = static_cast<int>(src.size());
  std::vector<cv::Mat> mu(K), sd(K);
  const cv::Mat muy = blurW(y);
  const cv::Mat vy = blurW(y.mul(y)) - muy.mul(muy);
  for (int k = 0; k < K; ++k) {
    mu[k] = blurW(src[k]);
    cv::Mat v = blurW(src[k].mul(src[k])) - mu[k].mul(mu[k]);
    cv::max(v, 0.0, v);
    cv::sqrt(v, sd[k]);
  }
  std::vector<std::vector<cv::Mat>> cov(K, std::vector<cv::Mat>(K));
  std::vector<cv::Mat> covy(K);
  for (int j = 0; j < K; ++j) {
    covy[j] = blurW(src[j].mul(y)) - mu[j].mul(muy);
    for (int k = j; k < K; ++k)
      cov[j][k] = cov[k][j] = blurW(src[j].mul(src[k])) - mu[j].mul(mu[k]);
  }
  const int border = 5;
  double sum = 0;
  long n = 0;
  const float eps = 1e-3f;
  for (int r = border; r < y.rows - border; ++r)
    for (int c = border; c < y.cols - border; ++c) {
      float chat = 0;
      std::vector<float> w(K), s(K);
      for (int k = 0; k < K; ++k) {
        s[k] = sd[k].at<float>(r, c) + eps;
        chat = std::max(chat, sd[k].at<float>(r, c));
        w[k] = std::pow(s[k], 4.f);
      }
      double norm2 = 0, cs = 0;
      for (int j = 0; j < K; ++j) {
        cs += w[j] * covy[j].at<float>(r, c) / s[j];
        for (int k = 0; k < K; ++k)
          norm2 += w[j] * w[k] * cov[j][k].at<float>(r, c) / (s[j] * s[k]);
      }
      const double sxy = norm2 > 1e-12 ? chat * cs / std::sqrt(norm2) : 0.0;
      const double vyy = std::max(0.f, vy.at<float>(r, c));
      sum += (2 * sxy + C2) / (double(chat) * chat + vyy + C2);
      ++n;
    }
  if (n == 0)
    return 1.0;
  return sum / n;
}

double mefSsim(const std::vector<cv::Mat> &sources_bgr, const cv::Mat &fused_bgr) {
  static const double beta[3] = {0.0448, 0.2856, 0.3001};
  const double bsum = beta[0] + beta[1] + beta[2];
  std::vector<cv::Mat> src;
  for (const auto &s : sources_bgr)
    src.push_back(luma(s));
  cv::Mat y = luma(fused_bgr);
  double q = 1.0;
  for (int l = 0; l < 3; ++l) {
    const double ql = mefSsimSingleScale(src, y);
    q *= std::pow(std::max(ql, 1e-6), beta[l] / bsum);
    if (l < 2) {
      for (auto &s : src)
        s = down2(s);
      y = down2(y);
    }
  }
  return q;
}

} // namespace sfhdrtest
