#include "ring/ring_detector.h"

#include "ring/tube_continuation.h"

#include <algorithm>
#include <climits>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace sf {
namespace ring {

const char *ambiguityCueName(AmbiguityCue c) {
  switch (c) {
  case AmbiguityCue::BandEdges:
    return "band-edges";
  case AmbiguityCue::PreviousFrame:
    return "previous-frame";
  case AmbiguityCue::Neighbours:
    return "neighbours";
  case AmbiguityCue::Single:
    return "single";
  default:
    return "none";
  }
}

RingDetector::RingDetector() : rng_(seed_) {}

void RingDetector::setCamera(const CameraModel *cam) {
  have_cam_ = cam && cam->valid;
  if (have_cam_)
    cam_ = *cam;
  identity_.reset();
  prev_edges_.clear();
  prev_bands_.clear();
}

void RingDetector::reset() {
  identity_.reset();
  prev_edges_.clear();
  prev_bands_.clear();
  rng_.seed(seed_);
}

namespace {

// The integer box of the points, as cv::boundingRect gives it for float points (floor of the
// extremes, inclusive), without converting the points into a temporary vector per edge.
cv::Rect pointsBox(const std::vector<cv::Point2d> &pts) {
  if (pts.empty())
    return cv::Rect();
  int x0 = INT_MAX, y0 = INT_MAX, x1 = INT_MIN, y1 = INT_MIN;
  for (const cv::Point2d &p : pts) {
    const int x = cvFloor(static_cast<float>(p.x)), y = cvFloor(static_cast<float>(p.y));
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  }
  return cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
}

// Visible phase interval [phi0, phi1] (phi1 > phi0) of a set of phases: the complement of the
// largest gap.
void phaseRange(std::vector<double> &ph, double &phi0, double &phi1) {
  std::sort(ph.begin(), ph.end());
  const int n = static_cast<int>(ph.size());
  double gap = 2 * CV_PI - (ph[n - 1] - ph[0]);
  int at = n - 1; // gap after element at
  for (int i = 0; i + 1 < n; ++i)
    if (ph[i + 1] - ph[i] > gap) {
      gap = ph[i + 1] - ph[i];
      at = i;
    }
  phi0 = ph[(at + 1) % n];
  phi1 = ph[at];
  if (phi1 <= phi0)
    phi1 += 2 * CV_PI;
}

} // namespace

// An edge ellipse's size limits follow the band size rules (min-size, max-size).
EllipseLimits RingDetector::edgeLimits(EllipseLimits base) const {
  base.max_semi_axis = 0.6 * params_.rules.max_size;
  base.min_semi_axis = 0.25 * params_.rules.min_size;
  return base;
}

// Mean image width (px) of the band that edge ellipse e bounds, along the arc of the phases in
// phases_ (contour points: by arc length). The other edge circle is the band width w along the
// ring's normal; its image is e moved by (w / R) a sin(tilt) along e's minor axis (a = f R / z,
// b / a = cos(tilt)) and scaled by z / (z + w cos(tilt)). The band's width across the edge at
// phase phi is that move's component normal to e, (w / R) a sin(tilt) |a sin phi| / |e'(phi)|
// (0 at the ends of the major axis, the full move along the flanks of a thin ellipse); the
// scaling only widens the visible half and is left out, so this is a lower bound.
double RingDetector::bandWidthPx(const Ellipse &e) const {
  if (phases_.empty())
    return 0;
  const double c = std::min(1.0, e.b / e.a);
  const double move = params_.band_width_mm / (0.5 * params_.ring_diameter_mm) * e.a *
                      std::sqrt(std::max(0.0, 1 - c * c));
  double sum = 0;
  for (double ph : phases_) {
    const double s = std::abs(std::sin(ph)), k = std::cos(ph);
    const double t = std::sqrt(s * s + c * c * k * k);
    sum += t > 0 ? s / t : 0;
  }
  return move * sum / static_cast<double>(phases_.size());
}

// The retry rounds of RANSAC (RansacParams::retry_sample_fraction) are for the thin edge of an
// edge-on band, whose integer contour points make the small samples' conics hyperbolas. Such an
// edge's band is (w / R) a wide along its flanks, a >= half the longest side of the contour's box,
// so its region is at least ~0.8 x (w / R) x that thick (a strip of that width and the contour's
// length; measured: 0.9-1.0). A region thinner than min_retry_thickness_fraction of it holds no
// such edge: no retry rounds there (the green-ish instrument's outlines: 0.04-0.25).
bool RingDetector::thinRegionForRetry(const std::vector<cv::Point2d> &pts,
                                      const EdgeWork &w) const {
  const RingDetectorParams &P = params_;
  if (!(P.min_retry_thickness_fraction > 0) || w.cand < 0 ||
      w.cand >= static_cast<int>(cands_.size()))
    return false;
  const cv::Rect box = pointsBox(pts);
  const double halfSpan = 0.5 * std::max(box.width, box.height); // <= a of any ellipse through pts
  return cands_[w.cand].thickness <
         P.min_retry_thickness_fraction * P.band_width_mm / (0.5 * P.ring_diameter_mm) * halfSpan;
}

// Phases on e of the edge's undistorted contour points (und_) within thr px (Sampson distance)
// of it, into phases_: the inliers of a start that RANSAC did not score.
void RingDetector::phasesNear(const Ellipse &e, double thr) {
  const Conic q = e.conic();
  phases_.clear();
  for (const cv::Point2d &p : und_)
    if (std::abs(sampsonDistance(q, p.x, p.y)) < thr)
      phases_.push_back(e.phaseOf(p));
}

bool RingDetector::accepted(const EdgeFit &f) const {
  return f.rms <= params_.max_residual_px && f.inlier_ratio >= params_.min_inlier_ratio &&
         f.arc_fraction >= params_.min_arc_fraction;
}

namespace {

// FNV-1a over the contour points (integer pixels of the coarse mask, or exact binary fractions of
// them), mixed with the detector's seed.
std::uint32_t edgeSeed(std::uint32_t seed, const std::vector<cv::Point2d> &pts) {
  std::uint64_t h = 1469598103934665603ull ^ seed;
  auto mix = [&h](std::int64_t v) {
    for (int k = 0; k < 8; ++k, v >>= 8) {
      h ^= static_cast<std::uint64_t>(v) & 0xffu;
      h *= 1099511628211ull;
    }
  };
  mix(static_cast<std::int64_t>(pts.size()));
  for (const cv::Point2d &p : pts) {
    mix(std::llround(p.x * 16));
    mix(std::llround(p.y * 16));
  }
  return static_cast<std::uint32_t>(h ^ (h >> 32));
}

} // namespace

bool RingDetector::fitEdge(const ImageView &img, const std::vector<cv::Point2d> &pts, bool closed,
                           EdgeWork &w) {
  const RingDetectorParams &P = params_;
  if (pts.size() < 8)
    return false;
  und_ = pts;
  if (have_cam_)
    undistortEdgePixels(cam_, und_);
  // Temporal start (edge_prediction.h): last frame's edge, moved onto these contour points,
  // replaces RANSAC and the first sub-pixel pass; if the refinement from it fails, the full path
  // runs as on a first frame.
  if (P.temporal_start && !prev_edges_.empty() &&
      predictEdge(prev_edges_, und_, P.prediction, prediction_)) {
    const Ellipse &e = prediction_.ellipse;
    phasesNear(e, P.prediction.inlier_px);
    if (refineEdge(img, pts, closed, e, P.predicted_passes, w)) {
      stats_.edges_predicted_start++;
      return true;
    }
  }
  const bool drawn = drawEdge(pts, w);
  if (drawn) {
    stats_.edges_fitted++;
    const Ellipse e = ransac_.ellipse;
    phases_.clear();
    for (size_t i = 0; i < und_.size(); ++i)
      if (ransac_.inlier[i])
        phases_.push_back(e.phaseOf(und_[i]));
    if (refineEdge(img, pts, closed, e, P.refine_twice ? 2 : 1, w) && accepted(w.fit))
      return true;
  }
  const bool have = drawn && !w.pts.empty();
  return P.other_starts ? refitFromOtherStarts(img, pts, closed, have, w) : have;
}

// RANSAC over und_ (the undistorted contour pts of edge w) into ransac_: the winner and, with
// other_starts, the runner-ups.
bool RingDetector::drawEdge(const std::vector<cv::Point2d> &pts, const EdgeWork &w) {
  const RingDetectorParams &P = params_;
  RansacParams rp = P.ransac;
  rp.limits = edgeLimits(P.ransac.limits);
  if (!P.other_starts)
    rp.alternatives = 0;
  if (thinRegionForRetry(pts, w))
    rp.retry_sample_fraction = 0;
  // The draws come from the edge's own contour: its fit does not depend on which other edges
  // were fitted before it, in this frame or earlier ones (another green object in view, a
  // temporal start of another edge, the frame count since reset()).
  rng_.seed(edgeSeed(seed_, pts));
  const bool drawn = ransacEllipse(und_, rp, rng_, ransac_);
  stats_.hypotheses += ransac_.hypotheses;
  return drawn;
}

// The winning RANSAC hypothesis gave no accepted fit (or RANSAC none at all): on a short arc,
// an arc with a run of border or corner points, or an edge-on band whose integer contour points
// make most samples hyperbolas, which hypothesis wins depends on the draw, and the geometric
// refinement ends in the basin it starts in. The distinct runner-up hypotheses and one start
// that does not depend on the draw (the Taubin fit of all the contour points) are refined too;
// of the accepted fits the one that explains most of the edge's points (inlier ratio x sub-pixel
// points, i.e. arc length: not phase, which favours too small ellipses) is kept, the
// lower residual breaking ties. have: w holds the winner's (rejected) fit, kept when no other
// start is accepted.
bool RingDetector::refitFromOtherStarts(const ImageView &img, const std::vector<cv::Point2d> &pts,
                                        bool closed, bool have, EdgeWork &w,
                                        const EdgeFit *partner) {
  const RingDetectorParams &P = params_;
  starts_.assign(ransac_.alternatives.begin(), ransac_.alternatives.end());
  if (partner) // the fit to replace may have come from a temporal start, not the RANSAC winner
    starts_.push_back(ransac_.ellipse);
  RansacParams rp = P.ransac;
  rp.limits = edgeLimits(P.ransac.limits);
  Ellipse all;
  if (fitEllipseTaubin(und_, all) && rp.limits.accept(all))
    starts_.push_back(all);
  bool found = false;
  double bestScore = -1, bestRms = 0;
  for (const Ellipse &e : starts_) {
    phasesNear(e, rp.inlier_threshold);
    alt_work_.cand = w.cand;
    alt_work_.pts.clear();
    alt_work_.contrast.clear();
    stats_.edges_restarted++;
    const bool okA = refineEdge(img, pts, closed, e, P.refine_twice ? 2 : 1, alt_work_);
    if (!okA || !accepted(alt_work_.fit) || (partner && !edgesPair(alt_work_.fit, *partner)))
      continue;
    const double score = alt_work_.fit.inlier_ratio * alt_work_.fit.points;
    if (found && (score < bestScore || (score == bestScore && alt_work_.fit.rms >= bestRms)))
      continue;
    found = true;
    bestScore = score;
    bestRms = alt_work_.fit.rms;
    w.fit = alt_work_.fit;
    w.pts.swap(alt_work_.pts);
    w.contrast.swap(alt_work_.contrast);
    w.closed = alt_work_.closed;
  }
  return found || have;
}

// Edge w of a band whose other edge (partner) it does not pair with: its RANSAC drawn again (the
// same draws: the seed comes from its contour) and every start refined; the best accepted fit
// that pairs replaces w's. False (w unchanged) when none does.
bool RingDetector::refitToPair(const ImageView &img, EdgeWork &w, const EdgeFit &partner) {
  if (w.cand < 0 || w.k < 0)
    return false;
  const std::vector<cv::Point2d> &pts = cands_[w.cand].edge[w.k];
  if (pts.size() < 8)
    return false;
  und_ = pts;
  if (have_cam_)
    undistortEdgePixels(cam_, und_);
  if (!drawEdge(pts, w) ||
      !refitFromOtherStarts(img, pts, cands_[w.cand].closed[w.k], false, w, &partner))
    return false;
  stats_.pair_refits++;
  return true;
}

// Convergence step of the geometric fit of a placement pass (px; the final pass keeps its own).
constexpr double kPlacementStopStepPx = 0.01;

// Sub-pixel passes and geometric refinement of one edge from the start ellipse e (undistorted);
// phases_ holds the phases of the contour points that fit e.
bool RingDetector::refineEdge(const ImageView &img, const std::vector<cv::Point2d> &pts,
                              bool closed, Ellipse e, int passes, EdgeWork &w) {
  EdgeFit &out = w.fit;
  const RingDetectorParams &P = params_;
  // Cheap rejection before the sub-pixel passes: a closed contour (a region with a hole, a ring
  // seen whole) cannot be a band seen edge-on, so a needle-like RANSAC ellipse there is an
  // elongated outline (the green-ish instrument around a highlight): those fits were most of the
  // time of ring-free frames. Open edges keep no such rule: a real band at b/a 0.03 (truth) is
  // found on the benchmark and lost with it.
  if (closed && e.b < P.min_closed_axis_ratio * e.a)
    return false;
  // Visible arc of the inliers.
  if (phases_.size() < 5)
    return false;
  // Cheap rejection before the sub-pixel passes, open or closed: a band edge of this size and
  // tilt bounds a band region of the width bandWidthPx gives; a much thinner region is no such
  // band (a green-ish instrument's outline or fringe under a needle start, b/a 0.03-0.07 at
  // a 400-1000 px: its region is 2-15 % of that width; min_band_thickness_fraction).
  if (P.min_band_thickness_fraction > 0 && w.cand >= 0 &&
      w.cand < static_cast<int>(cands_.size()) &&
      cands_[w.cand].thickness < P.min_band_thickness_fraction * bandWidthPx(e)) {
    stats_.starts_thin_region++;
    return false;
  }
  double phi0, phi1;
  if (closed) {
    phi0 = 0;
    phi1 = 2 * CV_PI;
  } else {
    phaseRange(phases_, phi0, phi1);
  }
  // Greenness around the raw arc points.
  cv::Rect bb = pointsBox(pts);
  const int m = static_cast<int>(P.edges.half_window) + 4 + P.coarse_step;
  bb = cv::Rect(bb.x - m, bb.y - m, bb.width + 2 * m, bb.height + 2 * m) &
       cv::Rect(0, 0, img.width, img.height);
  if (bb.width < 4 || bb.height < 4)
    return false;
  // Computed over both edges of the band candidate at once: the other edge's is then a view.
  cv::Rect other;
  if (w.cand >= 0 && w.cand < static_cast<int>(cands_.size()))
    for (const auto &e : cands_[w.cand].edge)
      if (&e != &pts && !e.empty())
        other = pointsBox(e);
  if (other.area() > 0)
    other = cv::Rect(other.x - m, other.y - m, other.width + 2 * m, other.height + 2 * m);
  stats_.starts_refined++;
  green_blur_ = blurred_.over(img, bb, other);
  GeometricParams gp = P.geometric;
  gp.limits = edgeLimits(P.ransac.limits); // as RANSAC's, which placed the start
  const CameraModel *cam = have_cam_ ? &cam_ : nullptr;
  int inside = 0;
  for (int pass = 0; pass < passes; ++pass) {
    sub_.clear();
    sub_contrast_.clear();
    inside = 0;
    // Speed: the first of two passes only places the ellipse for the second, so it samples
    // the arc more sparsely (the final fit uses every point).
    EdgeSearchParams ep = P.edges;
    if (pass + 1 < passes)
      ep.spacing = std::max(ep.spacing, P.first_pass_spacing);
    subpixelEdgesAlongEllipse(green_blur_, bb.tl(), e, phi0, phi1, cam, ep, sub_, nullptr, &inside,
                              P.band_fit.contrast_weight_power > 0 ? &sub_contrast_ : nullptr,
                              &blurred_.greennessView());
    // The placement pass stops at 0.01 px steps: the next pass's points move its ellipse by
    // ~0.1-0.3 px anyway, and its search lines do not feel 0.01 px (speed7: the last 1-2
    // quadratically converging iterations of that fit saved).
    GeometricParams gpass = gp;
    if (pass + 1 < passes)
      gpass.stop_step_px = std::max(gp.stop_step_px, kPlacementStopStepPx);
    if (sub_.size() < 8 || !refineEllipseGeometric(sub_, e, gpass, geo_))
      return false;
    e = geo_.ellipse;
    if (pass + 1 < passes && !closed) {
      phases_.clear();
      for (size_t i = 0; i < sub_.size(); ++i)
        if (std::abs(geo_.residual[i]) < gp.inlier_threshold)
          phases_.push_back(geo_.phase[i]);
      if (phases_.size() < 5)
        return false;
      phaseRange(phases_, phi0, phi1);
    }
  }
  out.ellipse = e;
  out.rms = geo_.rms;
  out.inlier_ratio = geo_.inlier_ratio;
  out.arc_fraction =
      closed ? geo_.arc_fraction : std::min(geo_.arc_fraction, (phi1 - phi0) / (2 * CV_PI) + 0.01);
  out.points = static_cast<int>(sub_.size());
  out.band_inside = 2 * inside > static_cast<int>(sub_.size());
  out.mid_phase = 0.5 * (phi0 + phi1);
  w.pts = sub_;
  w.contrast = sub_contrast_;
  w.closed = closed;
  return true;
}

bool RingDetector::refitMerged(EdgeWork &w) {
  GeometricParams gp = params_.geometric;
  gp.limits = edgeLimits(gp.limits);
  if (!refineEllipseGeometric(w.pts, w.fit.ellipse, gp, geo_))
    return false;
  w.fit.ellipse = geo_.ellipse;
  w.fit.rms = geo_.rms;
  w.fit.inlier_ratio = geo_.inlier_ratio;
  w.fit.arc_fraction = geo_.arc_fraction;
  w.fit.points = static_cast<int>(w.pts.size());
  phases_.clear();
  for (size_t i = 0; i < w.pts.size(); ++i)
    if (std::abs(geo_.residual[i]) < gp.inlier_threshold)
      phases_.push_back(geo_.phase[i]);
  if (phases_.size() >= 5) {
    double phi0, phi1;
    phaseRange(phases_, phi0, phi1);
    w.fit.mid_phase = 0.5 * (phi0 + phi1);
  }
  return true;
}

namespace {

// A band fit that ends more than 5 % of the distance + 1 mm or 15 deg from its start found
// another minimum, not a refinement of the start.
bool wandered(const BandModel &fit, const BandModel &start) {
  return cv::norm(fit.center - start.center) > 0.05 * cv::norm(start.center) + 1.0 ||
         axisAngleDeg(fit.normal, start.normal) > 15.0;
}

int findRoot(std::vector<int> &par, int i) {
  while (par[i] != i)
    i = par[i] = par[par[i]];
  return i;
}

// Median orthogonal distance of (up to 24 of) the points to the ellipse.
double medianDistance(const Ellipse &e, const std::vector<cv::Point2d> &pts) {
  double d[24];
  const int n = static_cast<int>(pts.size()), m = std::min(24, n);
  for (int k = 0; k < m; ++k)
    d[k] = std::abs(orthogonalDistance(e, pts[(static_cast<size_t>(k) * n) / m]));
  std::nth_element(d, d + m / 2, d + m);
  return d[m / 2];
}

} // namespace

// Candidate ci with the dark rule (GreenThresholds::dark_margin): the region of the dark mask
// (dark_cands_) that overlaps it most replaces it when it is at least dark_retry_min_growth x
// larger, and its edges are fitted; the candidate's former edge fits are dropped.
bool RingDetector::retryDark(const ImageView &img, size_t ci) {
  const RingDetectorParams &P = params_;
  const cv::Rect bb = cands_[ci].bbox;
  int best = -1, bestOverlap = 0;
  for (size_t k = 0; k < dark_cands_.size(); ++k) {
    const int o = (dark_cands_[k].bbox & bb).area();
    if (!dark_used_[k] && o > bestOverlap) {
      bestOverlap = o;
      best = static_cast<int>(k);
    }
  }
  if (best < 0 || dark_cands_[best].area < P.dark_retry_min_growth * cands_[ci].area)
    return false;
  stats_.dark_retries++;
  dark_used_[best] = 1;
  cands_[ci] = dark_cands_[best];
  for (size_t i = 0; i < n_work_; ++i)
    if (work_[i].cand == static_cast<int>(ci)) {
      work_[i].pts.clear(); // dropped: merging and ring assembly skip edges without points
      work_[i].contrast.clear();
    }
  fitCandidateEdges(img, ci);
  return true;
}

// Two edges are one band's only when their sizes agree (min_edge_size_ratio) and the green lies
// inside one's ellipse and outside the other's (a filled green blob's outline has it inside
// both).
bool RingDetector::edgesPair(const EdgeFit &a, const EdgeFit &b) const {
  const double ra = a.ellipse.a / b.ellipse.a, r = params_.min_edge_size_ratio;
  return ra >= r && ra <= 1.0 / r && a.band_inside != b.band_inside;
}

// Candidate ci has two accepted edge fits that can be one band's two edges.
bool RingDetector::hasEdgePair(size_t ci) const {
  for (size_t i = 0; i < n_work_; ++i)
    for (size_t j = i + 1; j < n_work_; ++j)
      if (work_[i].cand == static_cast<int>(ci) && work_[j].cand == static_cast<int>(ci) &&
          accepted(work_[i].fit) && accepted(work_[j].fit) && edgesPair(work_[i].fit, work_[j].fit))
        return true;
  return false;
}

// Both edges of candidate ci, appended to work_ (those whose fit succeeds).
void RingDetector::fitCandidateEdges(const ImageView &img, size_t ci) {
  for (int k = 0; k < 2; ++k) {
    if (work_.size() <= n_work_)
      work_.emplace_back();
    EdgeWork &w = work_[n_work_];
    w.fit = EdgeFit();
    w.pts.clear();
    w.contrast.clear();
    w.cand = static_cast<int>(ci);
    w.k = k;
    if (fitEdge(img, cands_[ci].edge[k], cands_[ci].closed[k], w))
      ++n_work_;
  }
}

// A highlight can cut one band into pieces: edges of different pieces that lie on one ellipse
// are the same edge; their points are pooled and refitted.
void RingDetector::mergeEdges() {
  const int n = static_cast<int>(n_work_);
  edge_group_.resize(n);
  for (int i = 0; i < n; ++i)
    edge_group_[i] = i;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const EdgeWork &a = work_[i], &b = work_[j];
      if (a.cand == b.cand || a.pts.empty() || b.pts.empty())
        continue;
      const Ellipse &ea = a.fit.ellipse, &eb = b.fit.ellipse;
      const double s = std::max(ea.a, eb.a);
      if (std::hypot(ea.cx - eb.cx, ea.cy - eb.cy) > 0.15 * s + 3 ||
          std::abs(ea.a - eb.a) > 0.15 * s + 3 || std::abs(ea.b - eb.b) > 0.2 * s + 3)
        continue;
      if (medianDistance(ea, b.pts) > 1.0 || medianDistance(eb, a.pts) > 1.0)
        continue;
      edge_group_[findRoot(edge_group_, j)] = findRoot(edge_group_, i);
    }
  for (int i = 0; i < n; ++i) {
    const int r = findRoot(edge_group_, i);
    if (r == i)
      continue;
    EdgeWork &root = work_[r];
    EdgeWork &w = work_[i];
    // The longer arc seeds the refit.
    if (w.pts.size() > root.pts.size())
      root.fit.ellipse = w.fit.ellipse;
    root.pts.insert(root.pts.end(), w.pts.begin(), w.pts.end());
    root.contrast.insert(root.contrast.end(), w.contrast.begin(), w.contrast.end());
    root.fit.band_inside = root.fit.band_inside || w.fit.band_inside;
    w.pts.clear();
    w.contrast.clear();
  }
  for (int i = 0; i < n; ++i)
    if (findRoot(edge_group_, i) == i &&
        work_[i].fit.points != static_cast<int>(work_[i].pts.size()))
      if (!refitMerged(work_[i])) {
        work_[i].pts.clear();
        work_[i].contrast.clear();
      }
}

