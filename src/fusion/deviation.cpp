#include "fusion/deviation.h"

#include <Eigen/Eigenvalues>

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

double sigmaAlong(const Eigen::Matrix3d &cov, const Eigen::Vector3d &dir) {
  if (!cov.allFinite())
    return -1;
  const Eigen::Matrix3d c = 0.5 * (cov + cov.transpose());
  double var;
  if (dir.allFinite() && dir.norm() > 1e-9) {
    const Eigen::Vector3d u = dir.normalized();
    var = u.dot(c * u);
  } else {
    var = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(c, Eigen::EigenvaluesOnly)
              .eigenvalues()
              .maxCoeff();
  }
  /* a covariance has no negative variances: a wrong one is ignored, not trusted */
  if (!std::isfinite(var) || var < -1e-12)
    return -1;
  return std::sqrt(std::max(0.0, var));
}

Evaluation evaluateDeviation(const std::vector<DetectedConnector> &detected,
                             const ConnectorModel &model, int64_t t,
                             const tf::LookupParams &params) {
  Evaluation e;
  std::string first_failure;
  int usable = 0;

  /* The commanded connectors at t, for the association gate. */
  struct Cmd {
    int index;
    CommandedConnector c;
    bool claimed;
  };
  std::vector<Cmd> cmds;
  for (const DetectedConnector &d : detected) {
    if (d.index < 0 || !d.center.allFinite())
      continue;
    bool seen = false;
    for (const Cmd &c : cmds)
      seen |= c.index == d.index;
    if (!seen)
      cmds.push_back({d.index, model.lookup(d.index, t, params), false});
  }
  for (int idx = 0; idx < 64; ++idx) {
    bool seen = false;
    for (const Cmd &c : cmds)
      seen |= c.index == idx;
    if (!seen && model.known(idx))
      cmds.push_back({idx, model.lookup(idx, t, params), false});
  }
  double spacing = HUGE_VAL;
  for (size_t i = 0; i < cmds.size(); ++i)
    for (size_t j = i + 1; j < cmds.size(); ++j)
      if (cmds[i].c.status == tf::LookupStatus::Ok && cmds[j].c.status == tf::LookupStatus::Ok)
        spacing = std::min(spacing, (cmds[i].c.position - cmds[j].c.position).norm());
  const double gate = std::isfinite(spacing) ? 0.5 * spacing : HUGE_VAL;
  auto find = [&](int idx) -> Cmd * {
    for (Cmd &c : cmds)
      if (c.index == idx)
        return &c;
    return nullptr;
  };

  /* Pass 1: rings near the connector of their own index claim it. */
  std::vector<int> assigned(detected.size(), -1);
  for (size_t k = 0; k < detected.size(); ++k) {
    const DetectedConnector &d = detected[k];
    if (d.index < 0 || !d.center.allFinite())
      continue;
    Cmd *own = find(d.index);
    if (own && own->c.status == tf::LookupStatus::Ok && !own->claimed &&
        (d.center - own->c.position).norm() <= gate) {
      own->claimed = true;
      assigned[k] = d.index;
    }
  }
  /* Pass 2: the others go to the nearest unclaimed connector within the gate, or keep theirs. */
  for (size_t k = 0; k < detected.size(); ++k) {
    const DetectedConnector &d = detected[k];
    if (!d.center.allFinite() || assigned[k] >= 0)
      continue;
    Cmd *own = d.index >= 0 ? find(d.index) : nullptr;
    if (d.index >= 0 && (!own || own->c.status != tf::LookupStatus::Ok)) {
      assigned[k] = d.index; /* unknown to the model or failed lookup: reported below */
      continue;
    }
    Cmd *best = nullptr;
    double best_d = gate;
    for (Cmd &c : cmds) {
      if (c.claimed || c.c.status != tf::LookupStatus::Ok)
        continue;
      const double dist = (d.center - c.c.position).norm();
      if (dist <= best_d) {
        best_d = dist;
        best = &c;
      }
    }
    if (best && best->index != d.index) {
      best->claimed = true;
      assigned[k] = best->index;
      e.reidentified.emplace_back(d.index, best->index);
    } else {
      assigned[k] = d.index; /* -1 (an unnumbered ring near no connector) stays unused */
    }
  }

  for (size_t k = 0; k < detected.size(); ++k) {
    const DetectedConnector &d = detected[k];
    if (assigned[k] < 0 || !d.center.allFinite())
      continue;
    ++usable;
    const int index = assigned[k];
    const Cmd *cm = find(index);
    const CommandedConnector c = cm ? cm->c : model.lookup(index, t, params);
    if (c.status != tf::LookupStatus::Ok) {
      if (c.status == tf::LookupStatus::NoData && !model.known(index))
        e.unmatched.push_back(index);
      else if (first_failure.empty())
        first_failure = "control model: connector " + std::to_string(index) + " " +
                        tf::lookupStatusName(c.status);
      continue;
    }
    ConnectorDeviation cd;
    cd.index = index;
    cd.detected = d.center;
    cd.commanded = c.position;
    cd.deviation_mm = (d.center - c.position).norm();
    if (d.has_cov)
      cd.sigma_mm = sigmaAlong(d.cov, d.center - c.position);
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
  for (const auto &r : e.reidentified)
    e.reason +=
        (e.reason.empty() ? "" : "; ") +
        (r.first >= 0 ? "ring " + std::to_string(r.first) : std::string("unnumbered ring")) +
        " matched to connector " + std::to_string(r.second) + " (nearer the model)";
  return e;
}

void WarningState::reset() {
  history_.clear();
  status_ = WarningStatus::Unknown;
}

Decision WarningState::update(bool known, double worst, const WarningParams &p) {
  single_.resize(1);
  single_[0].index = 0;
  single_[0].deviation_mm = worst;
  return update(known && std::isfinite(worst) && worst >= 0, single_, p);
}

Decision WarningState::update(bool known, const std::vector<ConnectorDeviation> &connectors,
                              const WarningParams &p) {
  Decision d;
  const WarningStatus prev = status_;
  bool any = false;
  for (const ConnectorDeviation &c : connectors)
    any |= std::isfinite(c.deviation_mm) && c.deviation_mm >= 0;
  if (!known || !any) {
    history_.clear();
    status_ = WarningStatus::Unknown;
  } else {
    const size_t n = (size_t)std::max(1, p.smoothing);
    /* every connector's window gets one entry per frame (NaN where it was not measured), so
     * "the last N frames" means the same frames for all of them */
    for (History &h : history_)
      h.window.push_back(NAN);
    for (const ConnectorDeviation &c : connectors) {
      if (!std::isfinite(c.deviation_mm) || c.deviation_mm < 0)
        continue;
      /* a reading whose margin alone reaches the unacceptable limit cannot tell ok from alarm:
       * it counts as not measured (as 0 it would pull the median towards ok) */
      if (p.uncertainty_k > 0 && c.sigma_mm > 0 && p.unacceptable_mm > 0 &&
          p.uncertainty_k * c.sigma_mm >= p.unacceptable_mm)
        continue;
      History *h = nullptr;
      for (History &x : history_)
        if (x.index == c.index)
          h = &x;
      if (!h) {
        history_.push_back({c.index, std::deque<double>(1, NAN)});
        h = &history_.back();
      }
      /* the lower confidence bound of the deviation, when the detector says how well it knows
       * the centre */
      double v = c.deviation_mm;
      if (p.uncertainty_k > 0 && c.sigma_mm > 0)
        v = std::max(0.0, v - p.uncertainty_k * c.sigma_mm);
      /* two entries for one index in a frame: the larger counts */
      double &slot = h->window.back();
      slot = std::isnan(slot) ? v : std::max(slot, v);
    }
    double worst = -1;
    for (size_t i = 0; i < history_.size();) {
      History &h = history_[i];
      while (h.window.size() > n)
        h.window.pop_front();
      scratch_.clear();
      for (double v : h.window)
        if (!std::isnan(v))
          scratch_.push_back(v);
      if (scratch_.empty()) { /* not seen for N frames: forget it */
        history_.erase(history_.begin() + (std::ptrdiff_t)i);
        continue;
      }
      const size_t mid = scratch_.size() / 2;
      std::nth_element(scratch_.begin(), scratch_.begin() + mid, scratch_.end());
      double med = scratch_[mid];
      if (scratch_.size() % 2 == 0) {
        const double lo = *std::max_element(scratch_.begin(), scratch_.begin() + mid);
        med = 0.5 * (med + lo);
      }
      worst = std::max(worst, med);
      ++i;
    }
    const double med = worst;
    if (med < 0) { /* only uninformative readings in the window */
      d.uninformative = true;
      status_ = WarningStatus::Unknown;
      d.status = status_;
      d.left_alarm = prev == WarningStatus::Alarm;
      return d;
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
