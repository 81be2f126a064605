#include "ring/band_contours.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace sf {
namespace ring {

namespace {

// Copies contour[from .. to] (cyclic, inclusive) into out, dropping points closer than trim to
// either end point.
void cyclicRange(const std::vector<cv::Point2d> &c, int from, int to, double trim,
                 std::vector<cv::Point2d> &out) {
  out.clear();
  const int n = static_cast<int>(c.size());
  const cv::Point2d a = c[from], b = c[to];
  const int len = ((to - from) % n + n) % n;
  for (int k = 0; k <= len; ++k) {
    const cv::Point2d &p = c[(from + k) % n];
    if (cv::norm(p - a) < trim || cv::norm(p - b) < trim)
      continue;
    out.push_back(p);
  }
}

} // namespace

bool splitConvexConcave(const std::vector<cv::Point2d> &contour, double trim_convex,
                        double trim_concave, std::vector<cv::Point2d> &convex,
                        std::vector<cv::Point2d> &concave) {
  convex.clear();
  concave.clear();
  const int n = static_cast<int>(contour.size());
  if (n < 8)
    return false;
  std::vector<cv::Point2f> pf(n);
  for (int i = 0; i < n; ++i)
    pf[i] = cv::Point2f(static_cast<float>(contour[i].x), static_cast<float>(contour[i].y));
  std::vector<int> hull;
  cv::convexHull(pf, hull, false, false);
  // The band's tips: the two contour points farthest apart (they are hull vertices). For the
  // visible part of a ring (at most half of it, a crescent or a near-straight strip) the two
  // contour runs between the tips are the band's two edges; a deepest-convexity-defect split
  // picks the wrong side when a highlight notches a near-straight band.
  int ta = -1, tb = -1;
  double best = -1;
  for (size_t i = 0; i < hull.size(); ++i)
    for (size_t j = i + 1; j < hull.size(); ++j) {
      const double d = cv::norm(contour[hull[i]] - contour[hull[j]]);
      if (d > best) {
        best = d;
        ta = hull[i];
        tb = hull[j];
      }
    }
  if (ta < 0 || best < 2.0)
    return false;
  std::vector<cv::Point2d> p1, p2;
  cyclicRange(contour, ta, tb, 0.0, p1);
  cyclicRange(contour, tb, ta, 0.0, p2);
  // The convex (outer) run bulges farther from the chord between the tips.
  const cv::Point2d A = contour[ta], d = contour[tb] - contour[ta];
  auto bulge = [&](const std::vector<cv::Point2d> &run) {
    double s = 0;
    for (const auto &p : run)
      s += std::abs(d.x * (p.y - A.y) - d.y * (p.x - A.x)) / best;
    return run.empty() ? 0.0 : s / run.size();
  };
  const bool firstConvex = bulge(p1) >= bulge(p2);
  const std::vector<cv::Point2d> &cv_ = firstConvex ? p1 : p2, &cc = firstConvex ? p2 : p1;
  // Each run starts or ends with a short side of the band (its silhouette or a highlight cut):
  // trim both ends.
  const double trim = std::max(trim_convex, trim_concave);
  for (const auto &p : cv_)
    if (cv::norm(p - cv_.front()) >= trim && cv::norm(p - cv_.back()) >= trim)
      convex.push_back(p);
  for (const auto &p : cc)
    if (cv::norm(p - cc.front()) >= trim && cv::norm(p - cc.back()) >= trim)
      concave.push_back(p);
  return convex.size() >= 5 || concave.size() >= 5;
}

void findBandCandidates(const cv::Mat &mask, int step, cv::Point offset, const BandRules &rules,
                        std::vector<BandCandidate> &out, BandRejects *rejects) {
  out.clear();
  if (mask.empty())
    return;
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Vec4i> hier;
  cv::findContours(mask, contours, hier, cv::RETR_CCOMP, cv::CHAIN_APPROX_NONE);
  const double s = step, s2 = s * s;
  auto toFull = [&](const std::vector<cv::Point> &c, std::vector<cv::Point2d> &o) {
    o.resize(c.size());
    for (size_t i = 0; i < c.size(); ++i)
      o[i] = cv::Point2d(offset.x + c[i].x * s + 0.5, offset.y + c[i].y * s + 0.5);
  };
  for (size_t i = 0; i < contours.size(); ++i) {
    if (hier[i][3] >= 0)
      continue; // holes are handled with their parent
    const auto &c = contours[i];
    double area = std::abs(cv::contourArea(c)) + c.size() * 0.5; // + half the boundary pixels
    double perim = cv::arcLength(c, true);
    int bigHole = -1;
    double bigHoleArea = 0;
    for (int ch = hier[i][2]; ch >= 0; ch = hier[ch][0]) {
      const double ha = std::abs(cv::contourArea(contours[ch]));
      area -= ha;
      perim += cv::arcLength(contours[ch], true);
      if (ha > bigHoleArea) {
        bigHoleArea = ha;
        bigHole = ch;
      }
    }
    area *= s2;
    perim = std::max(perim * s, 1.0);
    if (area < rules.min_area) {
      if (rejects)
        rejects->area++;
      continue;
    }
    const cv::RotatedRect rr = cv::minAreaRect(c);
    const double size = std::max(rr.size.width, rr.size.height) * s + s;
    if (size < rules.min_size || size > rules.max_size) {
      if (rejects)
        rejects->size++;
      continue;
    }
    const double t = 2.0 * area / perim, L = perim / 2.0;
    if (t < rules.min_thickness || t > rules.max_thickness) {
      if (rejects)
        rejects->thickness++;
      continue;
    }
    const double longSide = std::max(rr.size.width, rr.size.height) * s;
    if (longSide * longSide / area < rules.min_elongation) {
      if (rejects)
        rejects->elongation++;
      continue;
    }
    BandCandidate bc;
    const cv::Rect br = cv::boundingRect(c);
    bc.bbox =
        cv::Rect(offset.x + br.x * step, offset.y + br.y * step, br.width * step, br.height * step);
    bc.area = area;
    bc.length = L;
    bc.thickness = t;
    std::vector<cv::Point2d> full;
    toFull(c, full);
    const double holeSize = bigHole >= 0 ? std::sqrt(bigHoleArea) * s : 0.0;
    // The inner edge of a fully visible band is nearly as large as the outer one (the detector
    // pairs edges within 0.6x in size); a smaller hole is a gap in the mask of a dark or
    // highlighted band (a crescent seen end-on, at its shaded far end), and the region is split
    // into its two edge runs like any band without a hole.
    const cv::Rect hb = bigHole >= 0 ? cv::boundingRect(contours[bigHole]) : cv::Rect();
    if (bigHole >= 0 && holeSize * 2 >= rules.min_size * 0.5 && contours[bigHole].size() >= 8 &&
        std::max(hb.width, hb.height) >= 0.5 * std::max(br.width, br.height)) {
      // A fully visible band: outer and inner boundary are the two edges, both closed.
      bc.edge[0] = full;
      toFull(contours[bigHole], bc.edge[1]);
      bc.closed[0] = bc.closed[1] = true;
      bc.convex[0] = true;
      bc.convex[1] = false;
    } else {
      const double trim_cvx = 2.0 * s, trim_ccv = 2.0 * s; // RANSAC drops the short sides
      if (!splitConvexConcave(full, trim_cvx, trim_ccv, bc.edge[0], bc.edge[1]))
        continue;
    }
    out.push_back(std::move(bc));
  }
}

} // namespace ring
} // namespace sf
