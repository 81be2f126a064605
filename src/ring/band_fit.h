// Step 6c of ringdetect: one model for the whole band, fitted to the sub-pixel points of both
// visible edges. Fitting two free 5-parameter ellipses to half arcs is ill-conditioned (point
// errors of a few hundredths of a pixel move a half-arc ellipse by pixels); the band has far
// fewer degrees of freedom: a centre (3), a normal (2) and, because the arm is soft and bends
// through the band, a half-bend vector (2, perpendicular to the normal, in radians: the edge
// normals are the mid normal turned by -/+ that vector, as on a constant-curvature piece of
// backbone). Diameter and band width are known. The fit minimises the orthogonal image
// distance of the points to the projected edge circles (one phase per point on its circle,
// eliminated per iteration), Levenberg-Marquardt on the Tukey cost (robust scale frozen once it
// stops shrinking, Newton weights: it converges); the half-bend has a weak zero-mean prior so
// that a straight band stays straight when the data cannot tell. The band's two halves may bend
// differently (bend_asym, 2 more parameters with a tight prior): the arm's rings sit on the
// connectors between segments of different curvature, where the symmetric model put half the
// difference of the halves' bends into the normal (0.55 deg RMS on exact points of the
// benchmark's arm scenes, bench_ringdetect RING_BENCH_HALFARC).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "common/camera_model.h"
#include "ring/ellipse.h"

