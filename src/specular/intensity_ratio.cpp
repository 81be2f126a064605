#include "specular/intensity_ratio.h"

#include "specular/pixel_access.h"
#include "specular/row_kernels.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace sf {
namespace specular {

namespace {
constexpr int kRatioBins = 1024; /* histogram of t = range / Imax in (0, 1] */
constexpr int kTable = 256 * 256;
} // namespace

void IntensityRatio::setParams(const Params &p) {
  params_ = p;
  params_.clusters = std::clamp(params_.clusters, 1, kMaxClusters);
  if ((int)centres_.size() != params_.clusters)
    reset();
}

void IntensityRatio::reset() {
  have_stats_ = false;
  centres_.clear();
  q_.clear();
}

cv::Vec2f IntensityRatio::feature(int range, int dmid) const {
  /* F = I - Imin + mu: sum = range + dmid + 3 mu, min = mu, max = range + mu. */
  const double sum = range + dmid + 3 * mu_;
  if (sum <= 0)
    return {1.0f / 3, 1.0f / 3};
  return {(float)(mu_ / sum), (float)((range + mu_) / sum)};
}

void IntensityRatio::gatherFeatureHistogram(const cv::Mat &img) {
  const int step = img.channels();
  feat_hist_.assign(kTable, 0);
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t *p = img.ptr<uint8_t>(y);
    for (int x = 0; x < img.cols; ++x, p += step) {
      const int m = std::min({p[0], p[1], p[2]}), M = std::max({p[0], p[1], p[2]});
      if (m > mu_)
        feat_hist_[(M - m) * 256 + (p[0] + p[1] + p[2] - 2 * m - M)]++;
    }
  }
}

void IntensityRatio::cluster(int iterations, bool init) {
  const int k = params_.clusters;
  /* The weighted points: non-empty (range, dmid) bins. */
  std::vector<cv::Vec2f> pts;
  std::vector<double> w;
  for (int r = 0; r < 256; ++r)
    for (int d = 0; d <= r; ++d)
      if (uint32_t c = feat_hist_[r * 256 + d]) {
        pts.push_back(feature(r, d));
        w.push_back(c);
      }
  if (pts.empty()) {
    if (init || (int)centres_.size() != k)
      centres_.assign(k, cv::Vec2f(1.0f / 3, 1.0f / 3));
    return;
  }
  auto dist2 = [](const cv::Vec2f &a, const cv::Vec2f &b) {
    const float dx = a[0] - b[0], dy = a[1] - b[1];
    return dx * dx + dy * dy;
  };
  if (init || (int)centres_.size() != k) {
    /* k-means++ seeding with a fixed seed: deterministic results for a given image. */
    cv::RNG rng(0x5eed);
    centres_.clear();
    double total = 0;
    for (double v : w)
      total += v;
    double pick = rng.uniform(0.0, total);
    size_t first = 0;
    for (double acc = 0; first < pts.size(); ++first)
      if ((acc += w[first]) >= pick)
        break;
    centres_.push_back(pts[std::min(first, pts.size() - 1)]);
    std::vector<double> d2(pts.size());
    while ((int)centres_.size() < k) {
      double sum = 0;
      for (size_t i = 0; i < pts.size(); ++i) {
        double best = 1e30;
        for (const auto &c : centres_)
          best = std::min(best, (double)dist2(pts[i], c));
        d2[i] = best * w[i];
        sum += d2[i];
      }
      if (sum <= 0) {
        centres_.push_back(centres_.back());
        continue;
      }
      pick = rng.uniform(0.0, sum);
      size_t i = 0;
      for (double acc = 0; i < pts.size(); ++i)
        if ((acc += d2[i]) >= pick)
          break;
      centres_.push_back(pts[std::min(i, pts.size() - 1)]);
    }
  }
  std::vector<cv::Vec2d> acc(k);
  std::vector<double> n(k);
  for (int it = 0; it < iterations; ++it) {
    std::fill(acc.begin(), acc.end(), cv::Vec2d(0, 0));
    std::fill(n.begin(), n.end(), 0.0);
    for (size_t i = 0; i < pts.size(); ++i) {
      int best = 0;
      float bd = dist2(pts[i], centres_[0]);
      for (int j = 1; j < k; ++j) {
        const float d = dist2(pts[i], centres_[j]);
        if (d < bd) {
          bd = d;
          best = j;
        }
      }
      acc[best] += cv::Vec2d(pts[i][0], pts[i][1]) * w[i];
      n[best] += w[i];
    }
    bool moved = false;
    for (int j = 0; j < k; ++j)
      if (n[j] > 0) {
        const cv::Vec2f c(acc[j][0] / n[j], acc[j][1] / n[j]);
        moved |= dist2(c, centres_[j]) > 1e-12f;
        centres_[j] = c;
      }
    if (!moved)
      break;
  }
}

