#include "specular/intensity_ratio.h"

#include "specular/pixel_access.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace sf {
namespace specular {

namespace {
constexpr int kRatioBins = 1024; /* histogram of t = range / Imax in (0, 1] */
constexpr int kTable = 256 * 256;
}  // namespace

void IntensityRatio::setParams (const Params &p)
{
  params_ = p;
  params_.clusters = std::clamp (params_.clusters, 1, kMaxClusters);
  if ((int) centres_.size () != params_.clusters)
    reset ();
}

void IntensityRatio::reset ()
{
  have_stats_ = false;
  centres_.clear ();
  q_.clear ();
}

cv::Vec2f IntensityRatio::feature (int range, int dmid) const
{
  /* F = I - Imin + mu: sum = range + dmid + 3 mu, min = mu, max = range + mu. */
  const double sum = range + dmid + 3 * mu_;
  if (sum <= 0)
    return {1.0f / 3, 1.0f / 3};
  return {(float) (mu_ / sum), (float) ((range + mu_) / sum)};
}

void IntensityRatio::gatherFeatureHistogram (const cv::Mat &img)
{
  const int step = img.channels ();
  feat_hist_.assign (kTable, 0);
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t *p = img.ptr<uint8_t> (y);
    for (int x = 0; x < img.cols; ++x, p += step) {
      const int m = std::min ({p[0], p[1], p[2]}), M = std::max ({p[0], p[1], p[2]});
      if (m > mu_)
        feat_hist_[(M - m) * 256 + (p[0] + p[1] + p[2] - 2 * m - M)]++;
    }
  }
}

void IntensityRatio::cluster (int iterations, bool init)
{
  const int k = params_.clusters;
  /* The weighted points: non-empty (range, dmid) bins. */
  std::vector<cv::Vec2f> pts;
  std::vector<double> w;
  for (int r = 0; r < 256; ++r)
    for (int d = 0; d <= r; ++d)
      if (uint32_t c = feat_hist_[r * 256 + d]) {
        pts.push_back (feature (r, d));
        w.push_back (c);
      }
  if (pts.empty ()) {
    if (init || (int) centres_.size () != k)
      centres_.assign (k, cv::Vec2f (1.0f / 3, 1.0f / 3));
    return;
  }
  auto dist2 = [] (const cv::Vec2f &a, const cv::Vec2f &b) {
    const float dx = a[0] - b[0], dy = a[1] - b[1];
    return dx * dx + dy * dy;
  };
  if (init || (int) centres_.size () != k) {
    /* k-means++ seeding with a fixed seed: deterministic results for a given image. */
    cv::RNG rng (0x5eed);
    centres_.clear ();
    double total = 0;
    for (double v : w)
      total += v;
    double pick = rng.uniform (0.0, total);
    size_t first = 0;
    for (double acc = 0; first < pts.size (); ++first)
      if ((acc += w[first]) >= pick)
        break;
    centres_.push_back (pts[std::min (first, pts.size () - 1)]);
    std::vector<double> d2 (pts.size ());
    while ((int) centres_.size () < k) {
      double sum = 0;
      for (size_t i = 0; i < pts.size (); ++i) {
        double best = 1e30;
        for (const auto &c : centres_)
          best = std::min (best, (double) dist2 (pts[i], c));
        d2[i] = best * w[i];
        sum += d2[i];
      }
      if (sum <= 0) {
        centres_.push_back (centres_.back ());
        continue;
      }
      pick = rng.uniform (0.0, sum);
      size_t i = 0;
      for (double acc = 0; i < pts.size (); ++i)
        if ((acc += d2[i]) >= pick)
          break;
      centres_.push_back (pts[std::min (i, pts.size () - 1)]);
    }
  }
  std::vector<cv::Vec2d> acc (k);
  std::vector<double> n (k);
  for (int it = 0; it < iterations; ++it) {
    std::fill (acc.begin (), acc.end (), cv::Vec2d (0, 0));
    std::fill (n.begin (), n.end (), 0.0);
    for (size_t i = 0; i < pts.size (); ++i) {
      int best = 0;
      float bd = dist2 (pts[i], centres_[0]);
      for (int j = 1; j < k; ++j) {
        const float d = dist2 (pts[i], centres_[j]);
        if (d < bd) {
          bd = d;
          best = j;
        }
      }
      acc[best] += cv::Vec2d (pts[i][0], pts[i][1]) * w[i];
      n[best] += w[i];
    }
    bool moved = false;
    for (int j = 0; j < k; ++j)
      if (n[j] > 0) {
        const cv::Vec2f c (acc[j][0] / n[j], acc[j][1] / n[j]);
        moved |= dist2 (c, centres_[j]) > 1e-12f;
        centres_[j] = c;
      }
    if (!moved)
      break;
  }
}

