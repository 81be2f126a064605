#include "ring/ring_identity.h"

#include "common/image_border.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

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
  return distanceToImageBorder(p, d * (1.0 / l), w, h);
}

// Which end of the chain is the base (the base_side rule).
bool baseIsChainFront(const std::vector<IdentityItem> &items, const std::vector<int> &order,
                      bool use3d, const IdentityParams &p) {
  const int n = static_cast<int>(order.size());
  const IdentityItem &f = items[order.front()], &l = items[order.back()];
  switch (p.base_side) {
  case BaseSide::Auto: {
    if (n < 2)
      return true;
    const IdentityItem &f2 = items[order[1]], &l2 = items[order[n - 2]];
    if (p.tube_beyond) {
      // The tube continues past the base ring (mount, shaft) but not far past the tip ring.
      const int tf = p.tube_beyond(order.front(), f.px - f2.px);
      const int tl = p.tube_beyond(order.back(), l.px - l2.px);
      if (tf > 0 && tl <= 0)
        return true;
      if (tl > 0 && tf <= 0)
        return false;
    }
    if (p.width <= 0)
      return true;
    return borderDistanceAlong(f.px, f.px - f2.px, p.width, p.height) <=
           borderDistanceAlong(l.px, l.px - l2.px, p.width, p.height);
  }
  case BaseSide::Left:
    return f.px.x <= l.px.x;
  case BaseSide::Right:
    return f.px.x >= l.px.x;
  case BaseSide::Top:
    return f.px.y <= l.px.y;
  case BaseSide::Bottom:
    return f.px.y >= l.px.y;
  case BaseSide::Near:
    return use3d ? f.center[2] <= l.center[2] : f.size_px >= l.size_px;
  case BaseSide::Far:
    return use3d ? f.center[2] >= l.center[2] : f.size_px <= l.size_px;
  }
  return true;
}

// What lies one step of the chain beyond chain position pos (0 or n-1): Open (outside the
// image, too close to the border, or unknown), Empty (well inside the image, no ring detected
// and no green: the arm ends here) or Green (well inside, not detected, but green: a ring the
// detector missed). Needs two rings (the step); margins allow for foreshortening and bending.
enum class ChainEnd { Open, Empty, Green };

