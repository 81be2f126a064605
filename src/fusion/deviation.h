/* Deviation between the connector frames the control model commands and the ring markers the
 * vision system detects (both in the arm base frame), and the warning level / status derived
 * from the worst one (design document 8.3, research note 6.2).
 *
 * Warning level (monotone in the deviation d, mm):
 *   level = 0                      for d <= acceptable
 *         = (d - acceptable) / (unacceptable - acceptable)   in between
 *         = 1                      for d >= unacceptable
 * (a step at `unacceptable` when unacceptable <= acceptable). Status: alarm at level 1, warning
 * above 0, ok at 0; unknown (level -1, never 0) when there is nothing to compare.
 * Smoothing: per connector, the median of its deviation over the last N frames in which it was
 * measured (frames where it was not seen are skipped, never counted as 0; N = 1: off); the
 * smoothed worst is the largest of these medians. A single outlier frame of a connector is
 * ignored with N >= 3, also when different connectors have their outliers in neighbouring
 * frames (a median of the per-frame worst would add them up), and a step is seen (N - 1) / 2
 * frames late.
 * Hysteresis (mm): a raised status is kept until the smoothed deviation falls `hysteresis`
 * below the limit that raised it.
 * Uncertainty margin (k, in standard deviations; 0 = off): a ring that carries the detector's
 * covariance of its centre enters the decision with `deviation - k * sigma` (not below 0),
 * sigma = the detector's standard deviation along the deviation's direction, i.e. a one-sided
 * lower confidence bound of the true deviation (k = 2: about 98 %). A ring measured to
 * +-0.1 mm loses 0.2 mm; a far ring whose depth is known to +-2 mm cannot raise an alarm at
 * 4 mm on a 5 mm reading. A reading with k * sigma >= unacceptable cannot tell ok from alarm
 * and counts as not measured in that frame; when nothing informative is left in the window the
 * status is unknown (Decision::uninformative). The reported deviation is never changed, only
 * the decision. */
#pragma once

#include "fusion/connector_model.h"

#include <deque>
#include <string>
#include <vector>

namespace sf {
namespace fusion {

struct DetectedConnector {
  int index = -1;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  bool has_normal = false;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  bool has_cov = false;                          /* the detector's covariance of @center */
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero(); /* mm^2, same frame as @center */
};

struct ConnectorDeviation {
  int index = -1;
  double deviation_mm = 0;
  double angle_deg = -1; /* -1: one side has no orientation */
  /* the detected centre's standard deviation along the deviation (mm), -1: no covariance */
  double sigma_mm = -1;
  Eigen::Vector3d detected = Eigen::Vector3d::Zero(), commanded = Eigen::Vector3d::Zero();
};

struct Evaluation {
  bool known = false;
  std::string reason; /* why unknown, or notes (unmatched indices) */
  std::vector<ConnectorDeviation> connectors;
  std::vector<int> unmatched; /* detected indices without commanded data */
  /* (detected index, connector) of rings matched to another connector than their index */
  std::vector<std::pair<int, int>> reidentified;
  double worst_mm = -1;
  double worst_angle_deg = -1;
  int worst_index = -1;
};

/* The detector's standard deviation of a centre with covariance @cov along @dir (any length;
 * for a zero vector the largest axis of @cov counts). -1 when @cov is not a finite covariance. */
double sigmaAlong(const Eigen::Matrix3d &cov, const Eigen::Vector3d &dir);

/* Compares detections with the model at time t. Detections with non-finite numbers are ignored.
 * Association: a ring's index comes from the detector, which can number a ring wrongly when
 * others are out of view. A ring farther than half the smallest connector spacing from the
 * connector of its index, or that the detector left unnumbered (index -1), is matched to the
 * nearest still unclaimed connector within that gate instead (listed in `reidentified` with the
 * detector's index, -1 for unnumbered, and noted in `reason`). A deviation smaller than half the
 * spacing (25 mm for 50 mm segments) is measured either way; a ring near no connector keeps its
 * index, so a large deviation is never hidden. */
Evaluation evaluateDeviation(const std::vector<DetectedConnector> &detected,
                             const ConnectorModel &model, int64_t t_ns,
                             const tf::LookupParams &params);

double warningLevel(double deviation_mm, double acceptable_mm, double unacceptable_mm);

enum class WarningStatus { Unknown = 0, Ok, Warning, Alarm };
const char *warningStatusName(WarningStatus s);

struct WarningParams {
  double acceptable_mm = 4.0;
  double unacceptable_mm = 8.0;
  double hysteresis_mm = 0.0;
  int smoothing = 1;
  double uncertainty_k = 0.0; /* margin in standard deviations, 0 = covariances ignored */
};

struct Decision {
  WarningStatus status = WarningStatus::Unknown;
  double level = -1;
  double smoothed_mm = -1; /* the smoothed worst of deviation - k sigma the level comes from */
  bool entered_alarm = false, left_alarm = false;
  /* unknown because every reading in the window was too uncertain to decide (see above) */
  bool uninformative = false;
};

class WarningState {
public:
  /* known = false: status unknown, level -1, smoothing history dropped. */
  Decision update(bool known, const std::vector<ConnectorDeviation> &connectors,
                  const WarningParams &p);
  /* One series (a single connector), e.g. for tests and callers that have only the worst. */
  Decision update(bool known, double worst_mm, const WarningParams &p);
  void reset();
  WarningStatus status() const { return status_; }

private:
  struct History {
    int index;
    std::deque<double> window; /* NaN: not measured in that frame */
  };
  std::vector<History> history_;
  std::vector<double> scratch_;
  std::vector<ConnectorDeviation> single_;
  WarningStatus status_ = WarningStatus::Unknown;
};

} // namespace fusion
} // namespace sf