void IntensityRatio::ratiosFromHistograms() {
  const int k = params_.clusters;
  auto quantile = [this](const uint32_t *h) {
    uint64_t total = 0;
    for (int b = 0; b < kRatioBins; ++b)
      total += h[b];
    if (total < 10)
      return -1.0;
    uint64_t acc = 0;
    /* Q = Imax / range decreases with t: the p-quantile of Q is the (1-p)-quantile of t. */
    const double target_t = (1.0 - params_.ratio_percentile) * total;
    for (int b = 0; b < kRatioBins; ++b) {
      acc += h[b];
      if (acc >= target_t)
        return kRatioBins / (b + 0.5);
    }
    return -1.0;
  };
  const double global = quantile(&ratio_hist_[k * kRatioBins]);
  q_.assign(k, 1e9);
  for (int j = 0; j < k; ++j) {
    const double q = quantile(&ratio_hist_[j * kRatioBins]);
    q_[j] = q > 0 ? q : (global > 0 ? global : 1e9);
  }
}

void IntensityRatio::buildTable() {
  const int k = params_.clusters;
  table_.assign(kTable, 0);
  label_table_.assign(kTable, 0);
  if (q_.size() != (size_t)k)
    q_.assign(k, 1e9);
  for (int r = 0; r < 256; ++r)
    for (int d = 0; d <= r; ++d) {
      const cv::Vec2f f = feature(r, d);
      int best = 0;
      float bd = 1e30f;
      for (int j = 0; j < k; ++j) {
        const float dx = f[0] - centres_[j][0], dy = f[1] - centres_[j][1];
        if (dx * dx + dy * dy < bd) {
          bd = dx * dx + dy * dy;
          best = j;
        }
      }
      label_table_[r * 256 + d] = (uint8_t)best;
      const double v = std::min(q_[best] * r, 255.99);
      table_[r * 256 + d] = (uint16_t)std::lround(v * 256);
    }
}

void IntensityRatio::analyse(const cv::Mat &img) {
  const int step = colourPixelStep(img);
  double sum = 0;
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t *p = img.ptr<uint8_t>(y);
    int64_t rs = 0;
    for (int x = 0; x < img.cols; ++x, p += step)
      rs += std::min({p[0], p[1], p[2]});
    sum += rs;
  }
  mu_ = img.total() ? sum / img.total() : 0;
  gatherFeatureHistogram(img);
  cluster(50, true);
  q_.assign(params_.clusters, 1e9);
  buildTable();
  const int k = params_.clusters;
  ratio_hist_.assign((k + 1) * kRatioBins, 0);
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t *p = img.ptr<uint8_t>(y);
    for (int x = 0; x < img.cols; ++x, p += step) {
      const int m = std::min({p[0], p[1], p[2]}), M = std::max({p[0], p[1], p[2]});
      const int r = M - m;
      if (m > mu_ && r > mu_) {
        const int b = std::min(kRatioBins - 1, (int)(r * ((float)kRatioBins / M)));
        ratio_hist_[label_table_[r * 256 + (p[0] + p[1] + p[2] - 2 * m - M)] * kRatioBins + b]++;
        ratio_hist_[k * kRatioBins + b]++;
      }
    }
  }
  ratiosFromHistograms();
  buildTable();
  have_stats_ = true;
}