ChainEnd chainEndAt(const std::vector<IdentityItem> &items, const std::vector<int> &order,
                    const std::vector<int> &stepTo, int pos, const IdentityParams &p) {
  const int n = static_cast<int>(order.size());
  if (n < 2 || p.width <= 0 || p.height <= 0)
    return ChainEnd::Open;
  const int nb = pos == 0 ? 1 : n - 2;
  const int missing = stepTo[pos == 0 ? 1 : n - 1];
  const IdentityItem &e = items[order[pos]];
  const cv::Point2d step = (e.px - items[order[nb]].px) * (1.0 / std::max(1, missing));
  const cv::Point2d q = e.px + step;
  const double len = std::hypot(step.x, step.y);
  const double m = std::max(0.35 * len, e.size_px);
  if (!(q.x >= m && q.y >= m && q.x <= p.width - m && q.y <= p.height - m))
    return ChainEnd::Open;
  if (!p.green || p.green->empty())
    return ChainEnd::Empty;
  // The window around the next ring's place must not reach the end ring's own band.
  const double r = 0.4 * len;
  if (len - r * std::sqrt(2.0) < 0.6 * e.size_px)
    return ChainEnd::Open;
  const double s = std::max(1, p.green_step);
  const cv::Rect win(
      cv::Point(static_cast<int>((q.x - r) / s), static_cast<int>((q.y - r) / s)),
      cv::Point(static_cast<int>((q.x + r) / s) + 1, static_cast<int>((q.y + r) / s) + 1));
  const cv::Rect roi = win & cv::Rect(0, 0, p.green->cols, p.green->rows);
  if (roi.area() <= 0 || cv::countNonZero((*p.green)(roi)) == 0)
    return ChainEnd::Empty;
  // A missed ring shows as a green region, not as the isolated mask pixels that sensor noise
  // makes on the dark grey tube at the detector's low value threshold: one 8-connected region
  // must cover 1 % of the end ring's bounding square (a band seen nearly edge-on covers ~10 %).
  thread_local cv::Mat labels, stats, centroids;
  const int nl =
      cv::connectedComponentsWithStats((*p.green)(roi), labels, stats, centroids, 8, CV_32S);
  const double side = e.size_px / s;
  const int need = std::max(12, static_cast<int>(0.01 * side * side));
  for (int l = 1; l < nl; ++l)
    if (stats.at<int>(l, cv::CC_STAT_AREA) >= need)
      return ChainEnd::Green;
  return ChainEnd::Empty;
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
  spacing3d_ = 0;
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

double RingIdentity::branchEvidence(unsigned id) const {
  for (const auto &t : tracks_)
    if (t.id == id)
      return t.branch_evidence;
  return 0;
}

void RingIdentity::setBranchEvidence(unsigned id, double e) {
  for (auto &t : tracks_)
    if (t.id == id)
      t.branch_evidence = e;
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
      // Constant-velocity prediction for a track seen in the last frame; the gate stays below
      // half the track's distance to its neighbouring ring, so that a ring cannot take over
      // the track of a lost neighbour.
      const Track &tr = tracks_[t];
      const cv::Point2d pred = tr.missed == 1 ? tr.px + tr.vel : tr.px;
      const double d = cv::norm(items[i].px - pred);
      const double gate = std::min(std::max(p.gate_px, 0.5 * items[i].size_px) *
                                       std::min(tr.missed, 4), // unseen tracks drift
                                   0.45 * tr.neighbour_px);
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
  if (n >= 2) {
    std::vector<double> gaps;
    for (int k = 1; k < n; ++k)
      gaps.push_back(dist(items[order[k - 1]], items[order[k]], use3d));
    // The usual spacing: the 3-D spacing of neighbouring numbered rings seen before, else the
    // shortest step of a chain of three or more.
    double med = 0;
    if (use3d && spacing3d_ > 0)
      med = spacing3d_;
    else if (n >= 3)
      med = *std::min_element(gaps.begin(), gaps.end());
    for (int k = 1; k < n; ++k)
      if (med > 0 && gaps[k - 1] > 1.6 * med)
        stepTo[k] = std::max(1, static_cast<int>(std::lround(gaps[k - 1] / med)));
  }
  std::vector<int> offset(n, 0); // cumulative chain offset of chain position k
  for (int k = 1; k < n; ++k)
    offset[k] = offset[k - 1] + stepTo[k];

  int dir = 0, anchorPos = -1, anchorIdx = -1;
  std::vector<bool> conflict(n, false);     // a track's number the chain contradicts
  std::vector<std::pair<int, int>> matched; // (chain pos, index) of tracks that have a number
  for (int k = 0; k < n; ++k)
    if (trackOf[order[k]] >= 0 && tracks_[trackOf[order[k]]].index >= 0)
      matched.push_back({k, tracks_[trackOf[order[k]]].index});
  if (matched.size() >= 2) {
    // The tracks' numbers must agree with the chain (order and counted gaps). Take the anchor
    // and direction most of them agree with; the others lose their number for this frame.
    // A reading is index(k) = base + d * offset[k]; each matched track proposes one per d.
    int bestAgree = 0, bestDir = 0, bestA = -1;
    bool tie = false;
    for (size_t a = 0; a < matched.size(); ++a)
      for (int d : {1, -1}) {
        const int base = matched[a].second - d * offset[matched[a].first];
        int agree = 0;
        for (const auto &m : matched)
          agree += m.second == base + d * offset[m.first];
        if (agree > bestAgree) {
          bestAgree = agree;
          bestDir = d;
          bestA = static_cast<int>(a);
          tie = false;
        } else if (agree == bestAgree &&
                   (d != bestDir ||
                    base != matched[bestA].second - bestDir * offset[matched[bestA].first])) {
          tie = true; // a different reading explains as many tracks
        }
      }
    if (bestAgree >= 2 && !tie) {
      dir = bestDir;
      anchorPos = matched[bestA].first;
      anchorIdx = matched[bestA].second;
      for (const auto &m : matched)
        if (m.second != anchorIdx + dir * (offset[m.first] - offset[anchorPos]))
          conflict[order[m.first]] = true;
    } else {
      for (const auto &m : matched)
        conflict[order[m.first]] = true; // no consistent reading of the tracks
    }
  } else if (!matched.empty()) {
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
        if (t.index >= 0 && (t.index == anchorIdx + 1 || t.index == anchorIdx - 1)) {
          const double d = cv::norm(items[order[k]].px - t.px);
          if (d < best) {
            best = d;
            dir = (t.index == anchorIdx + 1) ? s : -s;
          }
        }
      }
  }
  if (dir == 0) {
    const bool frontIsBase = baseIsChainFront(items, order, use3d, p);
    dir = frontIsBase ? 1 : -1;
    if (anchorPos < 0) {
      // No numbered track: the chain's place on the arm must be pinned by the geometry.
      const int span = offset[n - 1] + 1;
      const int basePos = frontIsBase ? 0 : n - 1, tipPos = frontIsBase ? n - 1 : 0;
      const ChainEnd baseEnd = chainEndAt(items, order, stepTo, basePos, p);
      const ChainEnd tipEnd = chainEndAt(items, order, stepTo, tipPos, p);
      // Rings the detector missed just beyond the ends count into the span.
      const int extraBase = baseEnd == ChainEnd::Green, extraTip = tipEnd == ChainEnd::Green;
      const int known = span + extraBase + extraTip;
      if (p.expected > 0 && known > p.expected) {
        // More rings than the arm has: something is not a ring of the arm.
      } else if (p.expected > 0 && known == p.expected) {
        anchorPos = basePos; // every ring accounted for
        anchorIdx = extraBase;
      } else if (baseEnd == ChainEnd::Empty && tipEnd != ChainEnd::Empty) {
        anchorPos = basePos;
        anchorIdx = 0;
      } else if (p.expected > 0 && tipEnd == ChainEnd::Empty && baseEnd != ChainEnd::Empty) {
        anchorPos = tipPos;
        anchorIdx = p.expected - 1; // the tip end is the last ring
      }
      // Else (neither end seen, or both seen with rings missing in between): ambiguous.
    }
  }
  for (int k = 0; k < n; ++k) {
    IdentityItem &it = items[order[k]];
    if (conflict[order[k]])
      it.index = -1;
    else if (trackOf[order[k]] >= 0 && tracks_[trackOf[order[k]]].index >= 0)
      it.index = tracks_[trackOf[order[k]]].index;
    else if (anchorPos >= 0)
      it.index = anchorIdx + dir * (offset[k] - offset[anchorPos]);
    else
      it.index = -1;
  }
  // Duplicates or negative numbers mean the geometry does not allow a safe number.
  for (int i = 0; i < n; ++i) {
    if (items[i].index < 0 || (p.expected > 0 && items[i].index >= p.expected)) {
      items[i].index = -1;
      continue;
    }
    for (int j = 0; j < i; ++j)
      if (items[j].index >= 0 && items[j].index == items[i].index) {
        const bool ti = trackOf[i] >= 0 && tracks_[trackOf[i]].index >= 0;
        const bool tj = trackOf[j] >= 0 && tracks_[trackOf[j]].index >= 0;
        if (!ti)
          items[i].index = -1;
        if (!tj)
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
    double sep = std::numeric_limits<double>::infinity();
    for (int j = 0; j < n; ++j)
      if (j != i)
        sep = std::min(sep, cv::norm(items[j].px - it.px));
    Track &tr = tracks_[t];
    tr.vel = tr.missed == 1 ? it.px - tr.px : cv::Point2d(0, 0);
    if (n > 1)
      tr.neighbour_px = sep;
    tr.index = it.index;
    tr.px = it.px;
    tracks_[t].missed = 0;
    it.track_id = tracks_[t].id;
  }
  // 4. The 3-D spacing of neighbouring rings (numbers one apart), for counting missing rings.
  if (use3d)
    for (int k = 1; k < n; ++k) {
      const IdentityItem &a = items[order[k - 1]], &b = items[order[k]];
      if (a.index >= 0 && b.index >= 0 && std::abs(a.index - b.index) == 1) {
        const double d = cv::norm(a.center - b.center);
        spacing3d_ = spacing3d_ > 0 ? 0.8 * spacing3d_ + 0.2 * d : d;
      }
    }
  tracks_.erase(std::remove_if(tracks_.begin(), tracks_.end(),
                               [&](const Track &t) { return t.missed > p.max_missed; }),
                tracks_.end());
}

} // namespace ring
} // namespace sf