// Joint band fit from both ambiguity branches; the better-fitting branch wins when it is
// clearly better, and the reported edges become the projections of the fitted edge circles.
bool RingDetector::refineBand(RingDetection &r, BandPose &bp, CirclePose sol[2][2],
                              const int chosen[2], double *rms, double *inliers) {
  const RingDetectorParams &P = params_;
  const double R = 0.5 * P.ring_diameter_mm, w = P.band_width_mm;
  BandFitResult fit[2];
  bool ok[2] = {false, false};
  // Every converged fit, also those dropped for wandering: minima of similar cost far apart on
  // one branch say that the data do not fix the pose (see band_indeterminate_spread).
  struct Minimum {
    cv::Vec3d center, normal;
    double cost;
  } minima[6];
  int n_minima = 0;
  int alt_minimum = -1; // the minimum the other branch's start converged to
  auto keepMinimum = [&](const BandFitResult &f) {
    if (n_minima < 6)
      minima[n_minima++] = {f.model.center, f.model.normal, f.cost};
  };
  band_indeterminate_ = false;
  const bool alt =
      !(bp.cue == AmbiguityCue::BandEdges && bp.margin_deg >= P.alt_fit_max_margin_deg);
  const PrevBand *carry = nullptr;         // the other branch carried from last frame (settledBand)
  int fit_side[2][2] = {{-1, 1}, {-1, 1}}; // the edges' sides of fit[b]
  for (int b = 0; b < (alt ? 2 : 1); ++b) {
    if (b == 1 && ok[0] && (carry = settledBand(fit[0])) != nullptr)
      break;
    BandModel m;
    m.center = b == 0 ? bp.center : bp.alt_center;
    m.normal = b == 0 ? bp.normal : bp.alt_normal;
    int side[2];
    for (int k = 0; k < 2; ++k) {
      const CirclePose &s = sol[k][b == 0 ? chosen[k] : 1 - chosen[k]];
      side[k] = (s.center - m.center).dot(m.normal) >= 0 ? 1 : -1;
    }
    if (side[0] == side[1])
      continue;
    ok[b] = fitter_.fit(edge_pts_, side, cam_, R, w, m, P.band_fit, fit[b], edge_contrast_);
    fit_side[b][0] = side[0];
    fit_side[b][1] = side[1];
    stats_.alt_fits += b;
    if (ok[b] && b == 1)
      alt_minimum = n_minima;
    if (ok[b])
      keepMinimum(fit[b]);
    // A fit that wandered far from its closed-form start found another minimum: keep the start.
    if (ok[b] && wandered(fit[b].model, m))
      ok[b] = false;
  }
  // Both starts failed: the combined closed form can come from one bad edge (a half-arc fit
  // that bends away at the arc's ends near the silhouette: a ~12 % too large ellipse on the
  // grazing base ring, a pose 6-8 mm too near). Start again from each edge's own closed-form
  // poses (the band centre half a band width beside that edge circle); a start from the good
  // edge converges to the band.
  if (!ok[0] && !ok[1]) {
    int side0[2];
    for (int k = 0; k < 2; ++k)
      side0[k] = (sol[k][chosen[k]].center - bp.center).dot(bp.normal) >= 0 ? 1 : -1;
    if (side0[0] != side0[1]) {
      for (int k = 0; k < 2; ++k)
        for (int j = 0; j < 2; ++j) {
          const CirclePose &s = sol[k][j];
          const double sgn = s.normal.dot(bp.normal) >= 0 ? 1.0 : -1.0;
          BandModel m;
          m.normal = sgn * s.normal;
          m.center = s.center - side0[k] * 0.5 * w * m.normal;
          BandFitResult f;
          if (!fitter_.fit(edge_pts_, side0, cam_, R, w, m, P.band_fit, f, edge_contrast_))
            continue;
          keepMinimum(f);
          if (wandered(f.model, m))
            continue;
          const int b =
              axisAngleDeg(f.model.normal, bp.normal) <= axisAngleDeg(f.model.normal, bp.alt_normal)
                  ? 0
                  : 1;
          if (!ok[b] || f.cost < fit[b].cost) {
            fit[b] = f;
            ok[b] = true;
            fit_side[b][0] = side0[0];
            fit_side[b][1] = side0[1];
          }
        }
    }
  }
  int use = 0;
  if (ok[1] && (!ok[0] || fit[1].cost < 0.5 * fit[0].cost))
    use = 1;
  if (!ok[use])
    return false;
  // The swap keeps the cue: at these residuals (a few hundredths of a px) a lower cost is not a
  // decision of its own (marking it BandEdges overrode the previous-frame and neighbour cues and
  // gave wrong branches in the demo scene at 110-170 mm).
  if (use == 1) {
    std::swap(bp.center, bp.alt_center);
    std::swap(bp.normal, bp.alt_normal);
  }
  bool outline_refit = false;
  if (P.outline_weight_px > 0 && P.band_fit.contrast_weight_power == 0) {
    outline_equal_fit_ = fit[use];
    outline_refit = outlineWeightedRefit(fit[use], fit_side[use]);
    stats_.outline_refits += outline_refit;
  }
  const BandFitResult &f = fit[use];
  // The best fit leaves many of the points unexplained (> 1 px off): the points are not one
  // band's two edges (a wrong edge ellipse of an edge-on band, b/a 0.03, gave a pose 5.7 mm off
  // with 79 % inliers on the benchmark; good fits have >= 97 %). Reported without a pose.
  if (f.inlier_ratio < P.min_band_inlier_ratio)
    band_indeterminate_ = true;
  r.branch_cost = f.cost;
  r.alt_branch_cost = ok[1 - use] ? fit[1 - use].cost : -1;
  r.alt_tried = alt;
  r.alt_age = 0;
  r.alt_minimum_near = alt_minimum >= 0 && alt_minimum < n_minima &&
                       axisAngleDeg(minima[alt_minimum].normal, f.model.normal) < 15.0;
  // Centre covariances of the fitted branches (an unfitted one gets the closed form's: poseOf).
  // With contrast weights and covariance_from_equal_fit, the covariance is the equal-weight
  // fit's, at its own optimum (refitted from the weighted one): the estimator the calibration
  // was measured for (the weighted fit leaves the biased, dim arc ends' residuals correlated by
  // design, which the covariance's correlation factor reads as noise).
  // With the outline weights: the equal-weight fit's covariance (the estimator the calibration was
  // measured for), which bounds the weighted fit's spread (arm scenes: NEES mean 1.73 against
  // 2.29 with equal weights, the same median sigma_max 0.138 mm).
  const BandFitResult *fc = &f;
  if (P.band_fit.contrast_weight_power > 0 && P.covariance_from_equal_fit) {
    BandFitParams eq = P.band_fit;
    eq.contrast_weight_power = 0;
    if (fitter_.fit(edge_pts_, fit_side[use], cam_, R, w, f.model, eq, equal_fit_))
      fc = &equal_fit_;
  }
  r.has_cov =
      cov_est_.bandFit(edge_pts_, cam_, R, w, outline_refit ? outline_equal_fit_ : *fc, P.band_fit,
                       P.covariance, cov_tmp_, P.covariance_weights ? edge_contrast_ : nullptr);
  r.center_cov = cov_tmp_.cov;
  // Another minimum on the same branch, nearly as good (or better) and far from this one: the
  // data do not fix the pose (far rings with short arcs: two minima 5 mm apart at 155 mm, both
  // wrong by 2.5-3 mm, cost ratio 1.15). No confident pose can be given. With
  // band_indeterminate_chi2 only when it also lies outside the fit's own uncertainty (the
  // calibrated centre covariance's ellipsoid): inside it is what the covariance already reports
  // (with the contrast weights, the tip ring at 178 mm of the alarm-delay scene: minima 2.9 mm
  // apart, sigma_max 1.6 mm; withholding its pose delayed an alarm).
  cv::Matx33d cov_inv;
  const bool mahalanobis = P.band_indeterminate_chi2 > 0 && r.has_cov &&
                           cv::invert(r.center_cov, cov_inv, cv::DECOMP_CHOLESKY) != 0;
  for (int i = 0; i < n_minima; ++i) {
    const cv::Vec3d d = minima[i].center - f.model.center;
    if (axisAngleDeg(minima[i].normal, f.model.normal) < 15.0 &&
        minima[i].cost < P.band_indeterminate_cost_ratio * f.cost &&
        cv::norm(d) > P.band_indeterminate_spread * cv::norm(f.model.center) &&
        (!mahalanobis || d.dot(cov_inv * d) > P.band_indeterminate_chi2))
      band_indeterminate_ = true;
  }
  // Nor when the fit's own centre covariance (before any inflation for the branch ambiguity,
  // which is a discrete choice, not this fit's spread) leaves the centre unknown to more than
  // band_max_sigma_fraction of the distance: a single minimum that the points hardly fix (the
  // 155 mm tip ring with its 0.2-0.28 arcs under the contrast weights: model sigma 2.9 mm = 1.9 %,
  // 2.0 mm off; rings that keep their pose have <= 1.3 %, the 79 mm border ring 1.0 mm).
  if (r.has_cov && P.band_max_sigma_fraction > 0) {
    cv::Matx31d ev;
    cv::eigen(r.center_cov, ev);
    // On the model's covariance (without the calibration factor, which is re-measured on the
    // benchmark whenever the fit changes; the rule should not move with it).
    const double lim = P.band_max_sigma_fraction * cv::norm(f.model.center);
    if (ev(0) > lim * lim * std::max(1e-9, P.covariance.calibration) && !band_indeterminate_) {
      band_indeterminate_ = true;
      stats_.uncertain++;
    }
  }
  r.alt_has_cov =
      ok[1 - use] && cov_est_.bandFit(edge_pts_, cam_, R, w, fit[1 - use], P.band_fit, P.covariance,
                                      cov_tmp_, P.covariance_weights ? edge_contrast_ : nullptr);
  r.alt_center_cov = cov_tmp_.cov;
  const cv::Vec3d n0 = bp.normal;
  bp.center = f.model.center;
  bp.normal = f.model.normal.dot(n0) >= 0 ? f.model.normal : -f.model.normal;
  r.has_alt_edges = false;
  if (ok[1 - use]) {
    const BandFitResult &g = fit[1 - use];
    for (int k = 0; k < 2; ++k)
      r.alt_edges[k] = g.edges[k];
    r.has_alt_edges = true;
    bp.alt_center = g.model.center;
    bp.alt_normal = g.model.normal.dot(bp.alt_normal) >= 0 ? g.model.normal : -g.model.normal;
  }
  if (carry) {
    // The other branch as last measured: its cost ratio (the branch evidence and the
    // separation test see the same), its centre relative to this one, its normal and its
    // covariance. A fit that failed then stays failed (closed form, as without carrying).
    stats_.alt_fits_carried++;
    r.alt_age = carry->alt_age + 1;
    r.alt_minimum_near = carry->alt_minimum_near;
    if (carry->alt_cost > 0) {
      r.has_alt_edges = false; // the carried branch's edges were not projected in this frame
      r.alt_branch_cost = f.cost * (carry->alt_cost / carry->cost);
      bp.alt_center = f.model.center + (carry->alt_center - carry->center);
      bp.alt_normal =
          carry->alt_normal.dot(bp.alt_normal) >= 0 ? carry->alt_normal : -carry->alt_normal;
      r.alt_has_cov = carry->alt_has_cov;
      r.alt_center_cov = carry->alt_cov;
    }
  }
  for (int k = 0; k < 2; ++k) {
    r.edges[k].ellipse = f.edges[k];
    const int side = (sol[k][use == 0 ? chosen[k] : 1 - chosen[k]].center - f.model.center)
                                 .dot(f.model.normal) >= 0
                         ? 1
                         : -1;
    cv::Vec3d c, n;
    bandEdgeCircle(f.model, w, side, c, n);
    sol[k][0].center = sol[k][1].center = c;
  }
  if (rms)
    *rms = f.rms_px;
  if (inliers)
    *inliers = f.inlier_ratio;
  return true;
}

