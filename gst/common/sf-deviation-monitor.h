/* The deviation between the control model and the registered detections of a buffer, as one
 * reusable piece for every element that shows or reports it (deviationsink, detectoverlay,
 * modelview): the control-model pose source, its connector buffers, the per-buffer evaluation
 * (src/fusion) and the warning state with smoothing and hysteresis. */
#pragma once

#include <gst/gst.h>
#include <gst/stiffflop/stiffflop.h>

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "common/sf-pose-source.h"
#include "fusion/backbone_spline.h"
#include "fusion/connector_model.h"
#include "fusion/deviation.h"

namespace sf {

struct DeviationSettings {
  std::string control;        /* pose source URI of the control model ("" = none) */
  std::string stamp = "auto"; /* stamping mode of that source */
  gint64 control_latency = 0; /* ns subtracted from the control samples' stamps */
  std::string model_frame = "sf_base";
};

struct DeviationParams {
  fusion::WarningParams warning;
  tf::LookupParams lookup;
  gint64 max_wait_ns = 0; /* bounded wait for control samples of a live source */
};

struct DeviationOutcome {
  bool known = false;
  std::string reason;
  gint64 capture_time = -1; /* registration stamp the evaluation used (ns), -1 if none */
  fusion::Evaluation evaluation;
  fusion::Decision decision;
  std::vector<Eigen::Vector3d> backbone; /* spline through the registered ring centres */
  guint backbone_points = 0;
  double centerline_rms_mm = -1, centerline_max_mm = -1;
  /* commanded connector positions at the capture time, by index (for drawing the model) */
  std::vector<std::pair<int, Eigen::Vector3d>> commanded;
};

class DeviationMonitor {
public:
  DeviationMonitor() = default;
  ~DeviationMonitor() { stop(); }

  /* Resets the buffers and the warning state and, with a control URI, opens its pose source
   * (samples are routed from the source's thread). @owner gives the pipeline clock. */
  bool start(GstElement *owner, const DeviationSettings &settings, std::string *err);
  void stop();
  bool hasSource() const { return have_source_; }
  const std::string &modelFrame() const { return settings_.model_frame; }

  /* Routes one control-model sample (connector<i> in the model frame) into the buffers. */
  bool takeSample(const tf::PoseSample &s, gint64 stamp_ns, std::string *why);
  /* Samples that were not connector<i> samples. */
  guint64 unmatchedSamples() const;
  const fusion::ConnectorModel &model() const { return model_; }

  /* Evaluates the registered detections of @meta (may be NULL) against the model. */
  void evaluate(const GstSfDetectionMeta *meta, const DeviationParams &params,
                DeviationOutcome *out);

private:
  DeviationSettings settings_;
  std::unique_ptr<PoseSource> source_;
  fusion::ConnectorModel model_;
  fusion::WarningState state_;
  bool have_source_ = false;
  mutable std::mutex mu_;
  guint64 unmatched_ = 0;
  /* reused per buffer */
  std::vector<fusion::DetectedConnector> detected_;
  std::vector<std::pair<int, Eigen::Vector3d>> ring_centres_;
  std::vector<Eigen::Vector3d> ring_pts_, centerline_;
};

/* The registration status as the start of an "unknown" reason. */
const char *registrationReasonPrefix(GstSfRegistrationStatus s);

} // namespace sf
