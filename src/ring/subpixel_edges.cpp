#include "ring/subpixel_edges.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>

namespace sf {
namespace ring {

float sampleBilinear(const cv::Mat &img, double x, double y) {
  // Edge-based coordinates: the centre of pixel (i, j) is (i + 0.5, j + 0.5).
  double fx = std::clamp(x - 0.5, 0.0, double(img.cols - 1));
  double fy = std::clamp(y - 0.5, 0.0, double(img.rows - 1));
  const int x0 = std::min(static_cast<int>(fx), img.cols - 2 < 0 ? 0 : img.cols - 2);
  const int y0 = std::min(static_cast<int>(fy), img.rows - 2 < 0 ? 0 : img.rows - 2);
  const int x1 = std::min(x0 + 1, img.cols - 1), y1 = std::min(y0 + 1, img.rows - 1);
  const double ax = fx - x0, ay = fy - y0;
  const float *r0 = img.ptr<float>(y0), *r1 = img.ptr<float>(y1);
  return static_cast<float>((1 - ay) * ((1 - ax) * r0[x0] + ax * r0[x1]) +
                            ay * ((1 - ax) * r1[x0] + ax * r1[x1]));
}

void undistortEdgePixels(const CameraModel &cam, std::vector<cv::Point2d> &pts) {
  if (!cam.valid || !cam.hasDistortion() || pts.empty())
    return;
  std::vector<cv::Point2d> shifted(pts.size()), und;
  for (size_t i = 0; i < pts.size(); ++i)
    shifted[i] = pts[i] - cv::Point2d(0.5, 0.5);
  const cv::Mat K(cam.K());
  cv::undistortPoints(shifted, und, K, cam.distCoeffs(), cv::noArray(), K,
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 40, 1e-9));
  for (size_t i = 0; i < pts.size(); ++i)
    pts[i] = und[i] + cv::Point2d(0.5, 0.5);
}

bool refineEdgePoint(const cv::Mat &G, cv::Point2d q, cv::Point2d dir, const EdgeSearchParams &p,
                     cv::Point2d &out) {
  // Prefer the local gradient direction; keep the predicted one when the gradient is weak or
  // points the other way (e.g. inside a highlight).
  const double gx = sampleBilinear(G, q.x + 1, q.y) - sampleBilinear(G, q.x - 1, q.y);
  const double gy = sampleBilinear(G, q.x, q.y + 1) - sampleBilinear(G, q.x, q.y - 1);
  const double gn = std::hypot(gx, gy);
  if (gn > 0.5 * p.min_contrast / p.half_window) {
    const cv::Point2d g(gx / gn, gy / gn);
    if (g.dot(dir) > 0.5)
      dir = g;
  }
  const int m = static_cast<int>(std::ceil(p.half_window / p.step));
  const int count = std::min(2 * m + 1, 255);
  const int mid = count / 2;
  float prof[256];
  // Two passes: the second re-centres the profile on the first crossing, so that both plateaus
  // (band and background) lie inside the window and the mid-level is unbiased.
  cv::Point2d c = q;
  double moved = 0;
  for (int pass = 0; pass < 2; ++pass) {
    float lo = 1e30f, hi = -1e30f;
    for (int k = 0; k < count; ++k) {
      const double t = (k - mid) * p.step;
      prof[k] = sampleBilinear(G, c.x + t * dir.x, c.y + t * dir.y);
      lo = std::min(lo, prof[k]);
      hi = std::max(hi, prof[k]);
    }
    if (hi - lo < p.min_contrast || hi < p.min_band_level)
      return false;
    const float level = 0.5f * (lo + hi);
    double best = 1e9;
    for (int k = 0; k + 1 < count; ++k) {
      if (prof[k] < level && prof[k + 1] >= level) {
        const double t = (k - mid + (level - prof[k]) / (prof[k + 1] - prof[k])) * p.step;
        if (std::abs(t) < std::abs(best))
          best = t;
      }
    }
    if (std::abs(best) > p.half_window - p.step)
      return false;
    c += best * dir;
    moved += best;
  }
  if (std::abs(moved) > p.half_window)
    return false;
  out = c;
  return true;
}

int subpixelEdgesAlongEllipse(const cv::Mat &G, cv::Point origin, const Ellipse &e, double phi0,
                              double phi1, const CameraModel *cam, const EdgeSearchParams &p,
                              std::vector<cv::Point2d> &out, std::vector<double> *out_phase,
                              int *inside_votes) {
  if (G.empty() || !e.valid() || !(phi1 > phi0))
    return 0;
  const bool distort = cam && cam->valid && cam->hasDistortion();
  // Phase step for ~spacing px of arc (the arc speed is at least b).
  const double circumference =
      CV_PI * (3 * (e.a + e.b) - std::sqrt((3 * e.a + e.b) * (e.a + 3 * e.b)));
  const int n = std::clamp(
      static_cast<int>((phi1 - phi0) / (2 * CV_PI) * circumference / p.spacing), 1, 20000);
  std::vector<cv::Point2d> found;
  std::vector<double> phs;
  found.reserve(n);
  for (int i = 0; i < n; ++i) {
    const double phi = phi0 + (phi1 - phi0) * (i + 0.5) / n;
    cv::Point2d pu = e.point(phi), nu = e.normal(phi);
    cv::Point2d pd = pu, dir = nu;
    if (distort) {
      const double x = (pu.x - 0.5 - cam->cx) / cam->fx, y = (pu.y - 0.5 - cam->cy) / cam->fy;
      const double x2 = (pu.x + nu.x - 0.5 - cam->cx) / cam->fx,
                   y2 = (pu.y + nu.y - 0.5 - cam->cy) / cam->fy;
      const cv::Point2d d1 = cam->distort({x, y}), d2 = cam->distort({x2, y2});
      pd = {cam->fx * d1.x + cam->cx + 0.5, cam->fy * d1.y + cam->cy + 0.5};
      const cv::Point2d pd2(cam->fx * d2.x + cam->cx + 0.5, cam->fy * d2.y + cam->cy + 0.5);
      dir = pd2 - pd;
      dir *= 1.0 / std::max(1e-9, std::hypot(dir.x, dir.y));
    }
    const cv::Point2d local(pd.x - origin.x, pd.y - origin.y);
    if (local.x < 1 || local.y < 1 || local.x > G.cols - 1 || local.y > G.rows - 1)
      continue;
    // The band may lie on either side of the edge: search from the background into the band,
    // i.e. up the greenness gradient; the sign is decided by the profile itself.
    cv::Point2d r;
    const double gx = sampleBilinear(G, local.x + dir.x, local.y + dir.y) -
                      sampleBilinear(G, local.x - dir.x, local.y - dir.y);
    const cv::Point2d d = gx >= 0 ? dir : -dir;
    if (!refineEdgePoint(G, local, d, p, r))
      continue;
    found.emplace_back(r.x + origin.x, r.y + origin.y);
    if (inside_votes && gx < 0)
      ++*inside_votes;
    phs.push_back(phi);
  }
  if (distort)
    undistortEdgePixels(*cam, found);
  for (size_t i = 0; i < found.size(); ++i) {
    out.push_back(found[i]);
    if (out_phase)
      out_phase->push_back(phs[i]);
  }
  return static_cast<int>(found.size());
}

} // namespace ring
} // namespace sf