// The chosen band fit f refitted from itself with each point weighed by its distance from the
// tube's outline under f (RingDetectorParams::outline_weight_px). Its cost and inlier ratio stay
// the equal-weight fit's: the branch, indeterminate and inlier rules compare equal-weight fits.
// The centre covariance stays the equal-weight fit's (refineBand), which over-states the weighted
// fit's spread (docs/ringdetect.md, fifteenth session).
bool RingDetector::outlineWeightedRefit(BandFitResult &f, const int side[2]) {
  const RingDetectorParams &P = params_;
  const double R = 0.5 * P.ring_diameter_mm, w = P.band_width_mm;
  const double inv_d = 1.0 / P.outline_weight_px;
  for (int k = 0; k < 2; ++k) {
    outline_w_[k].clear();
    if (!edge_pts_[k])
      continue;
    cv::Vec3d c, n;
    bandEdgeCircle(f.model, w, side[k], c, n);
    for (const cv::Point2d &p : *edge_pts_[k]) {
      const double t = std::min(1.0, edgeOutlineDistancePx(cam_, c, n, R, p) * inv_d);
      outline_w_[k].push_back(static_cast<float>(t * t));
    }
  }
  const std::vector<float> *wk[2] = {edge_pts_[0] ? &outline_w_[0] : nullptr,
                                     edge_pts_[1] ? &outline_w_[1] : nullptr};
  BandFitParams bp = P.band_fit;
  bp.contrast_as_weight = true;
  bp.min_point_weight = P.outline_weight_floor;
  bp.max_point_weight = 1.0;
  if (!fitter_.fit(edge_pts_, side, cam_, R, w, f.model, bp, outline_fit_, wk))
    return false;
  if (wandered(outline_fit_.model, f.model)) // not a refinement of the equal-weight fit
    return false;
  outline_fit_.cost = f.cost;
  outline_fit_.inlier_ratio = f.inlier_ratio;
  f = outline_fit_;
  return true;
}

