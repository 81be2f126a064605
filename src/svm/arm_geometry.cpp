#include "svm/arm_geometry.h"

#include "svm/arm_branches.h"

#include "common/image_border.h"

#include <algorithm>
#include <cmath>
#include <queue>

#include <opencv2/imgproc.hpp>

namespace sf {

namespace {

// Bilinear sample of the smoothed score grid at an edge-based pixel position.
struct ScoreField {
  const cv::Mat *s; // CV_32F rows x cols
  const PatchGrid *g;
  double at(const cv::Point2d &p) const {
    // Cell (r, c) centre in edge-based px: origin + c*stride + P/2.
    const double fx = (p.x - g->origin_x - 0.5 * g->patch_size) / g->stride;
    const double fy = (p.y - g->origin_y - 0.5 * g->patch_size) / g->stride;
    const double cx = std::clamp(fx, 0.0, double(g->cols - 1));
    const double cy = std::clamp(fy, 0.0, double(g->rows - 1));
    const int x0 = std::min(int(cx), g->cols - 1), y0 = std::min(int(cy), g->rows - 1);
    const int x1 = std::min(x0 + 1, g->cols - 1), y1 = std::min(y0 + 1, g->rows - 1);
    const double ax = cx - x0, ay = cy - y0;
    const float *r0 = s->ptr<float>(y0), *r1 = s->ptr<float>(y1);
    return (1 - ay) * ((1 - ax) * r0[x0] + ax * r0[x1]) + ay * ((1 - ax) * r1[x0] + ax * r1[x1]);
  }
};

bool inside(const cv::Point2d &p, int w, int h) {
  return p.x >= 0 && p.y >= 0 && p.x < w && p.y < h;
}

// Distance from p (inside the image) along the unit direction d to the image border, less a
// hair so that the end point is still inside.
double distanceToBorder(const cv::Point2d &p, const cv::Point2d &d, int w, int h) {
  return std::max(0.0, distanceToImageBorder(p, d, w, h) - 1e-6);
}

std::vector<cv::Point2d> smoothPolyline(const std::vector<cv::Point2d> &p, double sigma) {
  const int n = int(p.size());
  if (n < 3 || sigma <= 0)
    return p;
  const int rad = std::max(1, int(std::ceil(2.5 * sigma)));
  std::vector<cv::Point2d> out(n);
  for (int i = 0; i < n; ++i) {
    cv::Point2d acc(0, 0);
    double wsum = 0;
    for (int k = -rad; k <= rad; ++k) {
      int j = i + k;
      cv::Point2d q;
      // Odd reflection at the ends keeps the end points and the end tangents.
      if (j < 0)
        q = 2 * p[0] - p[std::min(n - 1, -j)];
      else if (j >= n)
        q = 2 * p[n - 1] - p[std::max(0, 2 * (n - 1) - j)];
      else
        q = p[j];
      const double w = std::exp(-0.5 * k * k / (sigma * sigma));
      acc += w * q;
      wsum += w;
    }
    out[i] = acc / wsum;
  }
  return out;
}

std::vector<cv::Point2d> resample(const std::vector<cv::Point2d> &p, int n) {
  std::vector<double> s(p.size(), 0.0);
  for (size_t i = 1; i < p.size(); ++i)
    s[i] = s[i - 1] + cv::norm(p[i] - p[i - 1]);
  std::vector<cv::Point2d> out;
  if (p.size() < 2 || s.back() <= 0)
    return p;
  size_t k = 0;
  for (int i = 0; i < n; ++i) {
    const double t = s.back() * i / (n - 1);
    while (k + 2 < p.size() && s[k + 1] < t)
      ++k;
    const double seg = s[k + 1] - s[k];
    const double a = seg > 0 ? (t - s[k]) / seg : 0;
    out.push_back(p[k] + a * (p[k + 1] - p[k]));
  }
  return out;
}

// Colour step along a line: the position (in t) where the mean colour of the w samples before
// and the w samples after differ most. Returns false when the best contrast is too weak.
bool refineEdge(const cv::Mat &img, const PixelLayout &lay, const cv::Point2d &c,
                const cv::Point2d &n, double t_lo, double t_hi, int w, double *t_edge) {
  const int L = int(std::floor(t_hi - t_lo)) + 1;
  if (L < 2 * w + 3)
    return false;
  float cols[3][512];
  if (L > 512)
    return false;
  for (int j = 0; j < L; ++j) {
    const cv::Point2d q = c + n * (t_lo + j);
    const int x = int(std::floor(q.x)), y = int(std::floor(q.y));
    if (x < 0 || y < 0 || x >= img.cols || y >= img.rows)
      return false;
    const unsigned char *px = img.ptr<unsigned char>(y) + x * lay.channels;
    cols[0][j] = px[lay.r], cols[1][j] = px[lay.g], cols[2][j] = px[lay.b];
  }
  double pre[3][513];
  for (int k = 0; k < 3; ++k) {
    pre[k][0] = 0;
    for (int j = 0; j < L; ++j)
      pre[k][j + 1] = pre[k][j] + cols[k][j];
  }
  double best = -1, contrast[512];
  int bj = -1;
  for (int j = w; j + w <= L; ++j) {
    double d2 = 0;
    for (int k = 0; k < 3; ++k) {
      const double a = (pre[k][j] - pre[k][j - w]) / w, b = (pre[k][j + w] - pre[k][j]) / w;
      d2 += (a - b) * (a - b);
    }
    contrast[j] = std::sqrt(d2);
    if (contrast[j] > best)
      best = contrast[j], bj = j;
  }
  if (bj < 0 || best < 12.0)
    return false;
  double off = 0;
  if (bj > w && bj + w < L) {
    const double a = contrast[bj - 1], b = contrast[bj], cc = contrast[bj + 1];
    const double den = a - 2 * b + cc;
    if (den < 0)
      off = std::clamp(0.5 * (a - cc) / den, -0.5, 0.5);
  }
  // The step between samples j-1 and j lies at t_lo + j - 0.5.
  *t_edge = t_lo + bj - 0.5 + off;

  // The box-mean step lies inside the silhouette when the arm's limb darkens: with the light at
  // the endoscope tip a matte tube's brightness falls like cos(normal, view ray), i.e. to black
  // at the silhouette, over several pixels (measured on the renderer's frames: 4-6 px inside).
  // So look outward from the step, up to w samples, for where that fall ends: the brightness
  // minimum (smoothed over 3 samples) when the background is brighter again after it (a
  // valley), else the steepest descent (a darker background).
  float br[512];
  for (int j = 0; j < L; ++j)
    br[j] = cols[0][j] + cols[1][j] + cols[2][j];
  auto sm = [&](int j) { return (br[j - 1] + br[j] + br[j + 1]) * (1.f / 3.f); };
  const int j0 = std::max(1, bj - 1), j1 = std::min(L - 2, bj + w);
  if (j1 - j0 < 3)
    return true;
  int jmin = j0;
  for (int j = j0; j <= j1; ++j)
    if (sm(j) < sm(jmin))
      jmin = j;
  const float inside = float(
      (pre[0][bj] - pre[0][bj - w] + pre[1][bj] - pre[1][bj - w] + pre[2][bj] - pre[2][bj - w]) /
      w);
  if (inside <= sm(jmin) + 9.f)
    return true; // no fall towards the edge (the arm is not brighter than its limb)
  float after = -1e9f;
  for (int j = jmin + 1; j <= std::min(L - 2, jmin + 4); ++j)
    after = std::max(after, sm(j));
  if (jmin < j1 && after > sm(jmin) + 6.f) {
    *t_edge = t_lo + jmin + 0.5; // the last dark limb sample's outer side
    return true;
  }
  int jd = -1;
  float steep = 0;
  for (int j = std::max(1, bj - w / 2); j <= j1; ++j)
    if (br[j - 1] - br[j + 1] > steep)
      steep = br[j - 1] - br[j + 1], jd = j;
  if (jd >= 0 && jd >= bj)
    *t_edge = t_lo + jd + 0.5;
  return true;
}

// Running median (window 2h+1 over the valid entries) of v; entries deviating from it by more
// than tol (@outward_only: exceeding it by more than tol) are replaced by it. For long windows
// the median is taken at every (h/4)-th entry and held in between: it varies slowly there, and
// the window-length cost per entry stays bounded.
void replaceOutliers(std::vector<double> &v, const std::vector<unsigned char> &valid, int h,
                     double tol, bool outward_only = false) {
  std::vector<int> idx;
  for (size_t i = 0; i < v.size(); ++i)
    if (valid[i])
      idx.push_back(int(i));
  const int K = int(idx.size()), q = std::max(1, h / 4);
  std::vector<double> med(K), win;
  for (int k = 0; k < K; ++k) {
    const int kc = std::min(K - 1, (k / q) * q + q / 2); // window centre for this entry
    if (q > 1 && k > 0 && kc == std::min(K - 1, ((k - 1) / q) * q + q / 2)) {
      med[k] = med[k - 1];
      continue;
    }
    win.clear();
    for (int m = std::max(0, kc - h); m <= std::min(K - 1, kc + h); ++m)
      win.push_back(v[idx[m]]);
    std::nth_element(win.begin(), win.begin() + win.size() / 2, win.end());
    med[k] = win[win.size() / 2];
  }
  for (int k = 0; k < K; ++k)
    if ((outward_only ? v[idx[k]] - med[k] : std::abs(v[idx[k]] - med[k])) > tol)
      v[idx[k]] = med[k];
}

// Edges every half patch along the final line: the output samples alone are too coarse for the
// outline of a bending tube, and single wrong steps (a ring band's edge, a highlight, an
// instrument's edge) are replaced by the running median of their side. Writes the dense outline
// and the edges, diameters and flags at the output samples (which are every m-th dense one).
template <typename EdgesAt, typename OccludedAt>
void denseEdges(std::vector<cv::Point2d> &line, const EdgesAt &edgesAt,
                const OccludedAt &occludedAt, double P, ArmGeometry &out) {
  const int n = int(line.size());
  line = resample(line, n);
  double len = 0;
  for (int i = 1; i < n; ++i)
    len += cv::norm(line[i] - line[i - 1]);
  const int m = std::clamp(int(std::ceil(len / (0.5 * P) / std::max(1, n - 1))), 1, 16);
  const int nd = (n - 1) * m + 1;
  const std::vector<cv::Point2d> ld = resample(line, nd);
  if (int(ld.size()) != nd)
    return;
  std::vector<double> ext[2] = {std::vector<double>(nd), std::vector<double>(nd)};
  std::vector<unsigned char> ok[2] = {std::vector<unsigned char>(nd),
                                      std::vector<unsigned char>(nd)};
  std::vector<unsigned char> refd(nd);
  std::vector<cv::Point2d> normal(nd);
  for (int j = 0; j < nd; ++j) {
    const cv::Point2d d = ld[std::min(nd - 1, j + m)] - ld[std::max(0, j - m)];
    const cv::Point2d t = d / std::max(1e-9, cv::norm(d));
    normal[j] = cv::Point2d(-t.y, t.x);
    double e[2];
    bool o[2], r[2];
    edgesAt(ld[j], normal[j], e, o, r);
    for (int k = 0; k < 2; ++k)
      ext[k][j] = e[k], ok[k][j] = o[k];
    refd[j] = r[0] && r[1];
  }
  std::vector<double> both;
  for (int j = 0; j < nd; ++j)
    if (ok[0][j] && ok[1][j])
      both.push_back(ext[0][j] + ext[1][j]);
  if (both.size() < 3)
    return;
  std::nth_element(both.begin(), both.begin() + both.size() / 2, both.end());
  const double tol = std::max(2.0, 0.06 * both[both.size() / 2]);
  for (int k = 0; k < 2; ++k)
    replaceOutliers(ext[k], ok[k], 3, tol);
  // Width-profile jump: where an instrument branch joins the arm, one side's edge runs out into
  // the branch over the branch's whole width, longer than the window above. The arm's diameter
  // varies slowly, so an edge farther out than the median of that side over about three
  // diameters (by more than a quarter diameter) is replaced by that median. Only outward: a
  // narrower stretch is an occluder or the cap, not a branch.
  const double dmed = both[both.size() / 2];
  const int hl = std::max(3, int(std::ceil(1.5 * dmed / (0.5 * P))));
  for (int k = 0; k < 2; ++k)
    replaceOutliers(ext[k], ok[k], hl, 0.25 * dmed, /*outward_only=*/true);
  // Behind an occluder: the edges bridged linearly between the nearest seen ones (the arm's
  // diameter varies slowly); those samples stay unmeasured.
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < nd; ++j) {
      if (ok[k][j] || !occludedAt(ld[j]))
        continue;
      int j0 = j - 1, j1 = j + 1;
      while (j0 >= 0 && !ok[k][j0])
        --j0;
      while (j1 < nd && !ok[k][j1])
        ++j1;
      if (j0 >= 0 && j1 < nd)
        ext[k][j] = ext[k][j0] + (ext[k][j1] - ext[k][j0]) * double(j - j0) / (j1 - j0);
      else if (j0 >= 0 || j1 < nd)
        ext[k][j] = ext[k][j0 >= 0 ? j0 : j1];
    }
  out.outline_left.resize(nd);
  out.outline_right.resize(nd);
  for (int j = 0; j < nd; ++j) {
    out.outline_left[j] = ld[j] + normal[j] * ext[0][j];
    out.outline_right[j] = ld[j] - normal[j] * ext[1][j];
  }
  for (int i = 0; i < n; ++i) {
    const int j = i * m;
    out.left[i] = out.outline_left[j];
    out.right[i] = out.outline_right[j];
    out.measured[i] = ok[0][j] && ok[1][j];
    out.refined[i] = refd[j];
    out.diameter_px[i] = ext[0][j] + ext[1][j];
    line[i] = out.measured[i] ? 0.5 * (out.left[i] + out.right[i]) : ld[j];
  }
}

} // namespace

