// ringdetect's whole algorithm on one frame: green mask -> band contours -> convex/concave
// split -> RANSAC ellipse per part -> sub-pixel edge points + geometric refinement (in
// undistorted coordinates) -> circle poses -> ambiguity -> ring numbers over frames.
// Holds every scratch buffer, so a frame allocates nothing once sizes are stable.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include <opencv2/core.hpp>

#include "common/camera_model.h"
#include "ring/band_contours.h"
#include "ring/band_fit.h"
#include "ring/band_pose.h"
#include "ring/center_covariance.h"
#include "ring/edge_prediction.h"
#include "ring/ellipse_fit.h"
#include "ring/green_mask.h"
#include "ring/image_view.h"
#include "ring/ring_identity.h"
#include "ring/subpixel_edges.h"

namespace sf {
namespace ring {

struct RingDetectorParams {
  // Value threshold 15 (not GreenThresholds' 35): far rings under the endoscope's point light are
  // dark (G ~ 20-35 DN at 90-170 mm when exposed for 40-60 mm) yet clearly green at 2 DN noise.
  // Below it the dark rule (green_mask.h; 4 DN of the 2x2 mean is 2.8 sigma at 2 DN sensor
  // noise) can re-segment a band whose edges failed (dark_retry_min_growth): the shaded ends of
  // near-frontal bands at 86-95 mm are G ~ 8-14 DN. Off by default (dark_margin 0), see there.
  GreenThresholds colour = [] {
    GreenThresholds t;
    t.val_min = 15.0;
    t.dark_margin = 4.0;
    return t;
  }();
  BandRules rules;
  // A band candidate with fewer than two accepted edge fits takes the region of the dark rule's
  // mask (colour, dark_margin > 0) that holds it, and its edges are fitted afresh, when that
  // region is at least this factor larger in area: a near-frontal band whose bright part is a
  // short arc (edge fits 17 % small or failed) gets its shaded ends back. Only then: with the
  // dark rule in the whole mask, the shaded, thinning ends of such crescents also moved fits that
  // had been right (benchmark: a 95 mm ring 0.42 -> 1.85 mm off, one edge 12.8 px).
  double dark_retry_min_growth = 1.1;
  // Regions of the dark rule's mask (computed in the tiles marked by the ordinary mask's coarse
  // pass) that meet no ordinary candidate are bands in shade throughout (a near-frontal band at
  // 86 mm, G ~ 8-13 DN, R and B ~ 1-4 DN): candidates of their own, fitted after all others with
  // the sub-pixel levels below: the greenness of such a band is ~15 (the ordinary
  // min_band_level 20 drops it); after the sigma-0.8 blur the greenness noise at 2 DN sensor
  // noise is ~1.7, so a band level of 8 and a contrast of 10 are still > 4 sigma.
  bool dark_candidates = true;
  double dark_min_band_level = 8.0;
  double dark_min_contrast = 10.0;
  // An edge whose RANSAC winner gives no accepted fit is refined from the runner-up hypotheses
  // and the Taubin fit of all its points too (refitFromOtherStarts). Benchmark, five seeds:
  // detection 115/114/114/113/115 -> 116/115/115/113/116 of 116. Alone it made ring-free frames
  // dearer (the green-ish instrument's outlines got refits: 49 -> 73 M instructions per frame);
  // the band-thickness rule below keeps such starts out (14 M with both rules).
  bool other_starts = true;
  // Two accepted edges of one band that do not pair (edgesPair: sizes too far apart, or the band
  // on the same side of both): the worse one (shorter arc x inlier ratio) is refined from its
  // other starts too, and a fit that pairs with the better edge replaces it. The case: an edge-on
  // band (b/a 0.04) in UYVY with low-passed chroma whose thin edge's fit took a 0.20 arc of a
  // 1.7x too large ellipse, and the band was lost. Needs other_starts.
  bool pair_refit = true;
  // Two edges are one band's only when their semi-major axes are within this ratio: a band's two
  // edge circles are the band width w apart in depth at most, so their images' ratio is >=
  // z / (z + w), above 0.8 down to z = 4 w (12 mm for the default 3 mm band). A candidate
  // without such a pair takes the dark retry; 0.6 let a wrong pair (0.69) block it and lost a
  // 95 mm border band.
  double min_edge_size_ratio = 0.8;
  RansacParams ransac;
  GeometricParams geometric;
  EdgeSearchParams edges;
  // The sub-pixel edge search's image is greenness + edge_luma_weight x darkness (edgeImage in
  // green_mask.h): the band edge's brightness step joins its colour step; each point must still
  // have a green band side in the greenness (subpixelEdgesAlongEllipse's band_check). Benchmark
  // (twelfth session, arm scenes, half arcs over the whole set, five RANSAC seeds): weight 0
  // 0.388-0.447 px, 2 0.278-0.315 px, 2.5 and 3 up to 0.93-0.95 px (one band's pose wrong with
  // two seeds); 3-D centre at 40-80 mm 0.075-0.078 -> 0.042-0.044 mm (docs/ringdetect.md).
  // 0: greenness alone (the former image).
  double edge_luma_weight = 2.0;
  IdentityParams identity;
  int coarse_step = 2;            // the mask and contours run at 1/coarse_step resolution
  double max_residual_px = 0.6;   // acceptance: RMS orthogonal residual of an edge fit
  double min_inlier_ratio = 0.6;  // acceptance: inlier fraction of an edge's points
  double min_arc_fraction = 0.15; // acceptance: covered fraction of an edge's circumference
  // Speed: a closed edge (region with a hole) whose RANSAC ellipse has b/a below this is
  // dropped before the sub-pixel passes (the green-ish instrument's outlines; see fitEdge).
  double min_closed_axis_ratio = 0.07;
  // Speed: an edge start (RANSAC's winner, a runner-up, last frame's edge) is dropped before the
  // sub-pixel passes when its candidate's mean thickness (2 area / perimeter, band_contours.h) is
  // below this fraction of the width of the band such an edge bounds (RingDetector::bandWidthPx,
  // from ring_diameter_mm and band_width_mm). Across its width a band has one surface normal
  // (no shading there), and the facing half of a convex band is not hidden by its own tube, so a
  // band piece at least as long as wide has a mean thickness of at least half its mean width;
  // the coarse mask and the start's size leave true pieces as low as 0.25-0.35 of it (0.35 lost
  // a ring on the benchmark), the green-ish instrument's outlines and fringes under needle starts
  // (a 400-1000 px, b/a 0.03-0.07) are at 0.02-0.16: 0.25 lies between. 0: off.
  double min_band_thickness_fraction = 0.25;
  // Speed: nor does RANSAC draw its retry rounds (RansacParams::retry_sample_fraction) for an edge
  // whose candidate is thinner than this fraction of (w / R) x half the longest side of the
  // edge's box: the rounds are for the thin edges of edge-on bands, whose regions are as thick as
  // that (RingDetector::thinRegionForRetry). 0: off.
  double min_retry_thickness_fraction = 0.5;
  double ring_diameter_mm = 15.0;
  double band_width_mm = 3.0;
  double max_band_score = 25.0; // two-edge consistency limit (deg-equivalent, see band_pose.h)
  double min_margin_deg = 2.0;  // two-edge decision needs this margin over the runner-up
  double min_distance_mm = 5.0; // plausible ring distances from the camera
  double max_distance_mm = 1000.0;
  // Expected number of rings (3 on the two-segment arm): keep the best N, number them 0..N-1
  // (0 = unknown: no limit, numbers only when the base end of the chain is seen).
  int max_rings = 3;
  // base_side Auto with no track: the end beyond whose ring the arm's tube is seen to continue
  // (mount, shaft) is the base (tube_continuation.h); the border rule decides otherwise.
  bool base_from_tube = true;
  int min_edges = 2;        // 2: a ring needs both band edges (1: a lone convincing edge will do)
  bool refine_twice = true; // resample the edges along the refined ellipse once more
  // px of arc between edge points in the first of two passes. 3 is 25 % faster but, on the
  // benchmark, flips one grazing 70-80 mm ring's fit (normal RMS there 1.4 -> 3.4 deg): off.
  double first_pass_spacing = 1.0;
  // Joint 3-D fit of the band (band_fit.h): both edges as projections of one band model
  // (centre, normal, half-bend; known R and w), started from both ambiguity branches.
  bool band_refine = true;
  // Speed: the joint fit also starts from the other ambiguity branch only when the closed-form
  // margin of the chosen one is below this (deg): on the benchmark it won only below 14 deg.
  double alt_fit_max_margin_deg = 20.0;
  BandFitParams band_fit;
  // Speed: a tracked ring whose branch is settled fits the other branch only every
  // alt_refit_frames frames (1: every frame) and carries its last cost ratio, centre, normal and
  // covariance in between (RingDetector::settledBand lists the conditions). A frame with the
  // chosen fit's cost changed by more than alt_skip_max_cost_change x, or its normal by more than
  // alt_skip_max_normal_change_deg since the last frame, refits it.
  int alt_refit_frames = 3;
  double alt_skip_max_cost_change = 2.0;
  double alt_skip_max_normal_change_deg = 5.0;
  // ... and only while the track's branch evidence is at least this many log(overwhelming cost
  // ratio) below the swap threshold (1: evidence <= 0, i.e. no net evidence for the other).
  double alt_skip_evidence_margin = 1.0;
  // Temporal ambiguity: a tracked ring keeps the branch of its previous normal when the chosen
  // one turned by more than max_normal_jump_deg since the last frame (implausible on a smooth
  // motion) and the other branch is closer to it, unless the evidence against it is
  // overwhelming: its band fit costs overwhelming_cost_ratio x the chosen one.
  double max_normal_jump_deg = 20.0;
  double overwhelming_cost_ratio = 4.0;
  // With both band-fit costs, the track accumulates log(cost of its branch / cost of the other)
  // over frames (x branch_evidence_decay per frame) and changes branch when the sum exceeds
  // log(overwhelming_cost_ratio): a cost ratio of 0.6-0.9 is no decision in one frame (the
  // grazing base ring), but it is when it persists.
  double branch_evidence_decay = 0.9;
  // Chord plausibility (also over a track's branch): a normal more than max_chord_angle_deg from
  // the chord to the neighbouring ring, whose other branch is 20 deg closer to it, takes the other
  // branch (the arm's segments bend by less than twice this between neighbouring rings).
  double max_chord_angle_deg = 50.0;
  // A band whose joint fit, started from several poses, ends in minima of one branch more than
  // band_indeterminate_spread x the distance apart with costs within
  // band_indeterminate_cost_ratio of the best is not determined by its edge points: no pose is
  // given (the ring is reported in pixels only, has_pose false and pose_indeterminate true). On the
  // benchmark: a far ring at 155 mm (arcs 0.2-0.28), minima 5 mm apart, cost ratio 1.15, both
  // 2.5-3 mm off.
  double band_indeterminate_spread = 0.01;
  double band_indeterminate_cost_ratio = 1.5;
  // > 0: such a minimum counts only when it also lies outside the fit's chi^2_3 ellipsoid of this
  // squared Mahalanobis distance (11.34: 99 %) of the calibrated centre covariance, i.e. where
  // the covariance does not already report the spread (0: distance alone, the default).
  double band_indeterminate_chi2 = 0;
  // > 0: nor when the fit's own centre covariance (the model's, without CovarianceParams::
  // calibration, and before the branch ambiguity's inflation) has a largest standard deviation
  // above this fraction of the distance: one minimum the points hardly fix.
  double band_max_sigma_fraction = 0;
  // The centre covariance of a contrast-weighted band fit with the fit's weights (true) or with
  // equal weights at the weighted fit's optimum (false).
  bool covariance_weights = false;
  // With the contrast weights: the reported centre covariance is that of an equal-weight fit
  // refitted from the weighted one (see refineBand).
  bool covariance_from_equal_fit = false;
  // Nor is it when the best fit leaves more than 1 - min_band_inlier_ratio of the points more
  // than BandFitParams::inlier_px from the model (the points are not one band's two edges).
  double min_band_inlier_ratio = 0.9;
  // > 0: the chosen band fit is refitted with each edge point weighed by (d / outline_weight_px)^2
  // (at least outline_weight_floor, at most 1), d its image distance from the tube's outline under
  // that fit (edgeOutlineDistancePx). Points near the outline are located worse: the half-arc
  // diagnosis (RING_BENCH_HALFARC) measured their offsets from the true edge at 0.50 px RMS within
  // 2 px of it, 0.15 at 2-4, 0.094 at 4-6, 0.066 at 8-10 and 0.039 beyond 14 px, whose inverse
  // mean squares follow (d / D)^2 with D 11.6-15.7 px over the bins below 12 px, hence 12 px
  // where it is used. 0: off, the default: at 12 px the benchmark's half arcs meet their goal, but
  // the whole chain's alarm-delay benchmark then alarms one frame late on 2 of 6 noise seeds
  // (docs/ringdetect.md, fifteenth session). Not with the contrast weights (contrastWeighted()),
  // which weigh the same points by another rule.
  double outline_weight_px = 0.0;
  double outline_weight_floor = 0.05;
  // A lone or inconsistent edge: predict the other one from the band width and search it in the
  // image (RingDetector::predictOtherEdge); taken when this fraction of its samples is found.
  bool predict_edge = true;
  double predict_min_found = 0.6;
  double predict_tolerance_px = 2.0; // the lone edge's own fit error moves the prediction
  // Centre covariance of each pose (center_covariance.h) and its ambiguity inflation.
  CovarianceParams covariance;
  // Video: an edge that last frame's rings (with a pose) explain (edge_prediction.h) starts
  // from that edge as fitted last frame, moved by the motion, instead of RANSAC, with
  // predicted_passes sub-pixel passes (the full path makes two: the first only places the
  // ellipse for the second). On by default since the RANSAC draws come from each edge's own
  // contour: the edges that are searched afresh get the same fits as without it (before, they
  // got other draws, and marginal rings came and went with them).
  bool temporal_start = true;
  EdgePredictionParams prediction;
  int predicted_passes = 1;
  // Only rings whose centre the data fix (largest standard deviation of the centre covariance
  // at most this, mm) seed next frame's edges: a loose pose has loose edges (near-frontal or far
  // bands), and one search pass from them can settle on a wrong edge (a near-frontal band at
  // 95 mm, its edges 2 px off, came out 12.9 px off in the next frame).
  double predict_max_sigma_mm = 1.0;
  // Nor do edges thinner than this (b/a): under a small turn a thin ellipse's minor axis changes
  // by a large fraction, which a moved prediction does not follow (edge-on bands at 65-95 mm came
  // out 0.95-1.2 px off after one pass from it, 0.75 px after two, 0.5-0.7 px searched afresh).
  double predict_min_axis_ratio = 0.15;
};

// The contrast-weighted band fit (BandFitParams::contrast_weight_power 2) with the pose rules
// that go with it: the indeterminate-minima rule in the covariance's terms (chi^2 11.34, cost
// ratio 1.4) and the covariance rule (1.5 % of the distance). Not the default: on the benchmark
// it lowers the half-arc and 3-D centre errors (docs/ringdetect.md, tenth session), but in the
// whole chain's alarm-delay benchmark one smoothed alarm comes a frame later, and a centre
// covariance calibrated to the weighted fit (factor 1.5) leaves an edge-on band's outlier pose at
// 4.7 sigma; see there.
inline RingDetectorParams contrastWeighted(RingDetectorParams p) {
  p.band_fit.contrast_weight_power = 2.0;
  p.band_indeterminate_cost_ratio = 1.4;
  p.band_indeterminate_chi2 = 11.34;
  p.band_max_sigma_fraction = 0.015;
  p.covariance_from_equal_fit = true;
  return p;
}

struct EdgeFit {
  Ellipse ellipse; // undistorted, edge-based pixels
  double rms = 0;  // px
  double inlier_ratio = 0;
  double arc_fraction = 0;
  int points = 0;
  bool band_inside = false; // the band lies inside this ellipse
  double mid_phase = 0;     // phase at the middle of the visible arc
  cv::Vec3d circle_center;  // centre of this edge's circle in the chosen pose (mm)
};

struct RingDetection {
  int index = -1;
  unsigned track_id = 0;
  int n_edges = 0;
  EdgeFit edges[2];
  bool undistorted = false;
  double residual_px = 0, inlier_ratio = 0, arc_fraction = 0, confidence = 0;
  bool has_pose = false;
  cv::Vec3d center, normal, alt_center, alt_normal;
  AmbiguityCue cue = AmbiguityCue::None;
  cv::Point2d image_center; // projection of the 3-D centre (with pose), else mean ellipse centre
  // Mean centre of the edge ellipses as fitted to their own points (a predicted edge's too):
  // image_center of a ring without a pose, also when its band fit ran and was indeterminate.
  cv::Point2d fitted_center;
  // Joint band-fit cost of the chosen and the other ambiguity branch (-1: not fitted), and the
  // closed-form two-edge margin (deg, 0 when the edges did not decide).
  double branch_cost = -1, alt_branch_cost = -1, branch_margin_deg = 0;
  // The band fit found distinct minima of similar cost (band_indeterminate_spread): the edge
  // points do not fix the pose, so none is reported (has_pose false; the edges stay).
  bool pose_indeterminate = false;
  // The edges as fitted on their own, before the band fit replaced them with its projections
  // (the start of next frame's edge fits: temporal_start).
  Ellipse own_edges[2];
  int n_own_edges = 0;
  // The other branch's reported edges (the projections of its fitted edge circles, when its
  // band fit ran in this frame), so that a later change of branch (previous frame, chain
  // neighbours) reports the edges and image_center that go with the pose.
  Ellipse alt_edges[2];
  bool has_alt_edges = false;
  // Covariance of center and of alt_center (mm^2, camera frame; center_covariance.h): from
  // the band fit, else from the closed form. center_cov includes the ambiguity inflation when
  // the branches are not clearly separated (branch_inflated).
  bool has_cov = false, alt_has_cov = false, branch_inflated = false;
  cv::Matx33d center_cov = cv::Matx33d::zeros(), alt_center_cov = cv::Matx33d::zeros();
  // The other branch's joint fit: tried in this frame or carried (alt_age > 0: frames since it
  // was last fitted; alt_refit_frames), and whether one of its minima lay within 15 deg of the
  // chosen normal (then the indeterminate rule needs it every frame).
  bool alt_tried = false, alt_minimum_near = false;
  int alt_age = 0;
};

struct DetectorStats {
  int candidates = 0;
  int edges_fitted = 0;
  int edges_restarted = 0;    // other starts refined after the RANSAC winner's fit was rejected
  int starts_refined = 0;     // edge starts given the sub-pixel passes (refineEdge)
  int starts_thin_region = 0; // edge starts dropped by the band-thickness rule before them
  int hypotheses = 0;         // RANSAC hypotheses drawn, retry rounds included
  int edges_accepted = 0;
  int rings = 0;
  int indeterminate = 0;         // rings reported without a pose: pose_indeterminate
  int uncertain = 0;             // of those: the covariance rule (band_max_sigma_fraction)
  int edges_predicted = 0;       // second edges predicted from the band width and found
  int edges_predicted_start = 0; // edges refined from last frame's edge (temporal_start)
  int alt_fits = 0;              // other-branch band fits run (refineBand)
  int alt_fits_carried = 0;      // other-branch band fits carried from last frame instead
  int carried_swaps = 0;         // branch swaps of rings whose other branch was carried
  int dark_retries = 0;          // candidates re-segmented with the dark rule and refitted
  int dark_only = 0;             // candidates only the dark rule's mask has
  int pair_refits = 0;           // edges refitted to pair with their band's other edge (won)
  int outline_refits = 0;        // band fits refitted with the outline weights (outline_weight_px)
  BandRejects rejects;
};

class RingDetector {
public:
  RingDetector();
  void setParams(const RingDetectorParams &p) { params_ = p; }
  const RingDetectorParams &params() const { return params_; }
  // Calibration (null or invalid: pixels only, no pose).
  void setCamera(const CameraModel *cam);
  void reset();
  // Seed of the RANSAC hypotheses, mixed with each edge's own contour points (an edge's draws
  // do not depend on other edges or on earlier frames): runs are repeatable; the benchmark
  // varies it to show how much its figures depend on the draws.
  void setSeed(std::uint32_t s) {
    seed_ = s;
    rng_.seed(s);
  }
  // Drops last frame's edges (temporal_start): the next frame is searched as a first frame.
  void forgetLastFrame() {
    prev_edges_.clear();
    prev_bands_.clear();
  }
  void detect(const ImageView &img, std::vector<RingDetection> &out);
  const cv::Mat &coarseMask() const { return mask_; }
  const DetectorStats &stats() const { return stats_; }

private:
  struct EdgeWork {
    EdgeFit fit;
    std::vector<cv::Point2d> pts; // sub-pixel edge points (undistorted)
    std::vector<float> contrast;  // per point: the edge locator's contrast (band-fit weights)
    int cand = -1;
    int k = -1; // which of its candidate's two edge contours
    bool closed = false;
  };
  bool fitEdge(const ImageView &img, const std::vector<cv::Point2d> &pts, bool closed,
               EdgeWork &out);
  bool refineEdge(const ImageView &img, const std::vector<cv::Point2d> &pts, bool closed, Ellipse e,
                  int passes, EdgeWork &out);
  bool refitFromOtherStarts(const ImageView &img, const std::vector<cv::Point2d> &pts, bool closed,
                            bool have, EdgeWork &w, const EdgeFit *partner = nullptr);
  bool refitToPair(const ImageView &img, EdgeWork &w, const EdgeFit &partner);
  bool drawEdge(const std::vector<cv::Point2d> &pts, const EdgeWork &w);
  EllipseLimits edgeLimits(EllipseLimits base) const;
  bool accepted(const EdgeFit &f) const;
  double bandWidthPx(const Ellipse &e) const; // over phases_
  void phasesNear(const Ellipse &e, double thr);
  bool thinRegionForRetry(const std::vector<cv::Point2d> &pts, const EdgeWork &w) const;
  bool edgesPair(const EdgeFit &a, const EdgeFit &b) const;
  bool hasEdgePair(size_t ci) const;
  void mergeEdges();
  bool refitMerged(EdgeWork &w);
  void poseOf(RingDetection &r);
  bool refineBand(RingDetection &r, BandPose &bp, CirclePose sol[2][2], const int chosen[2],
                  double *rms = nullptr, double *inliers = nullptr);
  bool outlineWeightedRefit(BandFitResult &f, const int side[2]);
  void resolveAndNumber(std::vector<RingDetection> &rings, int width, int height);

