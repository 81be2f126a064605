#include "svm/arm_branches.h"

#include <algorithm>
#include <cmath>
#include <functional>

#include <opencv2/imgproc.hpp>

namespace sf {

void cellGeodesic(const cv::Mat &mask, const std::vector<int> &sources, std::vector<float> &dist,
                  std::vector<int> *parent, std::vector<std::pair<float, int>> *heap, bool keep) {
  const int R = mask.rows, C = mask.cols;
  if (!keep || dist.size() != size_t(R) * C) {
    dist.assign(size_t(R) * C, 1e30f);
    if (parent)
      parent->assign(size_t(R) * C, -1);
  }
  using Item = std::pair<float, int>;
  std::vector<Item> local;
  std::vector<Item> &h = heap ? *heap : local; // a caller's buffer: no allocation per call
  h.clear();
  const auto cmp = std::greater<Item>();
  struct Queue {
    std::vector<Item> &h;
    const std::greater<Item> &cmp;
    bool empty() const { return h.empty(); }
    void push(const Item &it) {
      h.push_back(it);
      std::push_heap(h.begin(), h.end(), cmp);
    }
    Item popTop() {
      std::pop_heap(h.begin(), h.end(), cmp);
      const Item it = h.back();
      h.pop_back();
      return it;
    }
  } q{h, cmp};
  for (int s : sources)
    if (s >= 0 && s < R * C && mask.data[s]) {
      dist[s] = 0;
      if (parent)
        (*parent)[s] = -1;
      q.push({0.f, s});
    }
  while (!q.empty()) {
    const auto [dv, v] = q.popTop();
    if (dv > dist[v])
      continue;
    const int vr = v / C, vc = v % C;
    for (int dr = -1; dr <= 1; ++dr)
      for (int dc = -1; dc <= 1; ++dc) {
        const int nr = vr + dr, nc = vc + dc;
        if ((!dr && !dc) || nr < 0 || nc < 0 || nr >= R || nc >= C || !mask.data[nr * C + nc])
          continue;
        const float nd = dv + ((dr && dc) ? 1.41421356f : 1.f);
        if (nd < dist[nr * C + nc]) {
          dist[nr * C + nc] = nd;
          if (parent)
            (*parent)[nr * C + nc] = v;
          q.push({nd, nr * C + nc});
        }
      }
  }
}

ArmBranchResult ArmBranchSplitter::split(cv::Mat &region,
                                         const std::vector<unsigned char> *ring_band,
                                         const ArmBranchConfig &cfg) {
  ArmBranchResult res;
  CV_Assert(region.type() == CV_8U && region.isContinuous());
  const int R = region.rows, C = region.cols, N = R * C;
  int first = -1, count = 0;
  for (int i = 0; i < N; ++i)
    if (region.data[i]) {
      ++count;
      if (first < 0)
        first = i;
    }
  if (count < 6)
    return res;

  // Tube diameter (cells) from the mean of the distance transform, with the image border taken
  // as the region continuing (an arm leaving the image is not narrower there): across a strip
  // w cells wide the distances are 1, 2, .., w/2, .., 2, 1 (mean about w/4 + 1/2). It weighs
  // each structure by its area, so a wide shaft inflates it: split() is run again on the
  // trimmed region by the caller. Local maxima of the transform (the textbook medial axis) are
  // no use here: a ragged patch boundary makes many spurious ones; nor are the ring bands'
  // cells (the band is often found only at the arm's rim).
  cv::copyMakeBorder(region, padded_, 1, 1, 1, 1, cv::BORDER_REPLICATE);
  cv::distanceTransform(padded_, dt_, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  // Ring-band clusters of the region; the arm's path crosses them, a shaft's does not.
  ring_.create(R, C, CV_8U);
  ring_.setTo(0);
  if (ring_band && int(ring_band->size()) == N)
    for (int i = 0; i < N; ++i)
      ring_.data[i] = region.data[i] && (*ring_band)[i];
  const int nrings = cv::connectedComponents(ring_, ring_labels_, 8, CV_32S);
  double dt_sum = 0;
  for (int r = 0; r < R; ++r)
    for (int c = 0; c < C; ++c)
      if (region.data[r * C + c])
        dt_sum += dt_.at<float>(r + 1, c + 1);
  const double D = std::max(1.0, 4.0 * dt_sum / count - 2.0);
  res.diameter_cells = D;

  // Ends: the two ends of the longest geodesic path, then repeatedly the cell farthest from the
  // tree of paths found so far, while it is a branch (far enough) and not a bump.
  std::vector<int> ends;
  cellGeodesic(region, {first}, tree_dist_, nullptr, &heap_);
  int a = first;
  for (int i = 0; i < N; ++i)
    if (tree_dist_[i] < 1e29f && tree_dist_[i] > tree_dist_[a])
      a = i;
  end_dist_.resize(cfg.max_ends);
  end_parent_.resize(cfg.max_ends);
  cellGeodesic(region, {a}, end_dist_[0], &end_parent_[0], &heap_);
  int b = a;
  for (int i = 0; i < N; ++i)
    if (end_dist_[0][i] < 1e29f && end_dist_[0][i] > end_dist_[0][b])
      b = i;
  if (b == a)
    return res;
  ends = {a, b};
  std::vector<int> &tree = tree_;
  tree.clear();
  for (int v = b; v >= 0; v = end_parent_[0][v])
    tree.push_back(v);
  const double min_branch = std::max(3.0, cfg.min_branch_diameters * D);
  bool grow = false; // after the first run, only the new branch's cells are added as sources
  while (int(ends.size()) < cfg.max_ends) {
    cellGeodesic(region, tree, tree_dist_, &parent_, &heap_, grow);
    grow = true;
    int e = -1;
    for (int i = 0; i < N; ++i)
      if (tree_dist_[i] < 1e29f && (e < 0 || tree_dist_[i] > tree_dist_[e]))
        e = i;
    if (e < 0 || tree_dist_[e] < min_branch)
      break;
    ends.push_back(e);
    std::vector<int> path;
    for (int v = e; v >= 0 && tree_dist_[v] > 0; v = parent_[v])
      path.push_back(v);
    tree.swap(path); // the distances to the old tree are kept; the new sources are the branch
  }
  res.ends = int(ends.size());
  res.end_a = a, res.end_b = b;
  if (ends.size() <= 2)
    return res; // a plain tube

  for (size_t k = 1; k < ends.size(); ++k)
    cellGeodesic(region, {ends[k]}, end_dist_[k], &end_parent_[k], &heap_);

  const int *lab = ring_labels_.ptr<int>();
  int best_i = 0, best_j = 1, best_rings = -1;
  float best_len = -1;
  stamp_.assign(nrings, -1);
  int pair = 0;
  for (size_t i = 0; i < ends.size(); ++i)
    for (size_t j = i + 1; j < ends.size(); ++j, ++pair) {
      int on_path = 0;
      for (int v = ends[j]; v >= 0; v = end_parent_[i][v]) {
        const int vr = v / C, vc = v % C;
        // 8-neighbours too: a diagonal path can slip between the cells of a thin band.
        for (int dr = -1; dr <= 1; ++dr)
          for (int dc = -1; dc <= 1; ++dc) {
            const int rr = vr + dr, nc = vc + dc;
            const int l = rr >= 0 && nc >= 0 && rr < R && nc < C ? lab[rr * C + nc] : 0;
            if (l > 0 && stamp_[l] != pair)
              stamp_[l] = pair, ++on_path;
          }
      }
      const float len = end_dist_[i][ends[j]];
      if (on_path > best_rings || (on_path == best_rings && len > best_len))
        best_rings = on_path, best_len = len, best_i = int(i), best_j = int(j);
    }
  res.rings_crossed = best_rings;
  res.end_a = ends[best_i], res.end_b = ends[best_j];

  // Detour of each cell between the chosen ends; the cells of a branch are far off the path.
  // Remove the high-detour parts that reach a rejected end.
  cut_.create(R, C, CV_8U);
  cut_.setTo(0);
  const float lim = float(std::max(1.0, cfg.cut_diameters * D));
  for (int i = 0; i < N; ++i)
    if (region.data[i] && end_dist_[best_i][i] + end_dist_[best_j][i] - best_len > lim)
      cut_.data[i] = 1;
  const int ncut = cv::connectedComponents(cut_, cut_labels_, 8, CV_32S);
  const int *cl = cut_labels_.ptr<int>();
  stamp_.assign(ncut, 0);
  for (size_t k = 0; k < ends.size(); ++k)
    if (int(k) != best_i && int(k) != best_j && cl[ends[k]] > 0)
      stamp_[cl[ends[k]]] = 1;
  for (int i = 0; i < N; ++i)
    if (region.data[i] && stamp_[cl[i]]) {
      region.data[i] = 0;
      ++res.removed_cells;
    }
  // What stays connected to the arm's path.
  cv::connectedComponents(region, cut_labels_, 8, CV_32S);
  const int *kl = cut_labels_.ptr<int>();
  for (int i = 0; i < N; ++i)
    if (region.data[i] && kl[i] != kl[res.end_a]) {
      region.data[i] = 0;
      ++res.removed_cells;
    }
  return res;
}

int occluderCells(const cv::Mat &full_region, const cv::Mat &region, const cv::Mat &colour,
                  double diameter_cells, double min_separation, cv::Mat &occluded) {
  const int R = region.rows, C = region.cols, N = R * C;
  occluded.create(R, C, CV_8U);
  occluded.setTo(0);
  if (colour.rows != N || colour.cols < 3 || colour.type() != CV_32F)
    return 0;
  std::vector<int> removed;
  cv::Vec3d mb(0, 0, 0);
  for (int i = 0; i < N; ++i)
    if (full_region.data[i] && !region.data[i]) {
      removed.push_back(i);
      const float *f = colour.ptr<float>(i);
      mb += cv::Vec3d(f[0], f[1], f[2]);
    }
  if (removed.empty())
    return 0;
  mb *= 1.0 / removed.size();
  std::vector<float> d;
  cellGeodesic(full_region, removed, d);
  cv::Vec3d ma(0, 0, 0);
  int na = 0;
  for (int i = 0; i < N; ++i)
    if (region.data[i] && d[i] > diameter_cells) {
      const float *f = colour.ptr<float>(i);
      ma += cv::Vec3d(f[0], f[1], f[2]);
      ++na;
    }
  if (na == 0 || cv::norm(ma * (1.0 / na) - mb) < min_separation)
    return 0;
  ma *= 1.0 / na;
  auto shaftLike = [&](int i) {
    const float *f = colour.ptr<float>(i);
    const cv::Vec3d c(f[0], f[1], f[2]);
    return region.data[i] && cv::norm(c - mb) < cv::norm(c - ma);
  };
  // Grow from the branch into the kept region through shaft-like cells.
  std::vector<int> stack;
  for (int v : removed)
    stack.push_back(v);
  int n = 0;
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    const int vr = v / C, vc = v % C;
    for (int dr = -1; dr <= 1; ++dr)
      for (int dc = -1; dc <= 1; ++dc) {
        const int rr = vr + dr, cc = vc + dc;
        if (rr < 0 || cc < 0 || rr >= R || cc >= C)
          continue;
        const int u = rr * C + cc;
        if (!occluded.data[u] && shaftLike(u)) {
          occluded.data[u] = 1;
          ++n;
          stack.push_back(u);
        }
      }
  }
  return n;
}

} // namespace sf