// Last frame's band (if any) whose other branch need not be refitted for this frame's chosen
// fit f: the same ring (centre within 2 % of the distance + 1 mm, normal within
// alt_skip_max_normal_change_deg), its branch evidence alt_skip_evidence_margin x
// log(overwhelming_cost_ratio) below the swap threshold (each frame adds log(cost ratio)), the
// chosen branch the cheaper one when it was last fitted, the chosen cost within
// alt_skip_max_cost_change x of last frame's, no minimum of the other branch near the chosen
// normal, and fewer than alt_refit_frames frames since the other branch was fitted. Between refits
// the cost ratio is carried: a decision needs the ratio to move by orders of magnitude, which a
// pose that moves smoothly does not do in alt_refit_frames frames (the benchmark checks the
// decisions: the carried_swaps count and the sequences' wrong-branch and numbering lines).
const RingDetector::PrevBand *RingDetector::settledBand(const BandFitResult &f) const {
  const RingDetectorParams &P = params_;
  if (P.alt_refit_frames <= 1)
    return nullptr;
  const PrevBand *best = nullptr;
  double bd = 0;
  for (const PrevBand &b : prev_bands_) {
    const double d = cv::norm(b.center - f.model.center);
    if (d > 0.02 * cv::norm(b.center) + 1.0 || (best && d >= bd))
      continue;
    best = &b;
    bd = d;
  }
  if (!best)
    return nullptr;
  const double logOverwhelming = std::log(std::max(1.0, P.overwhelming_cost_ratio));
  const double cc = P.alt_skip_max_cost_change;
  if (best->alt_age + 1 >= P.alt_refit_frames || best->alt_minimum_near ||
      !(best->evidence <= (1.0 - P.alt_skip_evidence_margin) * logOverwhelming) ||
      (best->alt_cost > 0 && best->alt_cost < best->cost) ||
      !(f.cost <= cc * best->cost && best->cost <= cc * f.cost) ||
      axisAngleDeg(f.model.normal, best->normal) > P.alt_skip_max_normal_change_deg)
    return nullptr;
  return best;
}

