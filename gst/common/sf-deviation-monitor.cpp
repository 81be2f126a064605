#include "sf-deviation-monitor.h"

#include <algorithm>
#include <chrono>
#include <thread>

namespace sf {

const char *registrationReasonPrefix(GstSfRegistrationStatus s) {
  switch (s) {
  case GST_SF_REGISTRATION_NONE:
    return "detections not registered (no framexform upstream?)";
  case GST_SF_REGISTRATION_NO_TRACKER_DATA:
    return "no tracker data";
  case GST_SF_REGISTRATION_STALE:
    return "tracker stale";
  case GST_SF_REGISTRATION_OUT_OF_VOLUME:
    return "tracker: locator out of the measurement volume";
  case GST_SF_REGISTRATION_GAP:
    return "tracker gap";
  case GST_SF_REGISTRATION_FUTURE:
    return "tracker data not arrived yet";
  case GST_SF_REGISTRATION_NO_POSE:
    return "the detections carry no 3-D pose";
  default:
    return "registration failed";
  }
}

bool DeviationMonitor::start(GstElement *owner, const DeviationSettings &settings,
                             std::string *err) {
  stop();
  settings_ = settings;
  model_.clear();
  state_.reset();
  {
    std::lock_guard<std::mutex> lk(mu_);
    unmatched_ = 0;
  }
  have_source_ = !settings.control.empty();
  if (!have_source_)
    return true;
  SourceOptions opts;
  if (!stampModeFromString(settings.stamp, &opts.stamp)) {
    *err =
        "invalid stamp mode \"" + settings.stamp + "\" (use auto, arrival, sender or sender-unix)";
    return false;
  }
  auto src = PoseSource::create(settings.control, opts, err);
  if (!src || !src->start(
                  [this](const tf::PoseSample &s, gint64 t) {
                    std::string why;
                    takeSample(s, t, &why);
                  },
                  elementRunningTimeClock(owner), err))
    return false;
  source_ = std::move(src);
  return true;
}

void DeviationMonitor::stop() {
  if (source_)
    source_->stop();
  source_.reset();
}

guint64 DeviationMonitor::unmatchedSamples() const {
  std::lock_guard<std::mutex> lk(mu_);
  return unmatched_;
}

bool DeviationMonitor::takeSample(const tf::PoseSample &s, gint64 stamp, std::string *why) {
  const int idx = tf::connectorIndex(s.name);
  if (idx < 0) {
    *why = "\"" + s.name + "\" is not a connector<i> sample";
    std::lock_guard<std::mutex> lk(mu_);
    unmatched_++;
    return false;
  }
  const std::string &frame = settings_.model_frame;
  tf::Pose pose;
  if (!s.parent.empty() && s.parent != frame) {
    *why = "connector sample in \"" + s.parent + "\", the model frame is \"" + frame + "\"";
    model_.countRejected();
    return false;
  }
  if (!tf::samplePose(s, &pose, why)) {
    model_.countRejected();
    return false;
  }
  Eigen::Vector3d n(s.normal[0], s.normal[1], s.normal[2]);
  if (!model_.insert(idx, stamp - settings_.control_latency, pose, s.has_normal ? &n : nullptr,
                     s.valid)) {
    *why = "rejected (non-finite, non-unit or older than the buffer)";
    return false;
  }
  return true;
}

void DeviationMonitor::evaluate(const GstSfDetectionMeta *meta, const DeviationParams &p,
                                DeviationOutcome *out) {
  out->known = false;
  out->reason.clear();
  out->capture_time = -1;
  out->evaluation = fusion::Evaluation();
  out->backbone.clear();
  out->backbone_points = 0;
  out->centerline_rms_mm = out->centerline_max_mm = -1;
  out->commanded.clear();

  if (!meta) {
    out->reason = "the buffer carries no detection metadata";
  } else if (meta->registration.status != GST_SF_REGISTRATION_OK) {
    out->reason = registrationReasonPrefix(meta->registration.status);
    if (meta->registration.reason) {
      out->reason += ": ";
      out->reason += meta->registration.reason;
    }
  } else if (!meta->registration.target_frame ||
             settings_.model_frame != meta->registration.target_frame) {
    out->reason = std::string("the detections are registered in \"") +
                  (meta->registration.target_frame ? meta->registration.target_frame : "?") +
                  "\", the control model is in \"" + settings_.model_frame + "\"";
  } else if (!have_source_ && model_.size() == 0) {
    out->reason = "no control-model source configured (set control, or push connector poses)";
  } else {
    const gint64 t = (gint64)meta->registration.stamp;
    out->capture_time = t;
    if (source_)
      source_->poll(t);
    detected_.clear();
    ring_centres_.clear();
    for (guint i = 0; i < meta->rings->len; ++i) {
      const GstSfRing *r = &g_array_index(meta->rings, GstSfRing, i);
      if (!r->registered) /* unnumbered rings (index -1) may still match a connector */
        continue;
      fusion::DetectedConnector d;
      d.index = r->index;
      d.center = Eigen::Vector3d(r->center_target[0], r->center_target[1], r->center_target[2]);
      d.normal = Eigen::Vector3d(r->normal_target[0], r->normal_target[1], r->normal_target[2]);
      d.has_normal = d.normal.allFinite() && d.normal.norm() > 0.5;
      if (r->has_covariance) {
        const double *v = r->center_cov_target;
        d.cov << v[0], v[1], v[2], v[1], v[3], v[4], v[2], v[4], v[5];
        d.has_cov = d.cov.allFinite();
      }
      detected_.push_back(d);
      if (d.index >= 0 && d.center.allFinite())
        ring_centres_.push_back({d.index, d.center});
    }
    fusion::Evaluation ev = fusion::evaluateDeviation(detected_, model_, t, p.lookup);
    /* live control streams: wait (bounded) for samples that have not arrived yet, also when
     * only some connectors are in (a frame's connectors arrive one message at a time over
     * OpenIGTLink; comparing the ones that are in would under-report the deviation) */
    if (p.max_wait_ns > 0 && ev.reason.find("in the future") != std::string::npos) {
      const auto deadline =
          std::chrono::steady_clock::now() + std::chrono::nanoseconds(p.max_wait_ns);
      while (std::chrono::steady_clock::now() < deadline &&
             ev.reason.find("in the future") != std::string::npos) {
        std::this_thread::sleep_for(std::chrono::microseconds(500));
        ev = fusion::evaluateDeviation(detected_, model_, t, p.lookup);
      }
    }
    out->known = ev.known;
    out->reason = ev.reason;
    out->evaluation = std::move(ev);
    /* fusion: backbone through the ring centres, agreement with the arm centre line */
    std::sort(ring_centres_.begin(), ring_centres_.end(),
              [](const auto &a, const auto &b) { return a.first < b.first; });
    ring_pts_.clear();
    for (const auto &rc : ring_centres_)
      ring_pts_.push_back(rc.second);
    fusion::sampleBackbone(ring_pts_, 8, &out->backbone);
    out->backbone_points = (guint)ring_pts_.size();
    for (guint i = 0; i < meta->arms->len; ++i) {
      const GstSfArm *a = &g_array_index(meta->arms, GstSfArm, i);
      if (!a->registered || !a->centerline_target)
        continue;
      centerline_.clear();
      for (guint k = 0; k < a->n_points; ++k)
        centerline_.emplace_back(a->centerline_target[3 * k], a->centerline_target[3 * k + 1],
                                 a->centerline_target[3 * k + 2]);
      fusion::centerlineAgreement(centerline_, out->backbone, &out->centerline_rms_mm,
                                  &out->centerline_max_mm);
      break;
    }
    /* the commanded arm at the capture time, for views of the model */
    for (int idx = 0; idx < 64; ++idx) {
      if (!model_.known(idx))
        continue;
      const fusion::CommandedConnector c = model_.lookup(idx, t, p.lookup);
      if (c.status == tf::LookupStatus::Ok)
        out->commanded.emplace_back(idx, c.position);
    }
  }
  out->decision = state_.update(out->known, out->evaluation.connectors, p.warning);
  if (out->decision.uninformative) {
    out->known = false;
    std::string why = "the detections are too uncertain to decide: every compared ring's "
                      "standard deviation times uncertainty-margin reaches the unacceptable "
                      "deviation";
    out->reason = out->reason.empty() ? why : why + "; " + out->reason;
  }
}

} // namespace sf