void ArmGeometryEstimator::estimate(const std::vector<float> &scores, const PatchGrid &grid,
                                    const cv::Mat &image, const PixelLayout &layout,
                                    const CameraModel &camera, const ArmGeometryConfig &cfg,
                                    ArmGeometry &out, const std::vector<unsigned char> *ring_band,
                                    const cv::Mat *colour) {
  out = ArmGeometry();
  int occluded_cells = 0;
  const int R = grid.rows, C = grid.cols;
  if (grid.count() == 0 || int(scores.size()) != grid.count())
    return;
  cv::Mat(R, C, CV_32F, const_cast<float *>(scores.data())).copyTo(score_);
  if (cfg.smoothing > 0)
    cv::GaussianBlur(score_, smooth_, cv::Size(0, 0), cfg.smoothing, cfg.smoothing,
                     cv::BORDER_REPLICATE);
  else
    score_.copyTo(smooth_);
  out.smoothed.assign(smooth_.begin<float>(), smooth_.end<float>());
  bin_ = smooth_ > 0;
  const int nl = cv::connectedComponentsWithStats(bin_, labels_, stats_, cents_, 8, CV_32S);
  // The largest region, counting a region with ring-band patches ring_region_weight times.
  ring_count_.assign(nl, 0);
  if (ring_band && int(ring_band->size()) == R * C)
    for (int i = 0; i < R * C; ++i)
      if ((*ring_band)[i])
        ++ring_count_[labels_.at<int>(i / C, i % C)];
  int best = -1, area = 0;
  double weight = 0;
  for (int l = 1; l < nl; ++l) {
    const int a = stats_.at<int>(l, cv::CC_STAT_AREA);
    const double wgt = a * (ring_count_[l] > 0 ? std::max(1.0, cfg.ring_region_weight) : 1.0);
    if (a >= cfg.min_region_patches && wgt > weight)
      weight = wgt, area = a, best = l;
  }
  out.region = cv::Mat::zeros(R, C, CV_8U);
  if (best < 0 || area < cfg.min_region_patches)
    return;
  out.region = labels_ == best;
  out.region /= 255;
  if (cfg.split_branches) {
    // An instrument shaft touching the arm makes the region a Y/T/X: keep the arm's tube, and
    // let the removed branch count as background for the edges (negated smoothed score, so the
    // zero crossing lies at the cell boundary).
    out.region.copyTo(full_region_);
    // Twice: a wide shaft inflates the first diameter estimate, which can hide a short branch.
    ArmBranchResult br = splitter_.split(out.region, ring_band, ArmBranchConfig());
    if (br.removed_cells > 0) {
      const int first = br.removed_cells;
      br = splitter_.split(out.region, ring_band, ArmBranchConfig());
      br.removed_cells += first;
    }
    // Where the removed branch continues into the kept region (an instrument crossing the arm,
    // or its tip lying on it) the cells look like the branch, not like the arm: they are not
    // seen arm, and the centre line and edges bridge them.
    // Only for a real branch (at least half a diameter squared of cells): a small bump
    // removed off a wide arm says nothing about an occluder's colour.
    if (colour && br.removed_cells >= std::max(4.0, 0.5 * br.diameter_cells * br.diameter_cells))
      occluded_cells = occluderCells(full_region_, out.region, *colour, br.diameter_cells,
                                     kMinOccluderSeparation, out.occluded);
    if (br.removed_cells > 0) {
      for (int i = 0; i < R * C; ++i)
        if (full_region_.data[i] && !out.region.data[i])
          smooth_.ptr<float>()[i] = -std::abs(smooth_.ptr<float>()[i]);
      area = cv::countNonZero(out.region);
    }
  }
  out.found = true;
  out.region_patches = area;
  double conf = 0;
  for (int r = 0; r < R; ++r)
    for (int c = 0; c < C; ++c)
      if (out.region.at<uchar>(r, c))
        conf += std::min(1.0f, std::abs(smooth_.at<float>(r, c)));
  conf /= area;
  out.confidence = conf;
  if (area > cfg.max_fill_fraction * grid.count() || cfg.n_points < 2)
    return; // the arm fills the view: no meaningful centre line or diameter

  // Geodesic distances inside the region (Dijkstra on the cells, 8-neighbours): the farthest
  // cell from anywhere is one end, distances from it order the cells along the tube.
  auto geodesic = [&](int start, std::vector<float> &d) {
    cellGeodesic(out.region, {start}, d, nullptr, &heap_);
  };
  int start = -1;
  for (int i = 0; i < R * C && start < 0; ++i)
    if (out.region.at<uchar>(i / C, i % C))
      start = i;
  geodesic(start, dist_);
  int a = start;
  for (int i = 0; i < R * C; ++i)
    if (dist_[i] < 1e29f && dist_[i] > dist_[a])
      a = i;
  geodesic(a, dist_);
  float dmax = 0;
  for (int i = 0; i < R * C; ++i)
    if (dist_[i] < 1e29f)
      dmax = std::max(dmax, dist_[i]);
  const int nslices = int(dmax) + 1;
  std::vector<cv::Point2d> sum(nslices, {0, 0});
  std::vector<int> cnt(nslices, 0);
  for (int i = 0; i < R * C; ++i) {
    if (dist_[i] > 1e29f || (occluded_cells && out.occluded.data[i]))
      continue;
    const int k = std::min(nslices - 1, int(dist_[i]));
    const cv::Rect rc = grid.rect(i / C, i % C);
    sum[k] += cv::Point2d(rc.x + 0.5 * rc.width, rc.y + 0.5 * rc.height);
    ++cnt[k];
  }
  std::vector<cv::Point2d> raw;
  for (int k = 0; k < nslices; ++k)
    if (cnt[k])
      raw.push_back(sum[k] / cnt[k]);
  if (raw.size() < 2)
    return;
  if (occluded_cells)
    for (int i = 0; i < R * C; ++i)
      if (out.occluded.data[i])
        smooth_.ptr<float>()[i] = -std::abs(smooth_.ptr<float>()[i]);
  const ScoreField field{&smooth_, &grid};
  const int W = image.cols, H = image.rows;
  const double P = grid.patch_size;
  // Is the point on an occluder's cell (nearest cell centre)?
  auto occludedAt = [&](const cv::Point2d &p) {
    if (!occluded_cells)
      return false;
    const int c = std::clamp(
        int(std::lround((p.x - grid.origin_x - 0.5 * grid.patch_size) / grid.stride)), 0, C - 1);
    const int r = std::clamp(
        int(std::lround((p.y - grid.origin_y - 0.5 * grid.patch_size) / grid.stride)), 0, R - 1);
    return out.occluded.data[r * C + c] != 0;
  };

  std::vector<cv::Point2d> line = resample(smoothPolyline(raw, 1.5), std::max(cfg.n_points, 8));
  // Extend both ends along their tangents to where the arm ends (score field) or leaves the
  // image; an end inside the image is a round cap: pull it back by the local radius later.
  bool end_in_image[2] = {false, false};
  for (int e = 0; e < 2; ++e) {
    const size_t i0 = e == 0 ? 0 : line.size() - 1, i1 = e == 0 ? 1 : line.size() - 2;
    const cv::Point2d t = (line[i0] - line[i1]) / std::max(1e-9, cv::norm(line[i0] - line[i1]));
    cv::Point2d p = line[i0];
    for (int k = 0; k < int(4 * P); ++k) {
      const cv::Point2d q = p + t;
      if (!inside(q, W, H))
        break;
      if (field.at(q) <= 0) {
        end_in_image[e] = true;
        break;
      }
      p = q;
    }
    line[i0] = p;
  }

  const int n = cfg.n_points;
  const int w = std::max(3, int(P / 3));
  const double R_mm = 0.5 * cfg.diameter_mm;
  // Edges on both sides of @c along the normal @nn: the zero crossing of the score field, then
  // refined on the image. ext = distance from c; ok = a crossing was found inside the image.
  const double step = std::max(0.5, P / 12.0);
  auto edgesAt = [&](const cv::Point2d &c, const cv::Point2d &nn, double ext[2], bool ok[2],
                     bool ref[2]) {
    for (int sgn = 0; sgn < 2; ++sgn) {
      ext[sgn] = 0, ok[sgn] = ref[sgn] = false;
      if (occludedAt(c))
        continue; // hidden by an occluder: bridged from the neighbours (denseEdges)
      const cv::Point2d dir = sgn == 0 ? nn : -nn;
      // The field is bilinear between patch centres: steps of P/12 with linear interpolation
      // of the crossing lose nothing (the image refinement follows) and keep the many dense
      // samples cheap.
      const double tb = distanceToBorder(c, dir, W, H);
      double prev = field.at(c);
      ext[sgn] = tb;
      for (double s = step; s < tb + step; s += step) {
        const double sc = std::min(s, tb);
        const double v = field.at(c + dir * sc);
        if (v <= 0) {
          const double h = sc - (s - step);
          ext[sgn] = s - step + (prev > v ? h * prev / (prev - v) : 0.0);
          ok[sgn] = true;
          break;
        }
        prev = v;
      }
      if (ok[sgn] && cfg.refine_edges) {
        double te;
        const double lo = ext[sgn] - 0.6 * P - w, hi = ext[sgn] + 0.6 * P + w;
        if (refineEdge(image, layout, c, dir, std::max(1.0, lo), hi, w, &te)) {
          ext[sgn] = te;
          ref[sgn] = true;
        }
      }
    }
  };
  for (int pass = 0; pass < 2; ++pass) {
    line = resample(line, n);
    out.left.assign(n, {0, 0});
    out.right.assign(n, {0, 0});
    out.diameter_px.assign(n, 0);
    out.measured.assign(n, 0);
    out.refined.assign(n, 0);
    std::vector<cv::Point2d> centres(n);
    for (int i = 0; i < n; ++i) {
      const cv::Point2d d = line[std::min(n - 1, i + 1)] - line[std::max(0, i - 1)];
      const cv::Point2d t = d / std::max(1e-9, cv::norm(d));
      const cv::Point2d nn(-t.y, t.x);
      double ext[2];
      bool ok[2], ref[2];
      edgesAt(line[i], nn, ext, ok, ref);
      out.refined[i] = ref[0] && ref[1];
      out.left[i] = line[i] + nn * ext[0];
      out.right[i] = line[i] - nn * ext[1];
      out.diameter_px[i] = ext[0] + ext[1];
      out.measured[i] = ok[0] && ok[1];
      centres[i] = out.measured[i] ? 0.5 * (out.left[i] + out.right[i]) : line[i];
    }
    line = smoothPolyline(centres, 1.0);
    if (pass == 1)
      break;
    // Fix the ends before the second pass. The slice centroids are biased where the tube
    // leaves the image obliquely or ends in its round cap, so: (a) at an end where the
    // perpendicular cannot be measured (it runs into the image border), continue the measured
    // part straight to the border; (b) at an end inside the image, cut the line where the full
    // diameter stops (the cap begins where the backbone ends).
    std::vector<double> dm;
    for (int i = 0; i < n; ++i)
      if (out.measured[i])
        dm.push_back(out.diameter_px[i]);
    if (dm.size() < 3)
      break;
    std::nth_element(dm.begin(), dm.begin() + dm.size() / 2, dm.end());
    const double med = dm[dm.size() / 2];
    std::vector<cv::Point2d> fixed(line.begin(), line.end());
    for (int e = 0; e < 2; ++e) {
      // An end within a radius and a patch of the border is where the arm leaves the image
      // (the extension above may have stopped short on a biased tangent).
      const cv::Point2d q = line[e == 0 ? 0 : n - 1];
      const double border = std::min(std::min(q.x, W - q.x), std::min(q.y, H - q.y));
      end_in_image[e] = border > 0.5 * med + P;
      auto idx = [&](int k) { return e == 0 ? k : n - 1 - k; }; // k counts from this end
      int m = 0;
      while (m < n && !out.measured[idx(m)])
        ++m;
      if (m >= n - 2)
        continue;
      if (!end_in_image[e]) {
        if (m == 0)
          continue;
        const cv::Point2d a = line[idx(m)], b = line[idx(std::min(n - 1, m + 2))];
        const cv::Point2d t = (a - b) / std::max(1e-9, cv::norm(a - b));
        const double smax = distanceToBorder(a, t, W, H); // along t from a to the border
        for (int k = 0; k < m; ++k)
          fixed[idx(k)] = a + t * (smax * double(m - k) / m);
      } else {
        // Compared with the diameter a few samples further in (not a global median: the
        // apparent diameter shrinks with distance along an arm pointing away).
        int k = m;
        while (k < n - 4 && out.diameter_px[idx(k)] < 0.9 * out.diameter_px[idx(k + 3)])
          ++k;
        // But never more than one radius from the region's tip: the round cap ends a radius
        // beyond the backbone. Where the classifier loses the edges of a dark end, the
        // diameters shrink towards it for several samples and the rule above alone cut the
        // line (and the mask) far short of the tip.
        const double rcap = 0.5 * out.diameter_px[idx(k)];
        double s = 0;
        int j = 0;
        while (j < k && s + cv::norm(line[idx(j + 1)] - line[idx(j)]) < rcap)
          s += cv::norm(line[idx(j + 1)] - line[idx(j)]), ++j;
        if (j < k) {
          // The end point lies on segment j -> j+1; samples 0..j collapse onto it.
          const cv::Point2d seg = line[idx(j + 1)] - line[idx(j)];
          const cv::Point2d pend =
              line[idx(j)] + seg * ((rcap - s) / std::max(1e-9, cv::norm(seg)));
          for (int jj = 0; jj <= j; ++jj)
            fixed[idx(jj)] = pend - seg * (1e-3 * (j + 1 - jj));
        } else {
          for (int jj = 0; jj < k; ++jj)
            fixed[idx(jj)] = line[idx(k)] + (line[idx(k)] - line[idx(k + 1)]) * (1e-3 * (k - jj));
        }
      }
    }
    line = fixed;
  }
  if (int(out.measured.size()) == n)
    denseEdges(line, edgesAt, occludedAt, P, out);
  if (occluded_cells) {
    // The occluder's cells are not seen arm.
    for (int i = 0; i < R * C; ++i)
      if (out.occluded.data[i])
        out.region.data[i] = 0;
    out.region_patches = cv::countNonZero(out.region);
  }
  // Samples in a round cap (much narrower than their neighbours further in) say nothing about
  // the distance.
  for (int e = 0; e < 2 && n >= 6; ++e)
    for (int k = 0; k < 3; ++k) {
      const int i = e == 0 ? k : n - 1 - k, ref = e == 0 ? k + 3 : n - 4 - k;
      if (out.measured[i] && out.diameter_px[i] < 0.8 * out.diameter_px[ref])
        out.measured[i] = 0;
    }
  out.centerline = line;
  for (int i = 0; i < n; ++i)
    out.diameter_px[i] = cv::norm(out.left[i] - out.right[i]);

  // Distance from the known diameter: the rays to both edges are tangent to the tube, so the
  // half angle between them satisfies sin(theta) = R / range (for a small angle this is the
  // familiar Z = f * D / d).
  if (!camera.valid)
    return;
  std::vector<cv::Point2f> px, und;
  for (int i = 0; i < n; ++i) {
    px.emplace_back(float(out.left[i].x), float(out.left[i].y));
    px.emplace_back(float(out.right[i].x), float(out.right[i].y));
    px.emplace_back(float(out.centerline[i].x), float(out.centerline[i].y));
  }
  camera.undistortPixels(px, und);
  auto ray = [&](const cv::Point2f &q) {
    const cv::Vec3d v((q.x - 0.5 - camera.cx) / camera.fx, (q.y - 0.5 - camera.cy) / camera.fy, 1);
    return cv::normalize(v);
  };
  std::vector<double> range(n, 0);
  std::vector<int> valid;
  for (int i = 0; i < n; ++i) {
    if (!out.measured[i])
      continue;
    const cv::Vec3d r1 = ray(und[3 * i]), r2 = ray(und[3 * i + 1]);
    const double half = 0.5 * std::acos(std::clamp(r1.dot(r2), -1.0, 1.0));
    if (half < 1e-6)
      continue;
    range[i] = R_mm / std::sin(half);
    valid.push_back(i);
  }
  if (valid.size() < 2)
    return;
  // Median of 5 over the measured samples rejects single disturbed edges (rings, highlights).
  std::vector<double> med(valid.size());
  for (size_t k = 0; k < valid.size(); ++k) {
    std::vector<double> win;
    for (int j = -2; j <= 2; ++j) {
      const int m = int(k) + j;
      if (m >= 0 && m < int(valid.size()))
        win.push_back(range[valid[m]]);
    }
    std::nth_element(win.begin(), win.begin() + win.size() / 2, win.end());
    med[k] = win[win.size() / 2];
  }
  out.centerline_3d.resize(n);
  double zsum = 0;
  for (int i = 0; i < n; ++i) {
    // Interpolate the range of unmeasured samples (constant beyond the measured ones).
    double rg;
    auto it = std::lower_bound(valid.begin(), valid.end(), i);
    if (it == valid.begin())
      rg = med.front();
    else if (it == valid.end())
      rg = med.back();
    else {
      const size_t k1 = it - valid.begin(), k0 = k1 - 1;
      const double a = double(i - valid[k0]) / (valid[k1] - valid[k0]);
      rg = (1 - a) * med[k0] + a * med[k1];
    }
    cv::Vec3d dir;
    if (out.measured[i])
      dir = cv::normalize(ray(und[3 * i]) + ray(und[3 * i + 1]));
    else
      dir = ray(und[3 * i + 2]);
    const cv::Vec3d p = rg * dir;
    out.centerline_3d[i] = {p[0], p[1], p[2]};
    zsum += p[2];
  }
  out.distance_mm = zsum / n;
  out.has_3d = true;
  out.confidence *= 0.5 + 0.5 * double(valid.size()) / n;
}