void RingDetector::poseOf(RingDetection &r) {
  const RingDetectorParams &P = params_;
  const double R = 0.5 * P.ring_diameter_mm, w = P.band_width_mm;
  CirclePose sol[2][2];
  for (int k = 0; k < r.n_edges; ++k)
    if (circlePosesFromEllipse(r.edges[k].ellipse, cam_, R, sol[k]) != 2)
      return;
  BandPose bp;
  int chosen[2] = {0, 0};
  auto chooseCombination = [&]() {
    // Which combination was chosen: the edge circles closest to the chosen normal.
    for (int k = 0; k < 2; ++k)
      chosen[k] =
          axisAngleDeg(sol[k][0].normal, bp.normal) <= axisAngleDeg(sol[k][1].normal, bp.normal)
              ? 0
              : 1;
  };
  const bool canFit = P.band_refine && edge_pts_[0] && edge_pts_[1];
  bool consistent = false;
  if (r.n_edges == 2 &&
      bandPoseFromEdges(sol[0], sol[1], w, P.max_band_score, P.min_margin_deg, bp)) {
    chooseCombination();
    if (canFit && refineBand(r, bp, sol, chosen))
      r.pose_indeterminate = band_indeterminate_;
    consistent = true;
  } else if (r.n_edges == 2 && canFit && bandPoseFromEdges(sol[0], sol[1], w, 1e9, 1e9, bp)) {
    // The closed-form edge poses disagree (near-frontal rings: the normal of a near-circle is
    // ill-defined; grazing views): the joint fit decides, and must explain both edges twice as
    // tightly as an edge fit is accepted (a loose limit let wrong side-on poses through).
    chooseCombination();
    double rms = 1e9, inl = 0;
    if (refineBand(r, bp, sol, chosen, &rms, &inl) && rms <= 0.5 * P.max_residual_px &&
        inl >= std::max(0.9, P.min_inlier_ratio)) {
      bp.cue = AmbiguityCue::None;
      consistent = true;
      r.pose_indeterminate = band_indeterminate_;
    }
  }
  if (!consistent) {
    if (r.n_edges == 2) {
      // Inconsistent edges: keep the one with the longer arc.
      const int keep = r.edges[0].arc_fraction * r.edges[0].inlier_ratio >=
                               r.edges[1].arc_fraction * r.edges[1].inlier_ratio
                           ? 0
                           : 1;
      r.edges[0] = r.edges[keep];
      sol[0][0] = sol[keep][0];
      sol[0][1] = sol[keep][1];
      r.n_edges = 1;
    }
    // The band's side of the edge: the other edge, projected, must lie on the band's side.
    const EdgeFit &ef = r.edges[0];
    const Conic q = ef.ellipse.conic();
    const cv::Point2d pm = ef.ellipse.point(ef.mid_phase);
    const cv::Vec3d ray((pm.x - 0.5 - cam_.cx) / cam_.fx, (pm.y - 0.5 - cam_.cy) / cam_.fy, 1.0);
    int side[2] = {1, 1};
    for (int k = 0; k < 2; ++k) {
      const CirclePose &s = sol[0][k];
      const double t = s.center.dot(s.normal) / ray.dot(s.normal);
      const cv::Vec3d X = t * ray;
      const cv::Vec3d Xp = X + w * s.normal;
      const cv::Point2d pp = projectUndistorted(cam_, Xp);
      const double v = q[0] * pp.x * pp.x + q[1] * pp.x * pp.y + q[2] * pp.y * pp.y + q[3] * pp.x +
                       q[4] * pp.y + q[5];
      const bool inside = v < 0;
      side[k] = inside == ef.band_inside ? 1 : -1;
    }
    if (P.min_edges >= 2) {
      // The other edge predicted from the band width and found in the image: a two-edge band.
      if (!predicting_ && predictOtherEdge(r, sol[0], side)) {
        predicting_ = true;
        poseOf(r);
        predicting_ = false;
      }
      return; // the two edges do not make one band
    }
    bandPoseFromOneEdge(sol[0], w, side, bp);
    bp.cue = AmbiguityCue::None;
    // Closed-form covariances of both solutions (the edge's points: the edge pointer whose
    // points lie on the kept ellipse).
    r.has_cov = r.alt_has_cov = false;
    const std::vector<cv::Point2d> *pe = edge_pts_[0];
    if (edge_pts_[1] &&
        (!pe || medianDistance(ef.ellipse, *edge_pts_[1]) < medianDistance(ef.ellipse, *pe)))
      pe = edge_pts_[1];
    if (pe) {
      r.has_cov = cov_est_.closedForm(*pe, ef.ellipse, cam_, R, sol[0][0].normal, 0.5 * w * side[0],
                                      P.covariance, cov_tmp_);
      r.center_cov = cov_tmp_.cov;
      r.alt_has_cov = cov_est_.closedForm(*pe, ef.ellipse, cam_, R, sol[0][1].normal,
                                          0.5 * w * side[1], P.covariance, cov_tmp_);
      r.alt_center_cov = cov_tmp_.cov;
    }
  }
  if (!(bp.center[2] >= P.min_distance_mm && bp.center[2] <= P.max_distance_mm))
    return;
  // Two-edge poses the band fit did not set: mean of the two edges' closed-form circle centres,
  // whose covariances (edges independent) average to a quarter of their sum.
  for (int b = 0; b < 2 && r.n_edges == 2 && edge_pts_[0] && edge_pts_[1]; ++b) {
    if (b == 0 ? r.has_cov : r.alt_has_cov)
      continue;
    cv::Matx33d c = cv::Matx33d::zeros();
    bool ok = true;
    for (int k = 0; k < 2 && ok; ++k) {
      ok = cov_est_.closedForm(*edge_pts_[k], r.edges[k].ellipse, cam_, R,
                               b == 0 ? bp.normal : bp.alt_normal, 0.0, P.covariance, cov_tmp_);
      c += 0.25 * cov_tmp_.cov;
    }
    (b == 0 ? r.has_cov : r.alt_has_cov) = ok;
    (b == 0 ? r.center_cov : r.alt_center_cov) = c;
  }
  r.has_pose = true;
  r.center = bp.center;
  r.normal = bp.normal;
  r.alt_center = bp.alt_center;
  r.alt_normal = bp.alt_normal;
  r.cue = bp.cue;
  r.branch_margin_deg = bp.cue == AmbiguityCue::BandEdges ? bp.margin_deg : 0;
  for (int k = 0; k < r.n_edges; ++k)
    r.edges[k].circle_center = sol[k][chosen[k]].center;
  r.image_center = projectUndistorted(cam_, r.center);
}

