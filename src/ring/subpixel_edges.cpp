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

namespace {

// Least-squares line through prof[k0..k1] (sample k at (k - mid) * step px), read at t px.
double lineAt(const float *prof, int k0, int k1, int mid, double step, double t) {
  double s0 = 0, s1 = 0, s2 = 0, sv = 0, stv = 0;
  for (int k = k0; k <= k1; ++k) {
    const double x = (k - mid) * step;
    s0 += 1;
    s1 += x;
    s2 += x * x;
    sv += prof[k];
    stv += x * prof[k];
  }
  const double det = s0 * s2 - s1 * s1;
  if (!(std::abs(det) > 1e-12))
    return sv / std::max(1.0, s0);
  const double slope = (s0 * stv - s1 * sv) / det;
  return (sv - slope * s1) / s0 + slope * t;
}

// Nearest crossing of `level` (rising, k -> k + 1) to the centre, in px; 1e9 when none.
double nearestCrossing(const float *prof, int count, int mid, double step, double level) {
  double best = 1e9;
  for (int k = 0; k + 1 < count; ++k) {
    if (prof[k] < level && prof[k + 1] >= level) {
      const double t = (k - mid + (level - prof[k]) / (prof[k + 1] - prof[k])) * step;
      if (std::abs(t) < std::abs(best))
        best = t;
    }
  }
  return best;
}

} // namespace

bool refineEdgePoint(const cv::Mat &G, cv::Point2d q, cv::Point2d dir, const EdgeSearchParams &p,
                     cv::Point2d &out, double *slope_shift, cv::Point2d *out_dir) {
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
    // First pass: halfway between the darkest and greenest sample. Second pass (centred on the
    // first crossing): the levels of the two plateaus next to the crossing (not the extremes,
    // so that a highlight's peak farther inside the band does not pull the level up).
    double best, shift = 0;
    const int off = std::min(mid, static_cast<int>(std::lround(2.0 / p.step)));
    const int k_in = std::min(mid, static_cast<int>(std::lround(p.plateau_from / p.step)));
    const int k_out = std::min(mid, static_cast<int>(std::lround(p.plateau_to / p.step)));
    if (pass == 0) {
      best = nearestCrossing(prof, count, mid, p.step, 0.5 * (lo + hi));
    } else {
      best = nearestCrossing(prof, count, mid, p.step, 0.5 * (prof[mid - off] + prof[mid + off]));
      if (p.sloped_plateaus && k_out - k_in >= 2 && std::abs(best) < 1e8) {
        // A blurred step between two sloped plateaus L(t) (t < 0) and H(t) (t > 0) crosses
        // (L(-2m) + H(2m)) / 2 at the edge, m = E[u | u > 0] of the blur kernel: exact to
        // first order in the slopes, where flat levels read 2 px away are off by (1 - m) x
        // the slope difference. (sigma / sqrt(2 pi) for a Gaussian gives 2m ~ 0.7 px; the
        // bilinear samples of the detector's sigma 0.8 measure 0.5 px, test_subpixel_edges.)
        double t = best;
        for (int it = 0; it < 2 && std::abs(t) < 1e8; ++it) {
          const double level =
              0.5 * (lineAt(prof, mid - k_out, mid - k_in, mid, p.step, t - p.level_offset) +
                     lineAt(prof, mid + k_in, mid + k_out, mid, p.step, t + p.level_offset));
          t = nearestCrossing(prof, count, mid, p.step, level);
        }
        if (std::abs(t) <= p.half_window - p.step)
          shift = t - best;
      }
    }
    if (std::abs(best) > p.half_window - p.step)
      return false;
    c += best * dir;
    moved += best;
    if (pass == 1) {
      // The caller may smooth the shifts along the edge (the slopes are noisy per point, the
      // shading varies slowly along it); otherwise apply it here.
      if (slope_shift)
        *slope_shift = shift;
      else
        c += shift * dir;
    }
  }
  if (std::abs(moved) > p.half_window)
    return false;
  out = c;
  if (out_dir)
    *out_dir = dir;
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
  // Scratch of the slope shifts (per thread: the detector may run in several elements).
  thread_local std::vector<double> shifts, smooth;
  thread_local std::vector<cv::Point2d> dirs;
  shifts.clear();
  dirs.clear();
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
    double shift = 0;
    cv::Point2d rd;
    if (!refineEdgePoint(G, local, d, p, r, &shift, &rd))
      continue;
    found.emplace_back(r.x + origin.x, r.y + origin.y);
    shifts.push_back(shift);
    dirs.push_back(rd);
    if (inside_votes && gx < 0)
      ++*inside_votes;
    phs.push_back(phi);
  }
  // The plateau-slope shifts, averaged over +-shift_smoothing neighbours along the edge.
  const int ns = static_cast<int>(found.size()), hw = std::max(0, p.shift_smoothing);
  smooth.assign(ns, 0.0);
  double run = 0;
  int lo = 0, hi = -1;
  for (int i = 0; i < ns; ++i) {
    while (hi < std::min(ns - 1, i + hw))
      run += shifts[++hi];
    while (lo < i - hw)
      run -= shifts[lo++];
    smooth[i] = run / (hi - lo + 1);
  }
  for (int i = 0; i < ns; ++i)
    found[i] += smooth[i] * dirs[i];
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
