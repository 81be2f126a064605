// Step 4b of ringdetect: sub-pixel edge points of the band. Instead of integer contour pixels,
// points are sampled along a coarse ellipse at about one per pixel of arc; each is moved along
// the local gradient of the (slightly smoothed) greenness image to where the profile crosses the
// level halfway between the band and the background next to it. With calibration the search
// runs in the raw (distorted) image and the found points are undistorted, so the fit sees
// undistorted coordinates while the image is never remapped.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "common/camera_model.h"
#include "ring/ellipse.h"

namespace sf {
namespace ring {

struct EdgeSearchParams {
  double half_window = 3.0;     // px searched on each side of the predicted point
  double step = 0.25;           // px between profile samples
  double spacing = 1.0;         // px of arc between edge points
  double min_contrast = 15.0;   // greenness units (2G-R-B) between band and background
  double min_band_level = 20.0; // the band side must be this green (rejects the arm's silhouette)
  // Second pass: each side's level is a straight line fitted to the profile from plateau_from to
  // plateau_to px off the crossing, read at level_offset px from it (see refineEdgePoint).
  // Shading makes the plateaus sloped where the edge runs across the cylinder (the ends of a
  // band's half arc, near the arm's silhouette); levels read 2 px away put the crossing up to
  // 0.2 px towards the background there, and the half-arc ellipses came out ~0.45 px small.
  // false: the flat levels 2 px either side (the former rule).
  bool sloped_plateaus = true;
  double plateau_from = 2.0;
  double plateau_to = 3.0;
  double level_offset = 0.5;
  // The plateau windows sit 2-3 px from the profile's centre (the first crossing), and the blur's
  // tails reach into them: the result moves with where the second pass started (0.1 px over
  // starts 1 px apart on a sloped step, test_subpixel_edges). follow_crossing places them 2-3 px
  // from the current crossing instead (a profile sampled follow_margin px wider, the lines
  // through interpolated samples, follow_iterations level/crossing updates). Off by default:
  // on the benchmark it lowers the 3-D centre error (0.077 -> 0.057 mm) but not the half-arc
  // figure and raises the normal error (docs/ringdetect.md, "Eighth session, halfarc8").
  bool follow_crossing = false;
  double follow_margin = 1.0;
  int follow_iterations = 2;
  // Along an ellipse the per-point shifts of the plateau-line rule are averaged over this many
  // neighbours either side (~1 px of arc apart): the slopes are noisy per point (2 DN sensor
  // noise), the shading varies slowly along the edge. On the benchmark's static 60-mm scene
  // (jitter of the 3-D centre / centre error): flat rule 0.0391 / 0.197 mm, plateau lines per
  // point 0.0522 / 0.070 mm, averaged over +-12: 0.0435 / 0.076 mm, +-50: 0.0407 / 0.134 mm.
  int shift_smoothing = 12;
  // How the plateau lines give the shift along an edge (subpixelEdgesAlongEllipse; a single
  // refineEdgePoint call always reads them independently). false: each side's line on its own.
  // true: one shading factor for both sides. Greenness is linear in the colour and white light
  // has none, so a band painted on the tube and the tube next to it share the relative shading
  // slope kappa: L(t) = L (1 + kappa t), H(t) = H (1 + kappa t). Each point's kappa is the least-
  // squares fit of both windows' slopes, after the slope that the blurred step's own tails put
  // into the windows (tau x contrast, the same on both sides, fitted once per edge) is taken
  // out. The dark side's slope counts for little where it is nearly grey: its slope is mostly
  // noise, or the tube's outline near the silhouette. Opt-in (docs/ringdetect.md, eleventh
  // session): on the benchmark the 3-D centre error at 40-80 mm goes from 0.077 to 0.051 mm,
  // the half arcs at 40-80 mm from 0.285 to 0.227 px and the jitter from 0.048 to 0.036 mm. But
  // the whole chain's fusion-false-alarms then has one smoothed alarm (2 frames, the tip ring
  // at ~180 mm > 3 mm off), and two of five RANSAC seeds give an end-on band a wrong pose.
  bool proportional_shading = false;
};

// One point's plateau readings (refineEdgePoint's second pass), in px along its profile from the
// profile's centre: each window's mean and slope, where its mean sits, the flat rule's crossing
// and level, and the profile's slope there (greenness per px).
struct PlateauReadings {
  double low_mean = 0, low_slope = 0, low_at = 0;
  double high_mean = 0, high_slope = 0, high_at = 0;
  double crossing = 0, flat_level = 0, crossing_slope = 0;
  bool valid = false;
};

// Bilinear sample of a CV_32F image at continuous, edge-based coordinates (x, y) relative to
// the image's top-left corner; clamped at the border.
float sampleBilinear(const cv::Mat &img, double x, double y);

// prof[k] = sampleBilinear(img, c + (k - mid) * step * dir) for k < count, the same values, with
// one bounds test per profile where the whole line is inside the image.
// An AVX2 kernel (same arithmetic, four samples at a time) where the CPU has it, else
// sampleProfilePortable; sampleProfileUsesAvx2 says which (for tests).
void sampleProfile(const cv::Mat &img, cv::Point2d c, cv::Point2d dir, double step, int count,
                   int mid, float *prof);
void sampleProfilePortable(const cv::Mat &img, cv::Point2d c, cv::Point2d dir, double step,
                           int count, int mid, float *prof);
bool sampleProfileUsesAvx2();

// G: greenness (CV_32F) of the frame region whose top-left pixel is frame pixel `origin`.
// e: ellipse in undistorted edge-based frame pixels (or raw pixels when cam is null or has no
// distortion). Phases phi0 -> phi1 (phi1 > phi0) are sampled. Appends to out (undistorted
// coordinates) and to out_phase (the ellipse phase each search started from). Returns the number
// of points found. inside_votes (optional) counts the points where the band was on the inner
// side of the ellipse. out_contrast (optional) gets each point's band-to-background contrast
// (greenness units, the levels 2 px either side of the crossing), averaged over the same
// +-shift_smoothing neighbours as the shifts: a crossing's position noise is the image noise over
// the profile's slope, i.e. inversely proportional to it, and the band fit weighs its points by it.
// band_check (optional, G's geometry): the blurred greenness, when G is another image (the
// detector's greenness + darkness). refineEdgePoint's contrast and band-level tests are then
// also applied to it along each point's profile, so that a step of the other image alone (the
// arm's outline against dark tissue, a shadow on the sleeve) gives no point.
int subpixelEdgesAlongEllipse(const cv::Mat &G, cv::Point origin, const Ellipse &e, double phi0,
                              double phi1, const CameraModel *cam, const EdgeSearchParams &p,
                              std::vector<cv::Point2d> &out,
                              std::vector<double> *out_phase = nullptr, int *inside_votes = nullptr,
                              std::vector<float> *out_contrast = nullptr,
                              const cv::Mat *band_check = nullptr);

// Undistorts edge-based pixels (in place) with enough iterations for strong endoscope barrel
// distortion (cv::undistortPoints stops after 5, which leaves ~0.1 px at the corners).
void undistortEdgePixels(const CameraModel &cam, std::vector<cv::Point2d> &pts);

// Moves one point along direction dir (unit, pointing from the background into the band) to the
// mid-level crossing. Returns false when no crossing with enough contrast is found. With
// slope_shift, out_local is the crossing of the flat levels and *slope_shift the move (px, along
// *out_dir) that the plateau-line rule adds, for the caller to smooth; else it is applied.
// out_contrast: the second pass's level difference 2 px either side of the first crossing.
// readings: the second pass's plateau readings (with slope_shift; *slope_shift is then the
// independent rule's shift, the caller may replace it).
bool refineEdgePoint(const cv::Mat &G, cv::Point2d p_local, cv::Point2d dir,
                     const EdgeSearchParams &p, cv::Point2d &out_local,
                     double *slope_shift = nullptr, cv::Point2d *out_dir = nullptr,
                     double *out_contrast = nullptr, PlateauReadings *readings = nullptr);

} // namespace ring
} // namespace sf