cv::Mat armMask(const ArmGeometry &g, const PatchGrid &grid, cv::Size size) {
  cv::Mat m = cv::Mat::zeros(size, CV_8U);
  if (!g.found)
    return m;
  const int n = int(g.centerline.size());
  if (n < 2) {
    for (int r = 0; r < grid.rows; ++r)
      for (int c = 0; c < grid.cols; ++c)
        if (g.region.at<uchar>(r, c))
          m(grid.rect(r, c) & cv::Rect(0, 0, size.width, size.height)).setTo(255);
    return m;
  }
  // fillPoly works on pixel centres: shift edge-based points by -0.5, with 4 fractional bits.
  constexpr int shift = 4;
  auto fix = [&](const cv::Point2d &p) {
    return cv::Point(int(std::lround((p.x - 0.5) * (1 << shift))),
                     int(std::lround((p.y - 0.5) * (1 << shift))));
  };
  const bool dense = g.outline_left.size() >= 2 && g.outline_left.size() == g.outline_right.size();
  const std::vector<cv::Point2d> &L = dense ? g.outline_left : g.left;
  const std::vector<cv::Point2d> &Rt = dense ? g.outline_right : g.right;
  for (size_t i = 0; i + 1 < L.size(); ++i) {
    std::vector<cv::Point> quad = {fix(L[i]), fix(L[i + 1]), fix(Rt[i + 1]), fix(Rt[i])};
    cv::fillConvexPoly(m, quad, cv::Scalar(255), cv::LINE_8, shift);
  }
  for (int e : {0, n - 1}) {
    const double r = 0.5 * g.diameter_px[e];
    cv::circle(m, fix(g.centerline[e]), int(std::lround(r * (1 << shift))), cv::Scalar(255), -1,
               cv::LINE_8, shift);
  }
  // An occluder in front of the arm: its cells (the stride-sized block around each cell
  // centre) are not arm.
  if (!g.occluded.empty() && g.occluded.rows == grid.rows && g.occluded.cols == grid.cols)
    for (int r = 0; r < grid.rows; ++r)
      for (int c = 0; c < grid.cols; ++c)
        if (g.occluded.at<uchar>(r, c)) {
          const int off = (grid.patch_size - grid.stride) / 2;
          const cv::Rect blk(grid.origin_x + c * grid.stride + off,
                             grid.origin_y + r * grid.stride + off, grid.stride, grid.stride);
          m(blk & cv::Rect(0, 0, size.width, size.height)).setTo(0);
        }
  return m;
}

