#include "sf-deviation-props.h"

namespace sf {

namespace {
enum Rel {
  CONTROL,
  CONTROL_STAMP,
  CONTROL_LATENCY,
  MODEL_FRAME,
  ACCEPTABLE,
  UNACCEPTABLE,
  SMOOTHING,
  HYSTERESIS,
  MAX_AGE,
  MAX_GAP,
  TOLERANCE,
  MAX_WAIT,
  UNCERTAINTY_MARGIN,
};
static_assert(UNCERTAINTY_MARGIN + 1 == kDeviationPropCount, "property count");
} // namespace

DeviationSettings DeviationProps::settings() const {
  DeviationSettings s;
  s.control = control;
  s.stamp = control_stamp;
  s.control_latency = control_latency;
  s.model_frame = model_frame;
  return s;
}

DeviationParams DeviationProps::params() const {
  DeviationParams p;
  p.warning.acceptable_mm = acceptable;
  p.warning.unacceptable_mm = unacceptable;
  p.warning.hysteresis_mm = hysteresis;
  p.warning.smoothing = (int)smoothing;
  p.warning.uncertainty_k = uncertainty_margin;
  p.lookup.max_age_ns = (gint64)MIN(max_age, (guint64)G_MAXINT64);
  p.lookup.max_gap_ns = (gint64)MIN(max_gap, (guint64)G_MAXINT64);
  p.lookup.tolerance_ns = (gint64)MIN(tolerance, (guint64)G_MAXINT64);
  p.max_wait_ns = (gint64)MIN(max_wait, (guint64)G_MAXINT64);
  return p;
}

void installDeviationProperties(GObjectClass *klass, guint first, const char *control_blurb) {
  const DeviationProps d;
  const GParamFlags rw = (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS);
  const GParamFlags ready = (GParamFlags)(rw | GST_PARAM_MUTABLE_READY);
  const GParamFlags playing = (GParamFlags)(rw | GST_PARAM_MUTABLE_PLAYING);
  const GParamFlags live = (GParamFlags)(rw | GST_PARAM_MUTABLE_PLAYING | GST_PARAM_CONTROLLABLE);
  g_object_class_install_property(
      klass, first + CONTROL,
      g_param_spec_string(
          "control", "Control model source",
          control_blurb ? control_blurb
                        : "Pose source of the commanded connector frames (samples named "
                          "connector<i>): igtl://HOST:PORT, udp://[ADDR:]PORT or file:///path; "
                          "unset: no control model",
          NULL, ready));
  g_object_class_install_property(
      klass, first + CONTROL_STAMP,
      g_param_spec_string(
          "control-stamp", "Control stamp mode",
          "How control-model samples are stamped: auto, arrival, sender (their time is a running "
          "time) or sender-unix (Unix time, synchronised clocks)",
          d.control_stamp.c_str(), ready));
  g_object_class_install_property(
      klass, first + CONTROL_LATENCY,
      g_param_spec_int64(
          "control-latency", "Control latency",
          "The control-model samples describe the arm this long before their stamp (ns)",
          -10 * GST_SECOND, 10 * GST_SECOND, d.control_latency, ready));
  g_object_class_install_property(
      klass, first + MODEL_FRAME,
      g_param_spec_string(
          "model-frame", "Model frame",
          "Frame of the commanded connector poses; the detections must be registered into it",
          d.model_frame.c_str(), ready));
  g_object_class_install_property(
      klass, first + ACCEPTABLE,
      g_param_spec_double(
          "acceptable", "Acceptable deviation",
          "Deviation (mm) up to which the warning level is 0; effective on the next buffer", 0.0,
          1000.0, d.acceptable, live));
  g_object_class_install_property(
      klass, first + UNACCEPTABLE,
      g_param_spec_double(
          "unacceptable", "Unacceptable deviation",
          "Deviation (mm) from which the warning level is 1 (alarm); linear in between; "
          "effective on the next buffer",
          0.0, 1000.0, d.unacceptable, live));
  g_object_class_install_property(
      klass, first + SMOOTHING,
      g_param_spec_uint(
          "smoothing", "Smoothing",
          "Median of each connector's deviation over this many frames, then the worst of them "
          "(1 = off; 3 ignores single-frame outliers and reacts one frame later)",
          1, 31, d.smoothing, playing));
  g_object_class_install_property(
      klass, first + HYSTERESIS,
      g_param_spec_double(
          "hysteresis", "Hysteresis",
          "A raised status (warning, alarm) is kept until the deviation is this far (mm) below "
          "the limit that raised it",
          0.0, 1000.0, d.hysteresis, playing));
  g_object_class_install_property(
      klass, first + MAX_AGE,
      g_param_spec_uint64(
          "max-age", "Maximum age",
          "A connector whose newest commanded pose is older than this at the capture time is "
          "stale (ns)",
          0, 60 * GST_SECOND, d.max_age, playing));
  g_object_class_install_property(
      klass, first + MAX_GAP,
      g_param_spec_uint64(
          "max-gap", "Maximum gap",
          "Commanded poses further apart than this are not interpolated between (ns)", 0,
          60 * GST_SECOND, d.max_gap, playing));
  g_object_class_install_property(
      klass, first + TOLERANCE,
      g_param_spec_uint64(
          "tolerance", "Tolerance",
          "How far outside the buffered commanded poses the nearest one is still used (ns)", 0,
          GST_SECOND, d.tolerance, playing));
  g_object_class_install_property(
      klass, first + MAX_WAIT,
      g_param_spec_uint64(
          "max-wait", "Maximum wait",
          "Wait this long (ns) for commanded poses of the capture time that have not arrived yet",
          0, GST_SECOND, d.max_wait, playing));
  g_object_class_install_property(
      klass, first + UNCERTAINTY_MARGIN,
      g_param_spec_double(
          "uncertainty-margin", "Uncertainty margin",
          "A ring whose detector reports the covariance of its centre counts with its deviation "
          "less this many standard deviations (along the deviation), i.e. a lower confidence "
          "bound: 1 = about 84 % one-sided, 2 = 98 %; 0 = covariances ignored. The reported "
          "deviations are "
          "unchanged; effective on the next buffer",
          0.0, 10.0, d.uncertainty_margin, live));
}

gboolean startDeviationMonitor(GstElement *element, const DeviationProps &props,
                               DeviationMonitor &monitor) {
  GST_OBJECT_LOCK(element);
  const DeviationSettings settings = props.settings();
  GST_OBJECT_UNLOCK(element);
  std::string err;
  if (!monitor.start(element, settings, &err)) {
    GST_ELEMENT_ERROR(element, RESOURCE, OPEN_READ,
                      ("Cannot open the control-model source: %s", err.c_str()), (NULL));
    return FALSE;
  }
  return TRUE;
}

bool setDeviationProperty(DeviationProps &p, guint rel, const GValue *v) {
  switch (rel) {
  case CONTROL:
    p.control = g_value_get_string(v) ? g_value_get_string(v) : "";
    return true;
  case CONTROL_STAMP:
    p.control_stamp = g_value_get_string(v) ? g_value_get_string(v) : "auto";
    return true;
  case CONTROL_LATENCY:
    p.control_latency = g_value_get_int64(v);
    return true;
  case MODEL_FRAME:
    p.model_frame = g_value_get_string(v) ? g_value_get_string(v) : "sf_base";
    return true;
  case ACCEPTABLE:
    p.acceptable = g_value_get_double(v);
    return true;
  case UNACCEPTABLE:
    p.unacceptable = g_value_get_double(v);
    return true;
  case SMOOTHING:
    p.smoothing = g_value_get_uint(v);
    return true;
  case HYSTERESIS:
    p.hysteresis = g_value_get_double(v);
    return true;
  case MAX_AGE:
    p.max_age = g_value_get_uint64(v);
    return true;
  case MAX_GAP:
    p.max_gap = g_value_get_uint64(v);
    return true;
  case TOLERANCE:
    p.tolerance = g_value_get_uint64(v);
    return true;
  case MAX_WAIT:
    p.max_wait = g_value_get_uint64(v);
    return true;
  case UNCERTAINTY_MARGIN:
    p.uncertainty_margin = g_value_get_double(v);
    return true;
  default:
    return false;
  }
}

bool getDeviationProperty(const DeviationProps &p, guint rel, GValue *v) {
  switch (rel) {
  case CONTROL:
    g_value_set_string(v, p.control.empty() ? NULL : p.control.c_str());
    return true;
  case CONTROL_STAMP:
    g_value_set_string(v, p.control_stamp.c_str());
    return true;
  case CONTROL_LATENCY:
    g_value_set_int64(v, p.control_latency);
    return true;
  case MODEL_FRAME:
    g_value_set_string(v, p.model_frame.c_str());
    return true;
  case ACCEPTABLE:
    g_value_set_double(v, p.acceptable);
    return true;
  case UNACCEPTABLE:
    g_value_set_double(v, p.unacceptable);
    return true;
  case SMOOTHING:
    g_value_set_uint(v, p.smoothing);
    return true;
  case HYSTERESIS:
    g_value_set_double(v, p.hysteresis);
    return true;
  case MAX_AGE:
    g_value_set_uint64(v, p.max_age);
    return true;
  case MAX_GAP:
    g_value_set_uint64(v, p.max_gap);
    return true;
  case TOLERANCE:
    g_value_set_uint64(v, p.tolerance);
    return true;
  case MAX_WAIT:
    g_value_set_uint64(v, p.max_wait);
    return true;
  case UNCERTAINTY_MARGIN:
    g_value_set_double(v, p.uncertainty_margin);
    return true;
  default:
    return false;
  }
}

} // namespace sf