// A lone edge (the other one not segmented or not fitted: edge-on bands, a band running into the
// image border, the dark far half of an end-on ring) and its two closed-form poses: for each,
// the other edge circle lies one band width along the normal on the band's side. Its projection
// is searched in the image like any edge (sub-pixel points along it, over the lone edge's
// visible arc); a prediction is taken when >= predict_min_found of its samples lie within
// predict_tolerance_px of it and the other prediction finds fewer than half as many. The found
// points become the band's second edge, so the ring is then fitted like any two-edge band.
bool RingDetector::predictOtherEdge(RingDetection &r, const CirclePose s[2], const int side[2]) {
  const RingDetectorParams &P = params_;
  if (!img_ || !P.predict_edge || r.n_edges < 1)
    return false;
  const EdgeFit &ef = r.edges[0];
  // The lone edge's points: whichever edge point set lies on its ellipse.
  const std::vector<cv::Point2d> *own = nullptr;
  const std::vector<float> *own_contrast = nullptr;
  for (int k = 0; k < 2; ++k)
    if (edge_pts_[k] && edge_pts_[k]->size() >= 8 &&
        (!own || medianDistance(ef.ellipse, *edge_pts_[k]) < medianDistance(ef.ellipse, *own))) {
      own = edge_pts_[k];
      own_contrast = edge_contrast_[k];
    }
  if (!own || medianDistance(ef.ellipse, *own) > 1.0)
    return false;
  const double R = 0.5 * P.ring_diameter_mm, w = P.band_width_mm;
  double score[2] = {0, 0};
  Ellipse pred[2];
  for (int k = 0; k < 2; ++k) {
    predicted_[k].clear();
    predicted_contrast_[k].clear();
    if (!projectCircle(cam_, s[k].center + side[k] * w * s[k].normal, s[k].normal, R, pred[k]) ||
        !pred[k].valid())
      continue;
    // The lone edge's visible phases, on its own ellipse (the two edges of a band are nearly
    // similar ellipses, so a phase maps across; a thin predicted ellipse would see every point of
    // the other edge at phase ~ +-90 deg).
    phases_.clear();
    for (const auto &q : *own)
      phases_.push_back(ef.ellipse.phaseOf(q));
    double phi0, phi1;
    phaseRange(phases_, phi0, phi1);
    // Greenness around the predicted arc (raw pixels: the points' box, grown by the shift of
    // the ellipse and the search window).
    cv::Rect bb = pointsBox(*own);
    const int m =
        static_cast<int>(P.edges.half_window + 6 +
                         std::hypot(pred[k].cx - ef.ellipse.cx, pred[k].cy - ef.ellipse.cy) +
                         std::abs(pred[k].a - ef.ellipse.a));
    bb = cv::Rect(bb.x - m, bb.y - m, bb.width + 2 * m, bb.height + 2 * m) &
         cv::Rect(0, 0, img_->width, img_->height);
    if (bb.width < 4 || bb.height < 4)
      continue;
    green_blur_ = blurred_.over(*img_, bb);
    sub_.clear();
    sub_contrast_.clear();
    subpixelEdgesAlongEllipse(green_blur_, bb.tl(), pred[k], phi0, phi1,
                              have_cam_ ? &cam_ : nullptr, P.edges, sub_, nullptr, nullptr,
                              P.band_fit.contrast_weight_power > 0 ? &sub_contrast_ : nullptr,
                              &blurred_.greennessView());
    // Samples expected: the predicted arc's length inside the image (a band running out of the
    // image is not missing there).
    double inside = 0;
    cv::Point2d prev = pred[k].point(phi0);
    for (int i = 1; i <= 64; ++i) {
      const cv::Point2d q = pred[k].point(phi0 + (phi1 - phi0) * i / 64);
      if (q.x > 2 && q.y > 2 && q.x < img_->width - 2 && q.y < img_->height - 2)
        inside += cv::norm(q - prev);
      prev = q;
    }
    const double expected = std::max(8.0, inside / P.edges.spacing);
    for (size_t i = 0; i < sub_.size(); ++i)
      if (std::abs(orthogonalDistance(pred[k], sub_[i])) < P.predict_tolerance_px) {
        predicted_[k].push_back(sub_[i]);
        if (i < sub_contrast_.size())
          predicted_contrast_[k].push_back(sub_contrast_[i]);
      }
    score[k] = predicted_[k].size() / expected;
  }
  const int b = score[1] > score[0] ? 1 : 0;
  if (!(score[b] >= P.predict_min_found) || score[1 - b] >= 0.5 * score[b])
    return false;
  // The found points' own ellipse (for the residual and the closed form; the band fit then
  // uses the points).
  GeometricParams gp = P.geometric;
  gp.limits = edgeLimits(gp.limits);
  Ellipse e = pred[b];
  if (!refineEllipseGeometric(predicted_[b], e, gp, geo_))
    return false;
  EdgeFit check;
  check.rms = geo_.rms;
  check.inlier_ratio = geo_.inlier_ratio;
  check.arc_fraction = std::max(ef.arc_fraction, P.min_arc_fraction);
  if (!accepted(check))
    return false;
  stats_.edges_predicted++;
  EdgeFit &e2 = r.edges[1];
  e2 = EdgeFit();
  e2.ellipse = geo_.ellipse;
  e2.rms = geo_.rms;
  e2.inlier_ratio = geo_.inlier_ratio * std::min(1.0, score[b]);
  e2.arc_fraction = ef.arc_fraction;
  e2.points = static_cast<int>(predicted_[b].size());
  e2.mid_phase = ef.mid_phase;
  e2.band_inside = !ef.band_inside;
  r.n_edges = 2;
  r.fitted_center =
      0.5 * (cv::Point2d(ef.ellipse.cx, ef.ellipse.cy) + cv::Point2d(e2.ellipse.cx, e2.ellipse.cy));
  edge_pts_[0] = own;
  edge_pts_[1] = &predicted_[b];
  edge_contrast_[0] = own_contrast;
  edge_contrast_[1] = &predicted_contrast_[b];
  return true;
}

