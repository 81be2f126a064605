// Uncertainty of a ring's 3-D centre (issues 4 and 9): the covariance (mm^2, camera frame) that
// ringdetect writes to GstSfRing.center_cov, so that an observer can weigh each centre.
//  - Band fit (bandFit): the Laplace / Gauss-Newton approximation at the fit's optimum,
//    s^2 (J^T W J + P)^-1 over all the fit's parameters (centre, normal, half-bend, bend
//    asymmetry: 9, or 7 / 5 as the fit has them), of which the centre block is taken
//    (marginalised over normal and bends). J: derivatives of the points' image distances to
//    their projected edge circles; W: the fit's Tukey weights at its scale; P: the half-bend
//    and asymmetry priors exactly as the fit counts them; s: robust (MAD) residual scale.
//  - Closed form (closedForm): the edge ellipse's own covariance, the same way from its points,
//    propagated to first order through the closed-form circle pose (numerical Jacobian).
// Two terms make it honest on real edge points, both measured rather than assumed:
//  - neighbouring edge points are not independent (smoothed image, shifts averaged along the
//    edge), so s^2 is multiplied by tau = 1 + 2 sum rho_k, the integrated autocorrelation of
//    the residuals along each edge (initial positive sequence);
//  - an offset of a whole edge along its normal (the edge locator's bias on dark or shaded
//    bands) leaves no residual (a uniformly shrunk circle is a farther circle) yet moves the
//    centre along the viewing ray; each edge gets an independent offset of edge_offset_px (1
//    sigma), propagated through the same normal equations.
// The pose ambiguity is a discrete error no covariance expresses: where the branch choice is
// not clearly separated, branchInflation adds branch_weight * d d^T (d: the two branches'
// centres' difference), i.e. a wrong branch then is a ~1.4-sigma error, not a 100-sigma one.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "common/camera_model.h"
#include "ring/band_fit.h"
#include "ring/ellipse.h"

namespace sf {
namespace ring {

struct CovarianceParams {
  bool enabled = true; // false: no covariance (has_cov stays false; for the cost measurement)
  // 1-sigma offset of all points of one edge along its normal (px), per edge, independent.
  // Measured on bench_ringdetect's scenes ("edge offset" row: the RMS over edges of the mean
  // signed distance of their points to the true edge conic).
  double edge_offset_px = 0.18;
  // Variance factor on noise + systematic, measured on bench_ringdetect's arm scenes (median
  // NEES 5.23 of 109 rings without it / 2.366, the median of chi^2_3: 2.2). What the model
  // still misses there (see docs/ringdetect.md, uncertainty): 1 is the model alone. For the
  // equal-weight band fit (the default). With contrastWeighted() (ring_detector.h) the same
  // factor gives arm-scene NEES mean 2.95; 1.5 would match that fit's median but leaves an
  // edge-on band's outlier pose (b/a 0.04, 1.03 mm off) at 4.7 sigma (test_ring_far
  // EdgeOnBandGivesNoConfidentWrongPose allows 4): docs/ringdetect.md, tenth session.
  double calibration = 2.2;
  int max_lag = 60;           // autocorrelation lags (points) for tau
  double branch_weight = 0.5; // ambiguity: + this x d d^T (d: difference of the branches)
  // Separated branches: the other branch's band fit costs at least branch_cost_ratio x the
  // chosen one's (the detector's overwhelming ratio), or, without both costs, a closed-form
  // two-edge margin of at least branch_margin_deg (where the other branch is not even fitted).
  double branch_cost_ratio = 4.0;
  double branch_margin_deg = 20.0;
};

struct CenterCovariance {
  bool ok = false;
  cv::Matx33d cov = cv::Matx33d::zeros();        // calibration x (noise + systematic) (mm^2)
  cv::Matx33d noise = cv::Matx33d::zeros();      // tau s^2 [(J^T W J + P)^-1]_centre
  cv::Matx33d systematic = cv::Matx33d::zeros(); // the edges' offsets
  double sigma_px = 0;                           // robust residual scale
  double tau = 1;                                // variance factor of the correlated residuals
  int points = 0;
};

// Holds the per-point scratch, so that it allocates nothing once sizes are stable.
class CenterCovarianceEstimator {
public:
  // Centre covariance of a converged band fit. pts as given to BandFitter::fit (either may be
  // null); each edge's side is taken from the data (the fitted edge circle its points lie on).
  // contrast: as given to the fit (its per-point weights, BandFitParams::contrast_weight_power).
  bool bandFit(const std::vector<cv::Point2d> *pts[2], const CameraModel &cam, double radius,
               double band_width, const BandFitResult &fit, const BandFitParams &fp,
               const CovarianceParams &cp, CenterCovariance &out,
               const std::vector<float> *const contrast[2] = nullptr);

  // After a successful bandFit: the noise part of the covariance of all the fit's parameters,
  // tau s^2 (J^T W J + P)^-1 (in applyBandStep's local step: centre mm, normal and bends rad;
  // parameterCount() of them, the rest zero), for the uncertainty of other derived quantities
  // (the edge ellipses: bench_ringdetect's half-arc diagnosis).
  const Eigen::Matrix<double, 9, 9> &parameterNoise() const { return param_noise_; }
  int parameterCount() const { return np_; }

  // Covariance of centre + offset_mm * normal of the closed-form circle pose of ellipse e (the
  // solution whose normal is closest to normal_ref), from the edge points the ellipse was
  // fitted to (undistorted px).
  bool closedForm(const std::vector<cv::Point2d> &pts, const Ellipse &e, const CameraModel &cam,
                  double radius, const cv::Vec3d &normal_ref, double offset_mm,
                  const CovarianceParams &cp, CenterCovariance &out);

private:
  // Residual scale, weights, tau; returns false with too few inliers.
  bool weigh(const BandFitParams &fp, int np, int max_lag);
  struct Pt {
    double x, y, r, w;
    int edge;
    double p = 1; // the fit's weight of the point (contrast), before the Tukey weight
  };
  template <int NP>
  static void accumulateNormal(const std::vector<Pt> &pts, const Conic qs[2], const int side[2],
                               const double dq[2][7][6], Eigen::Matrix<double, 7, 7> A[2],
                               Eigen::Matrix<double, 7, 1> g[2]);
  std::vector<Pt> pts_;
  std::vector<double> scratch_, prec_;
  double sigma_ = 0, tau_ = 1;
  Eigen::Matrix<double, 9, 9> param_noise_ = Eigen::Matrix<double, 9, 9>::Zero();
  int np_ = 0;
};

// True when the chosen ambiguity branch is clearly separated from the other (see
// CovarianceParams): band-fit costs of both branches (-1: not fitted) and the closed-form
// margin (deg; 0 when the edges did not decide).
bool branchesSeparated(double branch_cost, double alt_branch_cost, double margin_deg,
                       const CovarianceParams &cp);

// cov + branch_weight * d d^T, d = center - alt_center.
cv::Matx33d branchInflation(const cv::Matx33d &cov, const cv::Vec3d &center,
                            const cv::Vec3d &alt_center, const CovarianceParams &cp);

} // namespace ring
} // namespace sf