  RingDetectorParams params_;
  BandFitResult equal_fit_;                       // covariance_from_equal_fit
  BandFitResult outline_fit_, outline_equal_fit_; // outline_weight_px
  std::vector<float> outline_w_[2];
  CameraModel cam_;
  bool have_cam_ = false;
  std::uint32_t seed_ = 12345u;
  std::mt19937 rng_;
  RingIdentity identity_;
  BandFitter fitter_;
  CenterCovarianceEstimator cov_est_;
  CenterCovariance cov_tmp_;
  DetectorStats stats_;
  // scratch
  cv::Mat mask_, green_blur_, mask_coarse_;
  BlurredGreenness blurred_; // green_blur_ is a view of it
  std::vector<std::uint8_t> mask_tiles_;
  std::vector<BandCandidate> cands_;
  // The dark rule's mask (in the ordinary mask's tiles), its regions and which of them a
  // candidate took over (retryDark).
  cv::Mat dark_full_;
  std::vector<BandCandidate> dark_cands_;
  std::vector<std::uint8_t> dark_used_;
  bool retryDark(const ImageView &img, size_t ci);
  void fitCandidateEdges(const ImageView &img, size_t ci);
  std::vector<cv::Point2d> und_, sub_;
  std::vector<float> sub_contrast_;
  std::vector<double> phases_;
  RansacResult ransac_;
  std::vector<Ellipse> starts_; // refitFromOtherStarts
  EdgeWork alt_work_;
  GeometricResult geo_;
  std::vector<IdentityItem> items_;
  std::vector<EdgeWork> work_;
  size_t n_work_ = 0;
  std::vector<int> edge_group_;
  const std::vector<cv::Point2d> *edge_pts_[2] = {nullptr, nullptr}; // of the ring in poseOf
  const std::vector<float> *edge_contrast_[2] = {nullptr, nullptr};  // beside edge_pts_
  bool band_indeterminate_ = false;                                  // set by refineBand
  bool predictOtherEdge(RingDetection &r, const CirclePose s[2], const int side[2]);
  const ImageView *img_ = nullptr; // the frame being detected
  bool predicting_ = false;
  std::vector<cv::Point2d> predicted_[2];
  std::vector<float> predicted_contrast_[2];
  std::vector<Ellipse> prev_edges_; // edges of last frame's rings (temporal_start)
  // Last frame's band-fitted rings, for carrying the other branch's fit (alt_refit_frames).
  struct PrevBand {
    cv::Vec3d center, normal, alt_center, alt_normal;
    cv::Matx33d alt_cov;
    bool alt_has_cov, alt_minimum_near;
    double cost, alt_cost, evidence;
    int alt_age;
  };
  std::vector<PrevBand> prev_bands_;
  const PrevBand *settledBand(const BandFitResult &f) const;
  EdgePrediction prediction_;
};

const char *ambiguityCueName(AmbiguityCue c);

} // namespace ring
} // namespace sf