void IntensityRatio::ratiosFromHistograms ()
{
  const int k = params_.clusters;
  auto quantile = [this] (const uint32_t *h) {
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
  const double global = quantile (&ratio_hist_[k * kRatioBins]);
  q_.assign (k, 1e9);
  for (int j = 0; j < k; ++j) {
    const double q = quantile (&ratio_hist_[j * kRatioBins]);
    q_[j] = q > 0 ? q : (global > 0 ? global : 1e9);
  }
}

void IntensityRatio::buildTable ()
{
  const int k = params_.clusters;
  table_.assign (kTable, 0);
  label_table_.assign (kTable, 0);
  if (q_.size () != (size_t) k)
    q_.assign (k, 1e9);
  for (int r = 0; r < 256; ++r)
    for (int d = 0; d <= r; ++d) {
      const cv::Vec2f f = feature (r, d);
      int best = 0;
      float bd = 1e30f;
      for (int j = 0; j < k; ++j) {
        const float dx = f[0] - centres_[j][0], dy = f[1] - centres_[j][1];
        if (dx * dx + dy * dy < bd) {
          bd = dx * dx + dy * dy;
          best = j;
        }
      }
      label_table_[r * 256 + d] = (uint8_t) best;
      const double v = std::min (q_[best] * r, 255.99);
      table_[r * 256 + d] = (uint16_t) std::lround (v * 256);
    }
}

void IntensityRatio::analyse (const cv::Mat &img)
{
  const int step = colourPixelStep (img);
  double sum = 0;
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t *p = img.ptr<uint8_t> (y);
    int64_t rs = 0;
    for (int x = 0; x < img.cols; ++x, p += step)
      rs += std::min ({p[0], p[1], p[2]});
    sum += rs;
  }
  mu_ = img.total () ? sum / img.total () : 0;
  gatherFeatureHistogram (img);
  cluster (50, true);
  q_.assign (params_.clusters, 1e9);
  buildTable ();
  const int k = params_.clusters;
  ratio_hist_.assign ((k + 1) * kRatioBins, 0);
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t *p = img.ptr<uint8_t> (y);
    for (int x = 0; x < img.cols; ++x, p += step) {
      const int m = std::min ({p[0], p[1], p[2]}), M = std::max ({p[0], p[1], p[2]});
      const int r = M - m;
      if (m > mu_ && r > mu_) {
        const int b = std::min (kRatioBins - 1, r * kRatioBins / M);
        ratio_hist_[label_table_[r * 256 + (p[0] + p[1] + p[2] - 2 * m - M)] * kRatioBins + b]++;
        ratio_hist_[k * kRatioBins + b]++;
      }
    }
  }
  ratiosFromHistograms ();
  buildTable ();
  have_stats_ = true;
}

template <typename Out>
void IntensityRatio::subtract (const cv::Mat &in, cv::Mat &out, cv::Mat *removed)
{
  const int step = in.channels ();
  const int ostep = out.type () == CV_32FC3 ? 3 : out.channels ();
  const cv::Mat &spec = params_.smooth_sigma > 0 ? spec_smooth_ : spec_;
  for (int y = 0; y < in.rows; ++y) {
    const uint8_t *p = in.ptr<uint8_t> (y);
    const uint8_t *s = spec.ptr<uint8_t> (y);
    Out *o = out.ptr<Out> (y);
    for (int x = 0; x < in.cols; ++x, p += step, o += ostep) {
      if constexpr (std::is_same<Out, float>::value)
        writeMinus (p, (float) s[x], o);
      else
        writeMinus (p, s[x] * 256, o);
    }
  }
  if (removed)
    spec.copyTo (*removed);
}

void IntensityRatio::apply (const cv::Mat &in, cv::Mat &out, cv::Mat *removed)
{
  const int step = colourPixelStep (in);
  checkOutput (in, out);
  if (!have_stats_)
    analyse (in);
  const int k = params_.clusters;
  feat_hist_.assign (kTable, 0);
  ratio_hist_.assign ((k + 1) * kRatioBins, 0);
  spec_.create (in.size (), CV_8UC1);
  const int mu_floor = (int) std::floor (mu_); /* m > mu  <=>  m > floor(mu) for integer m */
  const int cap_off = (int) std::lround (mu_ * 256);
  uint32_t *fh = feat_hist_.data ();
  uint32_t *rh = ratio_hist_.data ();
  uint32_t *rh_all = rh + k * kRatioBins;
  const uint16_t *tab = table_.data ();
  const uint8_t *lab = label_table_.data ();
  double sum = 0;
  /* One pass: the specular estimate with the current statistics, and the histograms for the
   * next frame's statistics. */
  for (int y = 0; y < in.rows; ++y) {
    const uint8_t *p = in.ptr<uint8_t> (y);
    uint8_t *s = spec_.ptr<uint8_t> (y);
    int64_t rs = 0;
    for (int x = 0; x < in.cols; ++x, p += step) {
      const int m = std::min ({p[0], p[1], p[2]}), M = std::max ({p[0], p[1], p[2]});
      rs += m;
      if (m <= mu_floor) {
        s[x] = 0;
        continue;
      }
      const int r = M - m;
      const int idx = r * 256 + (p[0] + p[1] + p[2] - 2 * m - M);
      fh[idx]++;
      if (r > mu_floor) {
        const int b = std::min (kRatioBins - 1, r * kRatioBins / M);
        rh[lab[idx] * kRatioBins + b]++;
        rh_all[b]++;
      }
      /* I_s = max(Imax - Q_d range, 0), at most Imin - mu. */
      const int is256 = std::min (M * 256 - (int) tab[idx], m * 256 - cap_off);
      s[x] = is256 > 0 ? (uint8_t) ((is256 + 128) >> 8) : 0;
    }
    sum += rs;
  }
  if (params_.smooth_sigma > 0)
    cv::GaussianBlur (spec_, spec_smooth_, cv::Size (), params_.smooth_sigma, params_.smooth_sigma,
        cv::BORDER_REPLICATE);
  if (removed)
    removed->create (in.size (), CV_8UC1);
  if (out.type () == CV_32FC3)
    subtract<float> (in, out, removed);
  else
    subtract<uint8_t> (in, out, removed);

  /* Next frame's statistics (warm-started clustering, ratios by this frame's groups). */
  mu_ = in.total () ? sum / in.total () : 0;
  cluster (params_.iterations_per_frame, false);
  ratiosFromHistograms ();
  buildTable ();
}

}  // namespace specular
}  // namespace sf
