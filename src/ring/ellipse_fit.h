// Step 4 of ringdetect: ellipse fits for (partial) arcs.
//  - fitEllipseTaubin: algebraic least squares with Taubin's normalisation (nearly unbiased, no
//    ellipse constraint, exact on noise-free arcs of any length). Used instead of OpenCV 4.6's
//    fitEllipseDirect (inaccurate on arcs < 180 deg) and fitEllipseAMS (silently falls back to
//    fitEllipse on near-circular data with > ~100 points).
//  - ransacEllipse: the paper's RANSAC: fits to random samples of a fraction of the arc's points,
//    scored against the whole arc by the truncated Sampson distance (MSAC), then refit on the
//    inliers.
//  - refineEllipseGeometric: orthogonal-distance (geometric) fit by Levenberg-Marquardt with one
//    phase per point, eliminated per iteration (O(n)), on a Tukey cost whose scale is the MAD of
//    the residuals at the optimum (converges; see ellipse_fit.cpp).
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include <opencv2/core.hpp>

#include "ring/ellipse.h"

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <Eigen/Core>
#pragma GCC diagnostic pop

namespace sf {
namespace ring {

// Weighted Taubin fit (weights may be null). Returns false for degenerate input or a non-ellipse.
bool fitEllipseTaubin(const cv::Point2d *pts, int n, const double *weights, Ellipse &out);
bool fitEllipseTaubin(const std::vector<cv::Point2d> &pts, Ellipse &out);

// Eigenvector t (any scale and sign) of the smallest eigenvalue of M t = lambda N t, M and N
// symmetric positive semi-definite (Taubin's pencil): by inverse iteration where it settles,
// else (or with allow_fast false: the reference for tests) Eigen's generalized eigensolver.
// squared: the iteration runs with the 8th power of M^-1 N until the plain step's settle test
// (squared false: one solve per step, the straightforward version, for tests).
bool smallestGeneralizedEigenvector(const Eigen::Matrix<double, 5, 5> &M,
                                    const Eigen::Matrix<double, 5, 5> &N,
                                    Eigen::Matrix<double, 5, 1> &t, bool allow_fast = true,
                                    bool squared = true);

struct EllipseLimits {
  double min_semi_axis = 2.0;    // px
  double max_semi_axis = 2000.0; // px
  double min_axis_ratio = 0.03;  // b / a
  bool accept(const Ellipse &e) const {
    return e.valid() && e.b >= min_semi_axis && e.a <= max_semi_axis && e.b >= min_axis_ratio * e.a;
  }
};

struct RansacParams {
  int iterations = 64;
  double sample_fraction = 0.10;  // of the arc's points per hypothesis
  int min_sample = 6;             // a conic needs 5; one more for stability
  double inlier_threshold = 1.5;  // Sampson distance (px)
  double min_span_fraction = 0.3; // each sample is drawn from a random sub-arc at least this long
  // Adaptive stopping: after a new best hypothesis with inlier ratio w, stop once
  // log(1 - confidence) / log(1 - w^k) hypotheses (k the sample size) have been drawn, never
  // more than `iterations`. 0 (or >= 1): always `iterations` (default: at 0.999 the benchmark
  // lost 2 of 116 rings and the half-arc centre RMS rose 0.447 -> 0.467 px, docs/ringdetect.md).
  double confidence = 0;
  // Up to this many runner-up hypotheses are kept in RansacResult::alternatives: the best by
  // score that differ from the winner and from each other by more than alternative_separation
  // (of the larger semi-axis, in centre or either semi-axis). On a short or contaminated arc the
  // winner is often not the basin of the edge's ellipse, and which hypothesis wins depends on
  // the draw; a caller whose refinement of the winner is rejected refines these instead.
  int alternatives = 3;
  double alternative_separation = 0.1;
  // A round in which no hypothesis is an acceptable ellipse is drawn again with samples of this
  // fraction, and if that one has none either, of twice it: on the thin edge of an edge-on band
  // (b/a 0.04, b ~ 6 px) the integer contour points make most 10 % samples' conics hyperbolas,
  // and some draws had none of 64 left (the benchmark's 65 and 75 mm edge-on bands, each lost
  // by one of five seeds); larger samples average the quantisation out. 0: no further round.
  double retry_sample_fraction = 0.3;
  EllipseLimits limits;
};

struct RansacResult {
  bool ok = false;
  Ellipse ellipse;
  double inlier_ratio = 0;
  double rms = 0;           // RMS Sampson distance of the inliers (px)
  int hypotheses = 0;       // drawn (adaptive stopping may end before RansacParams::iterations)
  int valid_hypotheses = 0; // of the last round: those whose fit is an acceptable ellipse
  std::vector<std::uint8_t> inlier;
  // Distinct runner-up hypotheses, best score first (RansacParams::alternatives), as drawn (not
  // refitted on their inliers), with their truncated Sampson costs; the winner is not among them.
  std::vector<Ellipse> alternatives;
  std::vector<double> alternative_cost;
  // Back to a default-constructed result, keeping the vectors' storage (the detector reuses one
  // result for every edge of every frame). Every field above is reset here.
  void reset();
};

// pts must be ordered along the arc (contour order). rng is the caller's, so runs are repeatable.
bool ransacEllipse(const std::vector<cv::Point2d> &pts, const RansacParams &p, std::mt19937 &rng,
                   RansacResult &out);

struct GeometricParams {
  int iterations = 30;           // cap; the fit converges (stops by its own test) well before it
  double inlier_threshold = 1.0; // px, orthogonal distance
  double min_sigma = 0.05;       // px: floor of the robust scale
  double tukey_c = 4.685;        // Tukey biweight constant, in robust sigmas
  double fixed_sigma = 0;        // px: > 0 uses this robust scale throughout (0: from the data)
  // Convergence (scale frozen): a step that moves the ellipse by less than this (px) ends the
  // fit. 1e-5 px for results; a fit that only places the next sub-pixel pass may stop earlier.
  double stop_step_px = 1e-5;
  // The straightforward elimination (the Schur complement summed anew for every try, the trial
  // cost in its own pass), for tests: the default folds both into the iteration's passes (the
  // same step up to rounding).
  bool reference = false;
  // The iteration's main and trial passes 4 points at a time in AVX2 + FMA where the CPU has
  // them (false: the portable loops); the same steps up to rounding (test_ellipse_fit).
  bool simd = true;
  EllipseLimits limits;
};

struct GeometricResult {
  bool ok = false;
  Ellipse ellipse;
  double rms = 0; // RMS orthogonal distance of the inliers (px)
  double inlier_ratio = 0;
  double arc_fraction = 0; // fraction of the circumference covered by inliers (1-deg bins)
  int iterations = 0;
  bool converged = false;       // stopped by the convergence test (not the cap)
  double sigma = 0;             // the robust scale the fit settled at (px)
  std::vector<double> residual; // signed orthogonal distances (px)
  std::vector<double> phase;    // foot-point phases
};

bool refineEllipseGeometric(const std::vector<cv::Point2d> &pts, const Ellipse &init,
                            const GeometricParams &p, GeometricResult &out);

// Fraction of 2*pi covered by the given phases in 1-degree bins (gaps of one bin are bridged).
double arcCoverage(const std::vector<double> &phases,
                   const std::vector<std::uint8_t> *use = nullptr);

} // namespace ring
} // namespace sf
