#include "fusion/deviation.h"

#include <algorithm>
#include <cmath>

namespace sf {
namespace fusion {

const char *warningStatusName(WarningStatus s) {
  switch (s) {
  case WarningStatus::Unknown:
    return "unknown";
  case WarningStatus::Ok:
    return "ok";
  case WarningStatus::Warning:
    return "warning";
  case WarningStatus::Alarm:
    return "alarm";
  }
  return "unknown";
}

double warningLevel(double d, double a, double u) {
  if (!std::isfinite(d) || d < 0)
    return -1;
  if (u <= a)
    return d >= u ? 1.0 : 0.0;
  return std::clamp((d - a) / (u - a), 0.0, 1.0);
}

Evaluation evaluateDeviation(const std::vector<DetectedConnector> &detected,
                             const ConnectorModel &model, int64_t t,
                             const tf::LookupParams &params) {
  Evaluation e;
  std::string first_failure;
  int usable = 0;
  for (const DetectedConnector &d : detected) {
    if (d.index < 0 || !d.center.allFinite())
      continue;
    ++usable;
    const CommandedConnector c = model.lookup(d.index, t, params);
    if (c.status != tf::LookupStatus::Ok) {
      if (c.status == tf::LookupStatus::NoData && !model.known(d.index))
        e.unmatched.push_back(d.index);
      else if (first_failure.empty())
        first_failure = "control model: connector " + std::to_string(d.index) + " " +
                        tf::lookupStatusName(c.status);
      continue;
    }
    ConnectorDeviation cd;
    cd.index = d.index;
    cd.detected = d.center;
    cd.commanded = c.position;
    cd.deviation_mm = (d.center - c.position).norm();
    if (d.has_normal && d.normal.allFinite() && d.normal.norm() > 1e-9) {
      const double dot = std::clamp(d.normal.normalized().dot(c.normal.normalized()), -1.0, 1.0);
      cd.angle_deg = std::acos(dot) * 180.0 / M_PI;
    }
    if (cd.deviation_mm > e.worst_mm) {
      e.worst_mm = cd.deviation_mm;
      e.worst_index = cd.index;
    }
    e.worst_angle_deg = std::max(e.worst_angle_deg, cd.angle_deg);
    e.connectors.push_back(cd);
  }
  e.known = !e.connectors.empty();
  std::string unmatched;
  if (!e.unmatched.empty()) {
    std::string list;
    for (int i : e.unmatched)
      list += (list.empty() ? "" : ", ") + std::to_string(i);
    unmatched = "detected connector index " + list + " unknown to the control model";
  }
  if (!e.known && usable == 0)
    e.reason = "no registered ring with a known connector index in this frame";
  else if (!e.known && model.size() == 0)
    e.reason = "no control-model data received";
  else
    e.reason = first_failure;
  if (!unmatched.empty())
    e.reason += (e.reason.empty() ? "" : "; ") + unmatched;
  return e;
}

void WarningState::reset() {
  window_.clear();
  status_ = WarningStatus::Unknown;
}

Decision WarningState::update(bool known, double worst, const WarningParams &p) {
  Decision d;
  const WarningStatus prev = status_;
  if (!known || !std::isfinite(worst) || worst < 0) {
    window_.clear();
    status_ = WarningStatus::Unknown;
  } else {
    const size_t n = (size_t)std::max(1, p.smoothing);
    window_.push_back(worst);
    while (window_.size() > n)
      window_.pop_front();
    scratch_.assign(window_.begin(), window_.end());
    const size_t mid = scratch_.size() / 2;
    std::nth_element(scratch_.begin(), scratch_.begin() + mid, scratch_.end());
    double med = scratch_[mid];
    if (scratch_.size() % 2 == 0) {
      const double lo = *std::max_element(scratch_.begin(), scratch_.begin() + mid);
      med = 0.5 * (med + lo);
    }
    d.smoothed_mm = med;
    d.level = warningLevel(med, p.acceptable_mm, p.unacceptable_mm);
    const double h = std::max(0.0, p.hysteresis_mm);
    if (med >= p.unacceptable_mm || (prev == WarningStatus::Alarm && med >= p.unacceptable_mm - h))
      status_ = WarningStatus::Alarm;
    else if (med > p.acceptable_mm ||
             ((prev == WarningStatus::Warning || prev == WarningStatus::Alarm) &&
              med > p.acceptable_mm - h))
      status_ = WarningStatus::Warning;
    else
      status_ = WarningStatus::Ok;
  }
  d.status = status_;
  d.entered_alarm = status_ == WarningStatus::Alarm && prev != WarningStatus::Alarm;
  d.left_alarm = prev == WarningStatus::Alarm && status_ != WarningStatus::Alarm;
  return d;
}

} // namespace fusion
} // namespace sf