double armRingPlausibility(const ArmGeometry &g, const std::vector<RingObservation> &rings) {
  const int n = int(g.centerline.size());
  if (rings.empty() || n < 2)
    return -1;
  double total = 0;
  for (const auto &ring : rings) {
    // Nearest point of the centre-line polyline.
    double best = 1e18, r_px = 0, z = 0;
    for (int i = 0; i + 1 < n; ++i) {
      const cv::Point2d a = g.centerline[i], d = g.centerline[i + 1] - a;
      const double dd = d.dot(d);
      const double t = dd > 0 ? std::clamp((ring.center_px - a).dot(d) / dd, 0.0, 1.0) : 0.0;
      const double dist = cv::norm(ring.center_px - (a + t * d));
      if (dist < best) {
        best = dist;
        r_px = 0.5 * ((1 - t) * g.diameter_px[i] + t * g.diameter_px[i + 1]);
        if (g.has_3d)
          z = (1 - t) * g.centerline_3d[i].z + t * g.centerline_3d[i + 1].z;
      }
    }
    // Gaussian agreement scores: a ring a quarter radius off the line scores 0.88, one whose
    // depth differs by the 5 % distance tolerance scores 0.61.
    const double lat = best / std::max(1.0, 0.5 * r_px);
    double s = std::exp(-0.5 * lat * lat);
    if (ring.has_depth && g.has_3d && z > 0) {
      const double dz = (ring.depth_mm - z) / (0.05 * z);
      s *= std::exp(-0.5 * dz * dz);
    }
    total += s;
  }
  return total / rings.size();
}

} // namespace sf