void RingDetector::resolveAndNumber(std::vector<RingDetection> &rings, int width, int height) {
  items_.resize(rings.size());
  for (size_t i = 0; i < rings.size(); ++i) {
    IdentityItem &it = items_[i];
    it = IdentityItem();
    it.px = rings[i].image_center;
    it.has3d = rings[i].has_pose;
    it.center = rings[i].center;
    it.size_px = 2 * rings[i].edges[0].ellipse.a;
  }
  IdentityParams ip = params_.identity;
  ip.width = width;
  ip.height = height;
  ip.green = &mask_;
  ip.green_step = std::max(1, params_.coarse_step);
  if (params_.max_rings > 0)
    ip.expected = params_.max_rings;
  if (img_ && have_cam_ && params_.base_from_tube)
    ip.tube_beyond = [&](int i, const cv::Point2d &away) {
      const RingDetection &r = rings[i];
      if (!r.has_pose)
        return 0;
      // The axis at the ring is its normal, signed to point away from the chain in the image.
      const cv::Vec3d c = r.center;
      const cv::Point2d dp = cam_.project(cv::Point3d(c + r.normal)) - cam_.project(cv::Point3d(c));
      const cv::Vec3d axis = dp.dot(away) >= 0 ? r.normal : -r.normal;
      const TubeBeyond t =
          tubeBeyond(*img_, cam_, c, axis, params_.ring_diameter_mm, params_.band_width_mm);
      return static_cast<int>(t);
    };
  identity_.assign(items_, ip);
  std::vector<int> byChain(rings.size());
  for (size_t i = 0; i < rings.size(); ++i) {
    rings[i].index = items_[i].index;
    rings[i].track_id = items_[i].track_id;
    byChain[items_[i].chain_pos] = static_cast<int>(i);
  }
  // Ambiguity: previous frame, then the neighbouring rings along the chain.
  auto apply = [this](RingDetection &r, const cv::Vec3d &prior, AmbiguityCue cue) {
    BandPose bp;
    bp.center = r.center;
    bp.normal = r.normal;
    bp.alt_center = r.alt_center;
    bp.alt_normal = r.alt_normal;
    chooseByPrior(bp, prior, cue);
    const bool swapped = bp.normal != r.normal;
    if (swapped) {
      stats_.carried_swaps += r.alt_age > 0;
      std::swap(r.center_cov, r.alt_center_cov);
      std::swap(r.has_cov, r.alt_has_cov);
      if (r.has_alt_edges && r.n_edges == 2)
        for (int k = 0; k < 2; ++k)
          std::swap(r.edges[k].ellipse, r.alt_edges[k]);
    }
    r.center = bp.center;
    r.normal = bp.normal;
    r.alt_center = bp.alt_center;
    r.alt_normal = bp.alt_normal;
    r.cue = cue;
    if (swapped)
      r.image_center = projectUndistorted(cam_, r.center);
    return swapped;
  };
  const RingDetectorParams &P = params_;
  auto swapBranch = [&](RingDetection &r, AmbiguityCue cue) {
    apply(r, r.alt_normal, cue);
    std::swap(r.branch_cost, r.alt_branch_cost);
  };
  const double logOverwhelming = std::log(std::max(1.0, P.overwhelming_cost_ratio));
  for (auto &r : rings) {
    cv::Vec3d prev;
    if (!r.has_pose || !identity_.previousNormal(r.track_id, prev))
      continue;
    if (r.cue == AmbiguityCue::None) {
      apply(r, prev, AmbiguityCue::PreviousFrame);
    } else {
      // Decided in this frame alone: keep the track's branch unless overwhelmed (see params).
      const double jump = axisAngleDeg(r.normal, prev);
      // (The closed-form margin is not evidence enough: the near-frontal tip ring at 170-179 mm
      // of the default scene has 20-30 deg of margin for the wrong branch.)
      const bool overwhelming = r.branch_cost > 0 && r.alt_branch_cost > 0 &&
                                r.alt_branch_cost > P.overwhelming_cost_ratio * r.branch_cost;
      if (jump > P.max_normal_jump_deg && axisAngleDeg(r.alt_normal, prev) < jump && !overwhelming)
        swapBranch(r, AmbiguityCue::PreviousFrame);
    }
    // Evidence over frames from the band-fit costs of both branches.
    if (r.branch_cost > 0 && r.alt_branch_cost > 0) {
      const double e = P.branch_evidence_decay * identity_.branchEvidence(r.track_id) +
                       std::log(r.branch_cost / r.alt_branch_cost);
      if (e > logOverwhelming) {
        swapBranch(r, AmbiguityCue::PreviousFrame);
        identity_.setBranchEvidence(r.track_id, 0);
      } else {
        identity_.setBranchEvidence(r.track_id, e);
      }
    }
  }
  const int n = static_cast<int>(rings.size());
  for (int k = 0; k < n; ++k) {
    RingDetection &r = rings[byChain[k]];
    if (!r.has_pose || r.cue == AmbiguityCue::None)
      continue;
    for (int s : {-1, 1}) {
      const int j = k + s;
      if (j < 0 || j >= n || !rings[byChain[j]].has_pose)
        continue;
      const cv::Vec3d chord = rings[byChain[j]].center - r.center;
      const double a = axisAngleDeg(r.normal, chord), b = axisAngleDeg(r.alt_normal, chord);
      if (a > P.max_chord_angle_deg && b < a - 20 &&
          !(r.branch_cost > 0 && r.alt_branch_cost > P.overwhelming_cost_ratio * r.branch_cost)) {
        swapBranch(r, AmbiguityCue::Neighbours);
        break;
      }
    }
  }
  for (int k = 0; k < n; ++k) {
    RingDetection &r = rings[byChain[k]];
    if (!r.has_pose || r.cue != AmbiguityCue::None)
      continue;
    // Nearest chain neighbour with a pose; resolved neighbours first.
    int nb = -1;
    for (int s : {-1, 1}) {
      const int j = k + s;
      if (j < 0 || j >= n || !rings[byChain[j]].has_pose)
        continue;
      if (nb < 0 || (rings[byChain[j]].cue != AmbiguityCue::None &&
                     rings[byChain[nb]].cue == AmbiguityCue::None))
        nb = byChain[j];
    }
    if (nb >= 0)
      apply(r, rings[nb].center - r.center, AmbiguityCue::Neighbours);
    else if (n == 1 || r.n_edges == 1)
      r.cue = AmbiguityCue::None;
  }
  // Orient normals from base to tip (by ring numbers, else chain order, else last frame).
  for (int k = 0; k < n; ++k) {
    RingDetection &r = rings[byChain[k]];
    if (!r.has_pose)
      continue;
    cv::Vec3d dir(0, 0, 0);
    for (int j = 0; j < n; ++j) {
      const RingDetection &o = rings[byChain[j]];
      if (j == k || !o.has_pose)
        continue;
      int order = 0;
      if (r.index >= 0 && o.index >= 0)
        order = o.index > r.index ? 1 : -1;
      else
        order = j > k ? 1 : -1;
      if (std::abs(j - k) == 1 || (r.index >= 0 && std::abs(o.index - r.index) == 1))
        dir += order * cv::normalize(o.center - r.center);
    }
    cv::Vec3d prev;
    if (cv::norm(dir) < 1e-9 && identity_.previousNormal(r.track_id, prev))
      dir = prev;
    if (cv::norm(dir) > 1e-9) {
      if (r.normal.dot(dir) < 0)
        r.normal = -r.normal;
      if (r.alt_normal.dot(dir) < 0)
        r.alt_normal = -r.alt_normal;
    }
    // Base-side edge first.
    if (r.n_edges == 2 && (r.edges[0].circle_center - r.center).dot(r.normal) >
                              (r.edges[1].circle_center - r.center).dot(r.normal))
      std::swap(r.edges[0], r.edges[1]);
    identity_.setNormal(r.track_id, r.normal);
    if (r.cue == AmbiguityCue::None)
      r.confidence *= 0.7;
  }
}

