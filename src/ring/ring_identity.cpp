#include "ring/ring_identity.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sf {
namespace ring {

namespace {

double dist(const IdentityItem &a, const IdentityItem &b, bool use3d) {
  return use3d ? cv::norm(a.center - b.center) : cv::norm(a.px - b.px);
}

// Distance from p along direction d (away from the chain) to the image border: the arm enters
// the image at its base, so the base end of the chain points at a nearby border.
double borderDistanceAlong(const cv::Point2d &p, cv::Point2d d, int w, int h) {
  const double l = std::hypot(d.x, d.y);
  if (l < 1e-9)
    return std::min(std::min(p.x, w - p.x), std::min(p.y, h - p.y));
  d *= 1.0 / l;
  double t = 1e18;
  if (d.x > 1e-9)
    t = std::min(t, (w - p.x) / d.x);
  if (d.x < -1e-9)
    t = std::min(t, -p.x / d.x);
  if (d.y > 1e-9)
    t = std::min(t, (h - p.y) / d.y);
  if (d.y < -1e-9)
    t = std::min(t, -p.y / d.y);
  return std::max(0.0, t);
}

} // namespace

std::vector<int> chainOrder(const std::vector<IdentityItem> &items) {
  const int n = static_cast<int>(items.size());
  std::vector<int> order;
  if (n == 0)
    return order;
  bool use3d = true;
  for (const auto &it : items)
    use3d = use3d && it.has3d;
  cv::Vec3d c3(0, 0, 0);
  cv::Point2d c2(0, 0);
  for (const auto &it : items) {
    c3 += it.center;
    c2 += it.px;
  }
  c3 *= 1.0 / n;
  c2 *= 1.0 / n;
  int start = 0;
  double far = -1;
  for (int i = 0; i < n; ++i) {
    const double d = use3d ? cv::norm(items[i].center - c3) : cv::norm(items[i].px - c2);
    if (d > far) {
      far = d;
      start = i;
    }
  }
  std::vector<bool> used(n, false);
  order.push_back(start);
  used[start] = true;
  for (int k = 1; k < n; ++k) {
    const int cur = order.back();
    int best = -1;
    double bd = std::numeric_limits<double>::max();
    for (int i = 0; i < n; ++i)
      if (!used[i] && dist(items[cur], items[i], use3d) < bd) {
        bd = dist(items[cur], items[i], use3d);
        best = i;
      }
    used[best] = true;
    order.push_back(best);
  }
  return order;
}

void RingIdentity::reset() {
  tracks_.clear();
  next_id_ = 1;
}

bool RingIdentity::previousNormal(unsigned id, cv::Vec3d &n) const {
  for (const auto &t : tracks_)
    if (t.id == id && t.has_normal) {
      n = t.normal;
      return true;
    }
  return false;
}

void RingIdentity::setNormal(unsigned id, const cv::Vec3d &n) {
  for (auto &t : tracks_)
    if (t.id == id) {
      t.normal = n;
      t.has_normal = true;
    }
}

void RingIdentity::assign(std::vector<IdentityItem> &items, const IdentityParams &p) {
  const int n = static_cast<int>(items.size());
  for (auto &t : tracks_)
    t.missed++;
  if (n == 0) {
    tracks_.erase(std::remove_if(tracks_.begin(), tracks_.end(),
                                 [&](const Track &t) { return t.missed > p.max_missed; }),
                  tracks_.end());
    return;
  }
  const std::vector<int> order = chainOrder(items);
  for (int k = 0; k < n; ++k)
    items[order[k]].chain_pos = k;
  bool use3d = true;
  for (const auto &it : items)
    use3d = use3d && it.has3d;

  // 1. Match to tracks, closest pairs first.
  std::vector<int> trackOf(n, -1);
  std::vector<bool> trackUsed(tracks_.size(), false);
  struct Pair {
    double d;
    int i, t;
  };
  std::vector<Pair> pairs;
  for (int i = 0; i < n; ++i)
    for (size_t t = 0; t < tracks_.size(); ++t) {
      const double d = cv::norm(items[i].px - tracks_[t].px);
      const double gate = std::max(p.gate_px, 0.5 * items[i].size_px);
      if (d < gate)
        pairs.push_back({d, i, static_cast<int>(t)});
    }
  std::sort(pairs.begin(), pairs.end(), [](const Pair &a, const Pair &b) { return a.d < b.d; });
  for (const auto &pr : pairs)
    if (trackOf[pr.i] < 0 && !trackUsed[pr.t]) {
      trackOf[pr.i] = pr.t;
      trackUsed[pr.t] = true;
    }

  // 2. Number along the chain. Steps between consecutive chain items count the missing rings.
  std::vector<int> stepTo(n, 1); // stepTo[k]: index increment from chain item k-1 to k
  if (n >= 3) {
    std::vector<double> gaps;
    for (int k = 1; k < n; ++k)
      gaps.push_back(dist(items[order[k - 1]], items[order[k]], use3d));
    std::vector<double> sorted(gaps);
    std::sort(sorted.begin(), sorted.end());
    const double med = sorted.front(); // the usual spacing: the shortest step
    for (int k = 1; k < n; ++k)
      if (med > 0 && gaps[k - 1] > 1.6 * med)
        stepTo[k] = std::max(1, static_cast<int>(std::lround(gaps[k - 1] / med)));
  }
  std::vector<int> offset(n, 0); // cumulative chain offset of chain position k
  for (int k = 1; k < n; ++k)
    offset[k] = offset[k - 1] + stepTo[k];

  int dir = 0, anchorPos = -1, anchorIdx = -1;
  std::vector<std::pair<int, int>> matched; // (chain pos, index)
  for (int k = 0; k < n; ++k)
    if (trackOf[order[k]] >= 0)
      matched.push_back({k, tracks_[trackOf[order[k]]].index});
  if (matched.size() >= 2) {
    const auto &a = matched.front(), &b = matched.back();
    if (b.second != a.second)
      dir = b.second > a.second ? 1 : -1;
  }
  if (!matched.empty()) {
    anchorPos = matched.front().first;
    anchorIdx = matched.front().second;
  }
  if (dir == 0 && anchorPos >= 0 && n > 1) {
    // One match: which chain neighbour sits where the previous frame's index+1 ring was?
    double best = std::numeric_limits<double>::max();
    for (const auto &t : tracks_)
      for (int s : {-1, 1}) {
        const int k = anchorPos + s;
        if (k < 0 || k >= n || trackOf[order[k]] >= 0)
          continue;
        if (t.index == anchorIdx + 1 || t.index == anchorIdx - 1) {
          const double d = cv::norm(items[order[k]].px - t.px);
          if (d < best) {
            best = d;
            dir = (t.index == anchorIdx + 1) ? s : -s;
          }
        }
      }
  }
  if (dir == 0) {
    // Base rule: which end of the chain is the base?
    const IdentityItem &f = items[order.front()], &l = items[order.back()];
    bool frontIsBase = true;
    switch (p.base_side) {
    case BaseSide::Auto:
      if (p.width <= 0 || n < 2) {
        frontIsBase = true;
      } else {
        const IdentityItem &f2 = items[order[1]], &l2 = items[order[n - 2]];
        frontIsBase = borderDistanceAlong(f.px, f.px - f2.px, p.width, p.height) <=
                      borderDistanceAlong(l.px, l.px - l2.px, p.width, p.height);
      }
      break;
    case BaseSide::Left:
      frontIsBase = f.px.x <= l.px.x;
      break;
    case BaseSide::Right:
      frontIsBase = f.px.x >= l.px.x;
      break;
    case BaseSide::Top:
      frontIsBase = f.px.y <= l.px.y;
      break;
    case BaseSide::Bottom:
      frontIsBase = f.px.y >= l.px.y;
      break;
    case BaseSide::Near:
      frontIsBase = use3d ? f.center[2] <= l.center[2] : f.size_px >= l.size_px;
      break;
    case BaseSide::Far:
      frontIsBase = use3d ? f.center[2] >= l.center[2] : f.size_px <= l.size_px;
      break;
    }
    dir = frontIsBase ? 1 : -1;
    if (anchorPos < 0) {
      anchorPos = frontIsBase ? 0 : n - 1;
      anchorIdx = 0;
    }
  }
  for (int k = 0; k < n; ++k) {
    IdentityItem &it = items[order[k]];
    if (trackOf[order[k]] >= 0) {
      it.index = tracks_[trackOf[order[k]]].index;
    } else {
      it.index = anchorIdx + dir * (offset[k] - offset[anchorPos]);
    }
  }
  // Duplicates or negative numbers mean the geometry does not allow a safe number.
  for (int i = 0; i < n; ++i) {
    if (items[i].index < 0 || (p.expected > 0 && items[i].index >= p.expected)) {
      items[i].index = -1;
      continue;
    }
    for (int j = 0; j < i; ++j)
      if (items[j].index == items[i].index) {
        if (trackOf[i] < 0)
          items[i].index = -1;
        else if (trackOf[j] < 0)
          items[j].index = -1;
      }
  }

  // 3. Update the tracks.
  for (int i = 0; i < n; ++i) {
    IdentityItem &it = items[i];
    int t = trackOf[i];
    if (t < 0 && it.index >= 0) {
      // A ring found again: an unmatched track with the same number keeps its id.
      for (size_t k = 0; k < tracks_.size(); ++k)
        if (!trackUsed[k] && tracks_[k].index == it.index) {
          t = static_cast<int>(k);
          trackUsed[k] = true;
          break;
        }
    }
    if (t < 0) {
      Track nt;
      nt.id = next_id_++;
      nt.index = it.index;
      nt.px = it.px;
      tracks_.push_back(nt);
      trackUsed.push_back(true);
      t = static_cast<int>(tracks_.size()) - 1;
    }
    tracks_[t].index = it.index;
    tracks_[t].px = it.px;
    tracks_[t].missed = 0;
    it.track_id = tracks_[t].id;
  }
  tracks_.erase(std::remove_if(tracks_.begin(), tracks_.end(),
                               [&](const Track &t) { return t.missed > p.max_missed; }),
                tracks_.end());
}

} // namespace ring
} // namespace sf