namespace sf {
namespace ring {

struct BandModel {
  cv::Vec3d center{0, 0, 0};    // band mid-plane circle centre (mm, camera frame)
  cv::Vec3d normal{0, 0, 1};    // unit, mid-plane normal
  cv::Vec3d half_bend{0, 0, 0}; // perpendicular to normal (rad): edge normals are normal -/+ it
  // Perpendicular to normal (rad): the two halves of the band bend by half_bend -/+ bend_asym
  // (base side / tip side), as where the band sits on a connector between segments of different
  // curvature (piecewise constant curvature, the connector at the band's middle). Zero: the
  // symmetric model.
  cv::Vec3d bend_asym{0, 0, 0};
};

// Edge circle of the model at signed arc position side * band_width / 2 (side -1 or +1) along
// the normal: centre and unit normal (constant-curvature backbone through the band).
/* The band fit's local step: centre + d[0..2], the normal turned by d[3], d[4] in its tangent
 * basis, the half-bend moved by d[5], d[6] in the same basis (np >= 7; np = 5 keeps it), the
 * bend asymmetry by d[7], d[8] (np = 9; np < 9 keeps it). Shared with the centre covariance,
 * which must differentiate in the fit's own parameters. */
BandModel applyBandStep(const BandModel &m, const double *d, int np);

void bandEdgeCircle(const BandModel &m, double band_width, int side, cv::Vec3d &center,
                    cv::Vec3d &normal);

// Image distance (px, approximate) of image point p on the edge circle (centre c, unit normal n,
// radius R, camera frame) from the tube's outline: the point of the circle's plane on p's ray,
// its surface normal r (radial from c) at cos mu = -r . X / |X| to the viewing ray, lies
// R (1 - sqrt(1 - mu^2)) of arc from where the tube turns away, seen at fx / z. 0 on the outline
// and where the surface faces away; large where the plane is seen edge-on (no intersection).
double edgeOutlineDistancePx(const CameraModel &cam, const cv::Vec3d &c, const cv::Vec3d &n,
                             double R, const cv::Point2d &p);

struct BandFitParams {
  int iterations = 20;
  double min_sigma_px = 0.05;     // floor of the robust scale (px)
  double tukey_c = 4.685;         // Tukey biweight constant, in robust sigmas
  int max_points_per_edge = 200;  // edges with more points are evenly thinned
  double inlier_px = 1.0;         // orthogonal distance of an inlier (px), for rms / ratio
  double bend_prior_rad = 0.05;   // 1-sigma of the half-bend prior (0: bend fixed at zero)
  double bend_prior_weight = 4.0; // prior counted as this many points
  // 1-sigma of the zero-mean prior on the bend asymmetry (rad; 0: symmetric bend, 7 parameters),
  // counted as bend_prior_weight points. Tight because the asymmetry is weakly determined by half
  // arcs: on the benchmark's arm scenes (40-80 mm) normal / half-arc centre / NEES mean: 0 (off):
  // 0.57 deg / 0.447 px / 5.59; 0.0025: 0.40 / 0.425 / 5.73; 0.005: 0.32 / 0.419 / 6.40; 0.01:
  // 0.34 / 0.420 / 6.76; 0.05: 0.79 / 0.559 (the asymmetry then follows the point noise), with
  // the former 7-parameter centre covariance. Since the covariance counts this parameter (9
  // parameters, seventh session) 0.005 has arm-scene NEES mean 4.47 (0.0025: 4.72).
  double bend_asym_prior_rad = 0.005;
  // Speed settings; the defaults leave the optimum unchanged within 1 um of the plain search
  // (foot_tol_px 1e-7, reseed_px 0, predict_slide false; test_band_fit compares them):
  // Stop a point's foot-point search when its step is below this (px). The distance is
  // stationary at the foot, so what is left changes it by ~tol^2 x curvature (< 1e-9 px at the
  // fits' residuals; at most tol for a point exactly on the curve).
  double foot_tol_px = 1e-5;
  // Re-seed the phases from the plane once the edges have moved this far since the last time
  // (px; 0: after every step): in a small move no point's foot point jumps to another branch.
  double reseed_px = 0.25;
  // Start each inlier's foot search in a try where the first-order slide along its curve puts it.
  bool predict_slide = true;
  // Per-point weights from the edge locator's contrast: a mid-level crossing's position noise is
  // the image noise over the profile's slope, i.e. ~1 / contrast at a fixed blur, so the maximum-
  // likelihood fit weighs each point by (contrast / the band's median contrast)^power, clamped
  // to [min_point_weight, max_point_weight]. The dim ends of a band's half arc (grazing light
  // near the tube's outline, the shaded far side of an end-on band) then count for less. 0: equal
  // weights (also without contrasts; the default, see contrastWeighted() in ring_detector.h).
  double contrast_weight_power = 0.0;
  double min_point_weight = 0.05;
  double max_point_weight = 4.0;
  // The contrast vectors hold the points' weights themselves (clamped to [min_point_weight,
  // max_point_weight], not normalised; RingDetectorParams::outline_weight_px).
  bool contrast_as_weight = false;
  bool simd = true; // AVX2 + FMA kernels where the CPU has them (false: portable code)
  // The foot-point searches (also the re-seeding ones), the predicted slides and the start's
  // nearest-sample distances 4 at a time in AVX2 where the CPU has it; bit-identical to the
  // portable loops (no FMA, the same operations in the same order; test_band_fit).
  bool simd_foot = true;
};

struct BandFitResult {
  bool ok = false;
  BandModel model;
  double rms_px = 0;       // RMS orthogonal distance of the inliers
  double inlier_ratio = 0; // of all points (weight > 0 at the end)
  double cost = 0;         // robust cost at the end (for comparing starts)
  int iterations = 0;
  Ellipse edges[2]; // projections of the fitted edge circles (undistorted px)
};

// The fit's per-point weights (BandFitParams::contrast_weight_power) in the fit's point order:
// edge 0 then edge 1, each of those with use[k] evenly thinned to max_points_per_edge. All 1
// without contrasts (or a contrast vector whose size is not its edge's). Shared with the centre
// covariance, which must weigh the points as the fit did.
void bandPointWeights(const std::vector<cv::Point2d> *const pts[2], const bool use[2],
                      const std::vector<float> *const contrast[2], const BandFitParams &p,
                      std::vector<double> &out);

// Holds the per-point scratch, so a fit allocates nothing once sizes are stable.
class BandFitter {
public:
  // pts[k]: undistorted edge-based pixels of the edge at side[k] (-1: -w/2, +1: +w/2 along the
  // normal); either may be null or empty (one-edge fit: the half-bend is then held at zero).
  // init: start (e.g. from the closed-form circle poses). Returns false when the fit fails
  // (degenerate geometry, too few points, no convergence).
  // contrast (optional, either may be null): per point of pts, the edge locator's contrast
  // (subpixelEdgesAlongEllipse), for the weights of BandFitParams::contrast_weight_power.
  bool fit(const std::vector<cv::Point2d> *pts[2], const int side[2], const CameraModel &cam,
           double radius, double band_width, const BandModel &init, const BandFitParams &p,
           BandFitResult &out, const std::vector<float> *const contrast[2] = nullptr);

private:
  struct Pt {
    double x, y, w;
    double cs, sn; // the point's phase on its edge circle, as a unit vector
    int edge;
  };
  std::vector<Pt> pts_;
  std::vector<double> res_, scratch_;
  std::vector<double> prec_, sqp_; // per point: weight, its square root
  std::vector<double> hess_;       // curvature weights of the normal equations
  std::vector<double> tang_;       // 8 per point: foot-phase slide per unit step of each parameter
  std::vector<Pt> seeds_;          // the re-seeded points' plane phases, searched 4 at a time
  std::vector<int> seed_idx_;
  std::vector<double> seed_res_;
};

} // namespace ring
} // namespace sf
