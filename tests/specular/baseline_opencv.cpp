#include "baseline_opencv.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <vector>

namespace sf_test {

cv::Mat baselineShenCai(const cv::Mat &img, double nu) {
  cv::Mat f;
  img.convertTo(f, CV_32FC3, 1.0 / 255);
  std::vector<cv::Mat> ch;
  cv::split(f, ch);
  cv::Mat imin = cv::min(cv::min(ch[0], ch[1]), ch[2]);
  cv::Scalar mean, sd;
  cv::meanStdDev(imin, mean, sd);
  const double n = (double)imin.total();
  const double tv = mean[0] + nu * sd[0] * std::sqrt(n / (n - 1));
  cv::Mat beta = cv::max(imin - tv, 0.0);
  double bmax;
  cv::minMaxLoc(beta, nullptr, &bmax);
  double k = 1;
  if (bmax > 0) {
    cv::Mat h = beta > 0.1 * bmax, labels, stats, cent;
    const int nl = cv::connectedComponentsWithStats(h, labels, stats, cent, 8);
    int best = 0;
    for (int i = 1; i < nl; ++i)
      if (best == 0 || stats.at<int>(i, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA))
        best = i;
    if (best > 0) {
      cv::Mat d = labels == best, dil;
      cv::dilate(d, dil, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
      cv::Mat s = dil & ~d;
      const cv::Scalar md = cv::mean(f, d), ms = cv::mean(f, s);
      const double db = cv::mean(beta, d)[0] - cv::mean(beta, s)[0];
      if (db > 1e-9) {
        k = 1e30;
        for (int c = 0; c < 3; ++c)
          k = std::min(k, (md[c] - ms[c]) / db);
      }
    }
  }
  k = std::clamp(k, 0.5, 1.2);
  cv::Mat b3;
  cv::merge(std::vector<cv::Mat>{beta, beta, beta}, b3);
  return f - k * b3;
}

cv::Mat baselineMiyazaki(const cv::Mat &img, int radius, double min_sat) {
  cv::Mat f, m;
  img.convertTo(f, CV_32FC3, 1.0 / 255);
  const float s3 = std::sqrt(3.0f) / 2;
  cv::Matx33f M(1, -0.5f, -0.5f, 0, s3, -s3, 1.0f / 3, 1.0f / 3, 1.0f / 3);
  cv::transform(f, m, M);
  std::vector<cv::Mat> mc;
  cv::split(m, mc);
  cv::Mat s, q, qd;
  cv::magnitude(mc[0], mc[1], s);
  cv::divide(mc[2], s, q);
  q.setTo(1e9, s < min_sat);
  cv::erode(q, qd, cv::getStructuringElement(cv::MORPH_RECT, {2 * radius + 1, 2 * radius + 1}),
            {-1, -1}, 1, cv::BORDER_REPLICATE);
  cv::Mat m3d = cv::min(mc[2], qd.mul(s));
  mc[2].copyTo(m3d, qd > 1e8);
  mc[2] = m3d;
  cv::merge(mc, m);
  cv::Mat out;
  cv::transform(m, out, M.inv());
  return out;
}

cv::Mat baselineIntensityRatio(const cv::Mat &img, int clusters, double sigma) {
  cv::Mat f;
  img.convertTo(f, CV_32FC3, 1.0 / 255);
  std::vector<cv::Mat> ch;
  cv::split(f, ch);
  cv::Mat imin = cv::min(cv::min(ch[0], ch[1]), ch[2]);
  cv::Mat imax = cv::max(cv::max(ch[0], ch[1]), ch[2]);
  cv::Mat iran = imax - imin;
  const double mu = cv::mean(imin)[0];
  cv::Mat mask = imin > mu;
  cv::Mat sumf = ch[0] + ch[1] + ch[2] - 3 * imin + 3 * mu;
  cv::Mat cmin, cmax;
  cv::divide(mu, sumf, cmin);
  cv::divide(iran + mu, sumf, cmax);
  std::vector<cv::Point> idx;
  cv::findNonZero(mask, idx);
  cv::Mat s = cv::Mat::zeros(img.size(), CV_32F);
  if (!idx.empty()) {
    cv::Mat feat((int)idx.size(), 2, CV_32F), labels;
    for (size_t i = 0; i < idx.size(); ++i) {
      feat.at<float>((int)i, 0) = cmin.at<float>(idx[i]);
      feat.at<float>((int)i, 1) = cmax.at<float>(idx[i]);
    }
    cv::Mat centres;
    cv::theRNG().state = 0x5eed;
    const int k = std::min<int>(clusters, (int)idx.size());
    cv::kmeans(feat, k, labels,
               cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-6), 1,
               cv::KMEANS_PP_CENTERS, centres);
    std::vector<std::vector<float>> q(k);
    std::vector<float> all;
    for (size_t i = 0; i < idx.size(); ++i) {
      const float r = iran.at<float>(idx[i]);
      if (r > mu) {
        const float v = imax.at<float>(idx[i]) / r;
        q[labels.at<int>((int)i)].push_back(v);
        all.push_back(v);
      }
    }
    auto median = [](std::vector<float> &v) {
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      return v[v.size() / 2];
    };
    const float qg = all.size() >= 10 ? median(all) : 1e9f;
    std::vector<float> qk(k);
    for (int j = 0; j < k; ++j)
      qk[j] = q[j].size() >= 10 ? median(q[j]) : qg;
    for (size_t i = 0; i < idx.size(); ++i) {
      const cv::Point p = idx[i];
      const float v = imax.at<float>(p) - qk[labels.at<int>((int)i)] * iran.at<float>(p);
      s.at<float>(p) = std::clamp(v, 0.0f, std::max(0.0f, imin.at<float>(p) - (float)mu));
    }
  }
  if (sigma > 0)
    cv::GaussianBlur(s, s, cv::Size(), sigma, sigma, cv::BORDER_REPLICATE);
  cv::Mat s3;
  cv::merge(std::vector<cv::Mat>{s, s, s}, s3);
  return f - s3;
}

} // namespace sf_test