void IntensityRatio::apply(const cv::Mat &in, cv::Mat &out, cv::Mat *removed) {
  const RowKernels &K = rowKernels();
  colourPixelStep(in);
  checkOutput(in, out);
  if (!have_stats_)
    analyse(in);
  const int k = params_.clusters;
  const int w = in.cols;
  feat_hist_.assign(kTable, 0);
  ratio_hist_.assign((k + 1) * kRatioBins, 0);
  spec_.create(in.size(), CV_8UC1);
  idx_.resize(w);
  tabv_.resize(w);
  mx_.resize(w);
  mn_.resize(w);
  const int mu_floor = (int)std::floor(mu_); /* m > mu  <=>  m > floor(mu) for integer m */
  const int cap256 = (int)std::lround(mu_ * 256);
  uint32_t *fh = feat_hist_.data();
  uint32_t *rh = ratio_hist_.data();
  uint32_t *rh_all = rh + k * kRatioBins;
  const uint16_t *tab = table_.data();
  const uint8_t *lab = label_table_.data();
  float rcp[256];
  for (int i = 0; i < 256; ++i)
    rcp[i] = i ? (float)kRatioBins / i : 0;
  double sum = 0;
  /* One pass: the specular estimate with the current statistics; on every second row and
   * column also the histograms for the next frame's statistics. */
  for (int y = 0; y < in.rows; ++y) {
    const uint8_t *p = in.ptr<uint8_t>(y);
    if (in.channels() == 4)
      K.feature[1](p, w, idx_.data(), mx_.data(), mn_.data());
    else
      K.feature[0](p, w, idx_.data(), mx_.data(), mn_.data());
    for (int x = 0; x < w; ++x)
      tabv_[x] = tab[idx_[x]];
    K.spec(tabv_.data(), mx_.data(), mn_.data(), w, cap256, spec_.ptr<uint8_t>(y));
    if (y & 1)
      continue;
    int64_t rs = 0;
    for (int x = 0; x < w; x += 2) {
      const int m = mn_[x];
      rs += m;
      if (m <= mu_floor)
        continue;
      const int idx = idx_[x];
      fh[idx]++;
      const int r = idx >> 8;
      if (r > mu_floor) {
        const int b = std::min(kRatioBins - 1, (int)(r * rcp[mx_[x]]));
        rh[lab[idx] * kRatioBins + b]++;
        rh_all[b]++;
      }
    }
    sum += rs;
  }
  const double n_sampled = (double)((in.rows + 1) / 2) * ((w + 1) / 2);
  if (params_.smooth_sigma > 0)
    cv::GaussianBlur(spec_, spec_smooth_, cv::Size(), params_.smooth_sigma, params_.smooth_sigma,
                     cv::BORDER_REPLICATE);
  const cv::Mat &spec = params_.smooth_sigma > 0 ? spec_smooth_ : spec_;
  if (out.type() == CV_32FC3) {
    for (int y = 0; y < in.rows; ++y) {
      const uint8_t *p = in.ptr<uint8_t>(y);
      const uint8_t *s = spec.ptr<uint8_t>(y);
      float *o = out.ptr<float>(y);
      for (int x = 0; x < w; ++x, p += in.channels(), o += 3)
        writeMinus(p, (float)s[x], o);
    }
  } else {
    for (int y = 0; y < in.rows; ++y) {
      if (in.channels() == 4)
        K.subtract[1](in.ptr<uint8_t>(y), spec.ptr<uint8_t>(y), out.ptr<uint8_t>(y), w);
      else
        K.subtract[0](in.ptr<uint8_t>(y), spec.ptr<uint8_t>(y), out.ptr<uint8_t>(y), w);
    }
  }
  if (removed)
    spec.copyTo(*removed);

  /* Next frame's statistics (warm-started clustering, ratios by this frame's groups). */
  mu_ = n_sampled > 0 ? sum / n_sampled : 0;
  cluster(params_.iterations_per_frame, false);
  ratiosFromHistograms();
  buildTable();
}

} // namespace specular
} // namespace sf
