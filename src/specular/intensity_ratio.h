/* The default highlight remover: the intensity-ratio model of Shen & Zheng 2013 (Applied Optics
 * 52(19):4483) with the project's fast clustering.
 *
 * For a diffuse pixel the ratio Q = Imax / (Imax - Imin) depends only on the material, and a
 * white specular term s raises Imax but not the range, so I_s = max(Imax - Q_d (Imax - Imin), 0).
 * Pixels are grouped by the pseudo-chromaticity (min, max of (I - Imin + mu) / sum) and Q_d is
 * the median ratio of each group. Unlike the published method:
 *  - the feature depends only on (Imax - Imin, Imid - Imin) for a given mu, so clustering runs
 *    as a weighted k-means over a 2-D histogram of those pairs (at most 32896 bins) instead of
 *    over pixels, and the per-pixel label and Q_d (Imax - Imin) come from one 64k-entry table;
 *  - K = 6 groups (k-means), not a greedy radius-0.3 grouping or Souza's fixed 3;
 *  - groups with no reliable pixel fall back to the image-wide median ratio;
 *  - the specular estimate is capped at Imin - mu (what remains keeps at least the mean minimum,
 *    as in the MSF image), so colourless cores come out grey instead of black;
 *  - the specular layer is smoothed (Gaussian, sigma ~1 px) before it is subtracted, which
 *    removes the pixel noise of the ratio estimate.
 * Image-wide statistics (mu, centres, ratios) of frame t are used for frame t+1; analyse()
 * computes them exactly for a still image. */
#pragma once

#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <vector>

namespace sf {
namespace specular {

class IntensityRatio {
public:
  static constexpr int kMaxClusters = 16;
  struct Params {
    int clusters = 6;              /* number of pseudo-chromaticity groups */
    double ratio_percentile = 0.5; /* which quantile of Q per group (0.5 = median) */
    double smooth_sigma = 1.2;    /* Gaussian sigma of the specular-layer smoothing (px), 0 = off */
    int iterations_per_frame = 2; /* k-means iterations per video frame (warm start) */
  };
  void setParams(const Params &p);
  const Params &params() const { return params_; }

  void reset();
  bool hasStatistics() const { return have_stats_; }

  /* Exact statistics of @img (three passes and a converged clustering). */
  void analyse(const cv::Mat &img);

  /* Same contract as ShenCai::apply: uses the current statistics and gathers the next. */
  void apply(const cv::Mat &in, cv::Mat &out, cv::Mat *removed);

  double meanMin() const { return mu_ / 255.0; }
  int clusters() const { return (int)centres_.size(); }
  double ratio(int i) const { return q_[i]; }

private:
  void buildTable();
  void gatherFeatureHistogram(const cv::Mat &img);
  void cluster(int iterations, bool init);
  void ratiosFromHistograms();
  cv::Vec2f feature(int range, int dmid) const;

  Params params_;
  bool have_stats_ = false;
  double mu_ = 0;                    /* mean min(R,G,B), levels */
  std::vector<cv::Vec2f> centres_;   /* pseudo-chromaticity (min, max) per group */
  std::vector<double> q_;            /* diffuse ratio per group */
  std::vector<uint16_t> table_;      /* [range * 256 + dmid] -> Q_d * range, 8.8 fixed */
  std::vector<uint8_t> label_table_; /* [range * 256 + dmid] -> group */
  std::vector<uint32_t> feat_hist_;  /* (range, dmid) counts of processed pixels */
  std::vector<uint32_t> ratio_hist_; /* per group + 1 (all), kRatioBins bins of range/Imax */
  cv::Mat spec_, spec_smooth_;       /* specular layer (levels, CV_8UC1) */
  std::vector<uint16_t> idx_, tabv_; /* per-row scratch */
  std::vector<uint8_t> mx_, mn_;
};

} // namespace specular
} // namespace sf