void RingDetector::detect(const ImageView &img, std::vector<RingDetection> &out) {
  out.clear();
  stats_ = DetectorStats();
  if (!img.valid()) {
    prev_edges_.clear();
    prev_bands_.clear();
    return;
  }
  const RingDetectorParams &P = params_;
  img_ = &img;
  blurred_.reset(); // a new frame: no greenness to reuse
  blurred_.setLumaWeight(P.edge_luma_weight);
  const int step = std::max(1, P.coarse_step);
  // Coarse to fine: the mask at 1/step only in tiles near green (speed; same mask). Without the
  // dark rule: it only re-segments candidates whose edges failed (retryDark).
  GreenThresholds bright = P.colour;
  bright.dark_margin = 0;
  greenMaskTiled(img, bright, step, 64, mask_, mask_coarse_, mask_tiles_);
  findBandCandidates(mask_, step, cv::Point(0, 0), P.rules, cands_, &stats_.rejects);
  stats_.candidates = static_cast<int>(cands_.size());
  // Fit every edge of every candidate, then pool the edges of bands cut into pieces.
  n_work_ = 0;
  for (size_t ci = 0; ci < cands_.size(); ++ci)
    fitCandidateEdges(img, ci);
  // The dark rule's mask in the tiles the ordinary coarse pass marked. Candidates with fewer than
  // two accepted edges take its region over theirs (retryDark); its regions that meet no ordinary
  // candidate are bands in shade throughout, fitted with the dark sub-pixel levels. After every
  // other fit; each edge's draws come from its own contour (fitEdge), so no other edge's change.
  if (P.colour.dark_margin > 0) {
    greenMaskInTiles(img, P.colour, step, 64, mask_tiles_, dark_full_, true, false);
    findBandCandidates(dark_full_, step, cv::Point(0, 0), P.rules, dark_cands_);
    dark_used_.assign(dark_cands_.size(), 0);
    const size_t nc = cands_.size();
    for (size_t ci = 0; ci < nc; ++ci)
      if (!hasEdgePair(ci))
        retryDark(img, ci);
    for (size_t d = 0; d < dark_cands_.size() && P.dark_candidates; ++d) {
      bool meets = dark_used_[d] != 0;
      for (size_t ci = 0; ci < nc && !meets; ++ci)
        meets = (cands_[ci].bbox & dark_cands_[d].bbox).area() > 0;
      if (meets)
        continue;
      stats_.dark_only++;
      cands_.push_back(dark_cands_[d]);
      const size_t ci = cands_.size() - 1;
      const EdgeSearchParams ordinary = params_.edges;
      params_.edges.min_band_level = P.dark_min_band_level;
      params_.edges.min_contrast = P.dark_min_contrast;
      fitCandidateEdges(img, ci);
      params_.edges = ordinary;
    }
  }
  mergeEdges();
  // Rings: candidates that share an edge are one band.
  std::vector<int> candGroup(cands_.size());
  for (size_t i = 0; i < cands_.size(); ++i)
    candGroup[i] = static_cast<int>(i);
  for (size_t i = 0; i < n_work_; ++i) {
    const int r = findRoot(edge_group_, static_cast<int>(i));
    candGroup[findRoot(candGroup, work_[i].cand)] = findRoot(candGroup, work_[r].cand);
  }
  for (size_t g = 0; g < cands_.size(); ++g) {
    if (findRoot(candGroup, static_cast<int>(g)) != static_cast<int>(g))
      continue;
    // The band's distinct edges (roots of edge groups), largest first.
    int best[2] = {-1, -1};
    for (size_t i = 0; i < n_work_; ++i) {
      if (findRoot(edge_group_, static_cast<int>(i)) != static_cast<int>(i) ||
          work_[i].pts.empty() || findRoot(candGroup, work_[i].cand) != static_cast<int>(g) ||
          !accepted(work_[i].fit))
        continue;
      stats_.edges_accepted++;
      const int np = work_[i].fit.points;
      if (best[0] < 0 || np > work_[best[0]].fit.points) {
        best[1] = best[0];
        best[0] = static_cast<int>(i);
      } else if (best[1] < 0 || np > work_[best[1]].fit.points) {
        best[1] = static_cast<int>(i);
      }
    }
    RingDetection r;
    r.undistorted = have_cam_ && cam_.hasDistortion();
    for (int k = 0; k < 2; ++k)
      if (best[k] >= 0)
        r.edges[r.n_edges++] = work_[best[k]].fit;
    if (r.n_edges == 0)
      continue;
    if (r.n_edges == 2) {
      // Not two edges of one band: sizes far apart, or the green on the same side of both (a
      // band lies inside one edge's ellipse and outside the other's; both halves of a filled
      // green blob's outline have it inside). Keep the longer arc.
      if (!edgesPair(r.edges[0], r.edges[1])) {
        const int worse = r.edges[1].arc_fraction * r.edges[1].inlier_ratio >
                                  r.edges[0].arc_fraction * r.edges[0].inlier_ratio
                              ? 0
                              : 1;
        // Refit the worse edge to pair (not an edge pooled from several pieces: its points are
        // not one contour's).
        bool pooled = false;
        for (size_t i = 0; i < n_work_ && !pooled; ++i)
          pooled = static_cast<int>(i) != best[worse] &&
                   findRoot(edge_group_, static_cast<int>(i)) == best[worse];
        if (P.pair_refit && P.other_starts && !pooled &&
            refitToPair(img, work_[best[worse]], r.edges[1 - worse]))
          r.edges[worse] = work_[best[worse]].fit;
        else {
          if (worse == 0)
            r.edges[0] = r.edges[1];
          r.n_edges = 1;
        }
      }
    }
    // A lone edge may still become a band: its other edge predicted and found (poseOf).
    const bool mayPredict = have_cam_ && P.predict_edge && P.band_refine && r.n_edges == 1;
    if (r.n_edges < P.min_edges && !mayPredict)
      continue;
    if (r.n_edges == 1 && (r.edges[0].arc_fraction < 1.5 * P.min_arc_fraction ||
                           r.edges[0].inlier_ratio < std::min(0.9, P.min_inlier_ratio + 0.1)))
      continue; // a lone edge must be convincing on its own
    r.image_center = {0, 0};
    for (int k = 0; k < r.n_edges; ++k)
      r.image_center +=
          cv::Point2d(r.edges[k].ellipse.cx, r.edges[k].ellipse.cy) * (1.0 / r.n_edges);
    r.fitted_center = r.image_center;
    r.n_own_edges = r.n_edges;
    for (int k = 0; k < r.n_edges; ++k)
      r.own_edges[k] = r.edges[k].ellipse;
    edge_pts_[0] = best[0] >= 0 ? &work_[best[0]].pts : nullptr;
    edge_pts_[1] = best[1] >= 0 ? &work_[best[1]].pts : nullptr;
    edge_contrast_[0] = best[0] >= 0 ? &work_[best[0]].contrast : nullptr;
    edge_contrast_[1] = best[1] >= 0 ? &work_[best[1]].contrast : nullptr;
    if (have_cam_) {
      poseOf(r);
      if (!r.has_pose)
        continue;
    }
    double rms = 0, inl = 0, arc = 0;
    for (int k = 0; k < r.n_edges; ++k) {
      rms = std::max(rms, r.edges[k].rms);
      inl += r.edges[k].inlier_ratio / r.n_edges;
      arc = std::max(arc, r.edges[k].arc_fraction);
    }
    r.residual_px = rms;
    r.inlier_ratio = inl;
    r.arc_fraction = arc;
    const double qf = std::exp(-0.5 * (rms / P.max_residual_px) * (rms / P.max_residual_px));
    r.confidence = qf * inl * std::min(1.0, arc / 0.4) * (r.n_edges == 2 ? 1.0 : 0.75);
    out.push_back(r);
  }
  if (P.max_rings > 0 && static_cast<int>(out.size()) > P.max_rings) {
    std::sort(out.begin(), out.end(), [](const RingDetection &a, const RingDetection &b) {
      return a.confidence > b.confidence;
    });
    out.resize(P.max_rings);
  }
  resolveAndNumber(out, img.width, img.height);
  // Ambiguity branches not clearly separated: a wrong branch is a discrete error of the size of
  // the branches' spread, which the centre covariance must then contain (center_covariance.h).
  for (auto &r : out)
    if (r.has_pose && r.has_cov &&
        !branchesSeparated(r.branch_cost, r.alt_branch_cost,
                           r.cue == AmbiguityCue::BandEdges ? r.branch_margin_deg : 0.0,
                           P.covariance)) {
      r.center_cov = branchInflation(r.center_cov, r.center, r.alt_center, P.covariance);
      r.branch_inflated = true;
    }
  // An indeterminate band fit (band_indeterminate_spread): the ring is reported without a pose;
  // its rough pose served the chain and the numbering only.
  for (auto &r : out)
    if (r.pose_indeterminate) {
      r.has_pose = false;
      // Pixels only: the edges' own centre, not the projection of a rough pose the data did
      // not fix (a border band's was 48 px off, test_ring_far).
      r.image_center = r.fitted_center;
      r.has_cov = r.alt_has_cov = false; // no pose, no covariance of it
      stats_.indeterminate++;
    }
  std::sort(out.begin(), out.end(), [](const RingDetection &a, const RingDetection &b) {
    const int ia = a.index < 0 ? 1 << 20 : a.index, ib = b.index < 0 ? 1 << 20 : b.index;
    return ia < ib;
  });
  stats_.rings = static_cast<int>(out.size());
  prev_edges_.clear();
  // Only rings with a pose: the edges of a ring whose pose the data did not fix (far, short
  // arcs) are searched afresh in the next frame.
  for (const auto &r : out) {
    if (!r.has_pose)
      continue;
    if (r.has_cov) { // the largest eigenvalue of the (symmetric) covariance
      cv::Matx31d ev;
      cv::eigen(r.center_cov, ev);
      if (ev(0) > P.predict_max_sigma_mm * P.predict_max_sigma_mm)
        continue;
    }
    for (int k = 0; k < r.n_own_edges; ++k)
      if (r.own_edges[k].b >= P.predict_min_axis_ratio * r.own_edges[k].a)
        prev_edges_.push_back(r.own_edges[k]);
  }
  prev_bands_.clear();
  for (const auto &r : out)
    if (r.has_pose && r.alt_tried && r.branch_cost > 0)
      prev_bands_.push_back({r.center, r.normal, r.alt_center, r.alt_normal, r.alt_center_cov,
                             r.alt_has_cov, r.alt_minimum_near, r.branch_cost, r.alt_branch_cost,
                             identity_.branchEvidence(r.track_id), r.alt_age});
}

} // namespace ring
} // namespace sf
