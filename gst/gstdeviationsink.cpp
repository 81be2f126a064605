/* gst-stiffflop
 *
 * SECTION:element-deviationsink
 * @title: deviationsink
 *
 * The second-level observer of the design document (section 8.3): compares the connector
 * frames commanded by the arm's control model with the ring markers the vision system detected
 * and registered into the arm base frame (by framexform), and posts a normalised warning level.
 *
 * Per buffer: the control model's connector poses (from the #GstDeviationSink:control pose
 * source, or pushed with #GstDeviationSink::push-pose / #GstDeviationSink::push-json; samples
 * named `connector<i>` in #GstDeviationSink:model-frame) are interpolated at the frame's capture
 * time (the registration stamp) and matched to the registered rings by index. Per connector the
 * position deviation (mm) and the angle between ring normal and commanded backbone tangent
 * (degrees) are computed; the worst deviation (optionally smoothed: the largest of the
 * connectors' medians over #GstDeviationSink:smoothing frames) is mapped to the level
 *
 *   level = clamp ((d - acceptable) / (unacceptable - acceptable), 0, 1)
 *
 * and the status ok (level 0), warning (0 < level < 1) or alarm (level 1), with optional
 * #GstDeviationSink:hysteresis. A ring whose detector reports the covariance of its centre
 * counts with its deviation less #GstDeviationSink:uncertainty-margin standard deviations
 * (along the deviation): a lower confidence bound, so that a ring the detector knows only to
 * +-2 mm cannot raise a 4 mm alarm on its own; the reported deviations are not changed. When
 * anything needed is missing or stale (no meta, detections not registered, tracker stale, no
 * control-model data, no ring with a known index) the status is unknown, the level -1 (never 0) and
 * the reason says why.
 *
 * It also fits a smooth backbone (centripetal Catmull-Rom spline) through the registered ring
 * centres and reports how well the arm's registered 3-D centre line (svmdetect) agrees with it.
 *
 * Messages (outside any lock):
 *  - an element message `stiffflop-deviation` per buffer (or per #GstDeviationSink:interval)
 *    with fields timestamp, stream-time, running-time, duration, level, status, reason,
 *    max-deviation-mm, max-angle-deg, smoothed-deviation-mm, worst-connector, capture-time,
 *    connector-index[], deviation-mm[], angle-deg[], detected[], commanded[], sigma-mm[],
 *    backbone-points, centerline-rms-mm, centerline-max-mm; parse it with
 *    gst_sf_deviation_message_parse() (gst/stiffflop/sf-deviation-message.h);
 *  - a warning message (details: warning-type=deviation-alarm) when the status enters alarm,
 *    an info message when it leaves alarm.
 * With #GstDeviationSink:location every decision is also written as one JSON line.
 *
 * ## Example launch line
 * |[
 * gst-launch-1.0 armsynthsrc ! ringdetect ! framexform config=tree.json ! \
 *     deviationsink control=udp://127.0.0.1:5006 acceptable=2 unacceptable=4 smoothing=3 \
 *     location=decisions.jsonl
 * ]|
 */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <gst/base/gstbasesink.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <mutex>
#include <thread>

#include "common/sf-pose-source.h"
#include "common/sf-deviation-monitor.h"
#include "common/sf-deviation-props.h"

GST_DEBUG_CATEGORY_STATIC(gst_deviation_sink_debug);
#define GST_CAT_DEFAULT gst_deviation_sink_debug

#define GST_TYPE_DEVIATION_SINK (gst_deviation_sink_get_type())
G_DECLARE_FINAL_TYPE(GstDeviationSink, gst_deviation_sink, GST, DEVIATION_SINK, GstBaseSink)

#define DEFAULT_POST_MESSAGES TRUE
#define DEFAULT_INTERVAL 0
#define DEFAULT_LOCATION NULL

namespace {
struct Impl {
  /* control-model source, connector buffers, evaluation and warning state, shared with
   * detectoverlay / modelview (gst/common/sf-deviation-monitor.h) */
  sf::DeviationMonitor monitor;
  sf::DeviationOutcome outcome;
  /* reused per buffer */
  std::vector<GstSfConnectorDeviation> conns;
  std::string line, reason;
  FILE *log = nullptr;
  /* interval accumulation */
  bool acc_active = false;
  GstClockTime acc_start = GST_CLOCK_TIME_NONE;
  double acc_level = -1, acc_dev = -1;
  GstSfDeviationStatus acc_status = GST_SF_DEVIATION_UNKNOWN;
  /* results (object lock) */
  double last_level = -1;
  GstSfDeviationStatus last_status = GST_SF_DEVIATION_UNKNOWN;
  guint64 buffers = 0, alarms = 0, unknown = 0, rejected_samples = 0, unmatched_samples = 0;
};
} // namespace

struct _GstDeviationSink {
  GstBaseSink parent;

  /* properties (object lock) */
  sf::DeviationProps *deviation; /* control model, limits, lookup rules (shared with
                                  * detectoverlay and modelview) */
  guint64 interval;
  gboolean post_messages;
  gchar *location;

  Impl *impl;
};

enum {
  PROP_0,
  PROP_CONTROL,
  PROP_CONTROL_STAMP,
  PROP_CONTROL_LATENCY,
  PROP_MODEL_FRAME,
  PROP_ACCEPTABLE,
  PROP_UNACCEPTABLE,
  PROP_SMOOTHING,
  PROP_HYSTERESIS,
  PROP_MAX_AGE,
  PROP_MAX_GAP,
  PROP_TOLERANCE,
  PROP_MAX_WAIT,
  PROP_UNCERTAINTY_MARGIN,
  PROP_POST_MESSAGES,
  PROP_INTERVAL,
  PROP_LOCATION,
  PROP_LEVEL,
  PROP_STATUS,
  PROP_STATS,
};
static_assert(PROP_POST_MESSAGES == PROP_CONTROL + sf::kDeviationPropCount,
              "the shared deviation properties come first, in their own order");

G_DEFINE_TYPE_WITH_CODE(
    GstDeviationSink, gst_deviation_sink, GST_TYPE_BASE_SINK,
    GST_DEBUG_CATEGORY_INIT(gst_deviation_sink_debug, "deviationsink", 0,
                            "stiffflop deviation between control model and detections"));
GST_ELEMENT_REGISTER_DEFINE(deviationsink, "deviationsink", GST_RANK_NONE, GST_TYPE_DEVIATION_SINK);

static GstStaticPadTemplate sink_template = GST_STATIC_PAD_TEMPLATE(
    "sink", GST_PAD_SINK, GST_PAD_ALWAYS, GST_STATIC_CAPS("video/x-raw(ANY)"));

static void set_string(gchar **dst, const GValue *v, const char *fallback) {
  g_free(*dst);
  const gchar *s = g_value_get_string(v);
  *dst = g_strdup(s && *s ? s : fallback);
}

static void gst_deviation_sink_set_property(GObject *object, guint prop_id, const GValue *value,
                                            GParamSpec *pspec) {
  GstDeviationSink *self = GST_DEVIATION_SINK(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_POST_MESSAGES:
    self->post_messages = g_value_get_boolean(value);
    break;
  case PROP_INTERVAL:
    self->interval = g_value_get_uint64(value);
    break;
  case PROP_LOCATION:
    set_string(&self->location, value, NULL);
    break;
  default:
    if (prop_id < PROP_CONTROL || prop_id >= PROP_CONTROL + sf::kDeviationPropCount ||
        !sf::setDeviationProperty(*self->deviation, prop_id - PROP_CONTROL, value))
      G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void gst_deviation_sink_get_property(GObject *object, guint prop_id, GValue *value,
                                            GParamSpec *pspec) {
  GstDeviationSink *self = GST_DEVIATION_SINK(object);
  Impl *impl = self->impl;
  if (prop_id == PROP_STATS) {
    const guint64 acc = impl->monitor.model().accepted(), rej = impl->monitor.model().rejected();
    const guint64 unmatched = impl->monitor.unmatchedSamples();
    sf::SourceStats st;
    std::string uri;
    GST_OBJECT_LOCK(self);
    if (const sf::PoseSource *src = impl->monitor.source()) {
      st = src->stats();
      uri = src->uri();
    }
    GstStructure *s = gst_structure_new(
        "deviationsink-stats", "buffers", G_TYPE_UINT64, impl->buffers, "alarms", G_TYPE_UINT64,
        impl->alarms, "unknown", G_TYPE_UINT64, impl->unknown, "model-samples", G_TYPE_UINT64, acc,
        "model-samples-rejected", G_TYPE_UINT64, rej + impl->rejected_samples,
        "model-samples-unmatched", G_TYPE_UINT64, unmatched, "source", G_TYPE_STRING, uri.c_str(),
        "source-received", G_TYPE_UINT64, st.received, "source-malformed", G_TYPE_UINT64,
        st.malformed, "source-connected", G_TYPE_BOOLEAN, st.connected, NULL);
    GST_OBJECT_UNLOCK(self);
    g_value_take_boxed(value, s);
    return;
  }
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_POST_MESSAGES:
    g_value_set_boolean(value, self->post_messages);
    break;
  case PROP_INTERVAL:
    g_value_set_uint64(value, self->interval);
    break;
  case PROP_LOCATION:
    g_value_set_string(value, self->location);
    break;
  case PROP_LEVEL:
    g_value_set_double(value, impl->last_level);
    break;
  case PROP_STATUS:
    g_value_set_string(value, gst_sf_deviation_status_to_string(impl->last_status));
    break;
  default:
    if (prop_id < PROP_CONTROL || prop_id >= PROP_CONTROL + sf::kDeviationPropCount ||
        !sf::getDeviationProperty(*self->deviation, prop_id - PROP_CONTROL, value))
      G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

/* Routes one control-model sample into the connector buffers (any thread). */
static gboolean gst_deviation_sink_start(GstBaseSink *sink) {
  GstDeviationSink *self = GST_DEVIATION_SINK(sink);
  Impl *impl = self->impl;
  GST_OBJECT_LOCK(self);
  const std::string location = self->location ? self->location : "";
  GST_OBJECT_UNLOCK(self);

  impl->acc_active = false;
  GST_OBJECT_LOCK(self);
  impl->buffers = impl->alarms = impl->unknown = impl->rejected_samples = 0;
  impl->unmatched_samples = 0;
  impl->last_level = -1;
  impl->last_status = GST_SF_DEVIATION_UNKNOWN;
  GST_OBJECT_UNLOCK(self);

  if (!location.empty()) {
    impl->log = fopen(location.c_str(), "w");
    if (!impl->log) {
      GST_ELEMENT_ERROR(
          self, RESOURCE, OPEN_WRITE,
          ("Could not open \"%s\" for writing: %s.", location.c_str(), g_strerror(errno)), (NULL));
      return FALSE;
    }
  }
  if (!sf::startDeviationMonitor(GST_ELEMENT(self), *self->deviation, impl->monitor)) {
    if (impl->log) { /* stop() is not called after a failed start() */
      fclose(impl->log);
      impl->log = nullptr;
    }
    return FALSE;
  }
  return TRUE;
}

static gboolean gst_deviation_sink_stop(GstBaseSink *sink) {
  GstDeviationSink *self = GST_DEVIATION_SINK(sink);
  Impl *impl = self->impl;
  impl->monitor.stop();
  if (impl->log) {
    fclose(impl->log);
    impl->log = nullptr;
  }
  return TRUE;
}

static void append_json_string(std::string &out, const std::string &s) {
  out += '"';
  for (unsigned char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += char(c);
    } else if (c < 0x20) {
      char b[8];
      snprintf(b, sizeof b, "\\u%04x", c);
      out += b;
    } else {
      out += char(c);
    }
  }
  out += '"';
}

static void append_num(std::string &out, double v) {
  char b[32];
  if (!std::isfinite(v))
    out += "null";
  else {
    g_ascii_formatd(b, sizeof b, "%.4f", v);
    out += b;
  }
}

static GstFlowReturn gst_deviation_sink_render(GstBaseSink *sink, GstBuffer *buf) {
  GstDeviationSink *self = GST_DEVIATION_SINK(sink);
  Impl *impl = self->impl;

  const GstClockTime pts = GST_BUFFER_PTS(buf);
  if (GST_CLOCK_TIME_IS_VALID(pts))
    gst_object_sync_values(GST_OBJECT(self), pts);

  GST_OBJECT_LOCK(self);
  const sf::DeviationParams params = self->deviation->params();
  const sf::fusion::WarningParams &wp = params.warning;
  const gboolean post = self->post_messages;
  const guint64 interval = self->interval;
  GST_OBJECT_UNLOCK(self);

  const GstSegment *seg = &sink->segment;
  GstClockTime stream_time = GST_CLOCK_TIME_NONE, running_time = GST_CLOCK_TIME_NONE;
  if (GST_CLOCK_TIME_IS_VALID(pts) && seg->format == GST_FORMAT_TIME) {
    stream_time = gst_segment_to_stream_time(seg, GST_FORMAT_TIME, pts);
    running_time = gst_segment_to_running_time(seg, GST_FORMAT_TIME, pts);
  }

  GstSfDeviation dev;
  gst_sf_deviation_init(&dev);
  dev.timestamp = pts;
  dev.stream_time = stream_time;
  dev.running_time = running_time;
  dev.duration = GST_BUFFER_DURATION(buf);
  impl->conns.clear();
  sf::DeviationOutcome &out = impl->outcome;
  try {
    impl->monitor.evaluate(gst_buffer_get_sf_detection_meta(buf), params, &out);
  } catch (const std::exception &e) {
    GST_ELEMENT_ERROR(self, STREAM, FAILED, ("Deviation computation failed."), ("%s", e.what()));
    return GST_FLOW_ERROR;
  }
  const sf::fusion::Evaluation &ev = out.evaluation;
  const sf::fusion::Decision &d = out.decision;
  const bool known = out.known;
  for (const auto &c : ev.connectors) {
    GstSfConnectorDeviation g;
    g.index = c.index;
    g.deviation_mm = c.deviation_mm;
    g.angle_deg = c.angle_deg;
    g.sigma_mm = c.sigma_mm;
    for (int k = 0; k < 3; ++k) {
      g.detected[k] = c.detected[k];
      g.commanded[k] = c.commanded[k];
    }
    impl->conns.push_back(g);
  }
  if (out.capture_time >= 0)
    dev.capture_time = (GstClockTime)out.capture_time;
  dev.backbone_points = out.backbone_points;
  dev.centerline_rms_mm = out.centerline_rms_mm;
  dev.centerline_max_mm = out.centerline_max_mm;
  dev.level = d.level;
  dev.status = (GstSfDeviationStatus)d.status;
  dev.max_deviation_mm = known ? ev.worst_mm : -1;
  dev.max_angle_deg = known ? ev.worst_angle_deg : -1;
  dev.smoothed_deviation_mm = d.smoothed_mm;
  dev.worst_connector = known ? ev.worst_index : -1;
  dev.reason = (gchar *)out.reason.c_str(); /* borrowed: not cleared below */
  dev.n_connectors = (guint)impl->conns.size();
  dev.connectors = impl->conns.data();

  /* interval: accumulate the worst and post when the interval is full */
  bool post_now = post;
  if (post && interval > 0 && GST_CLOCK_TIME_IS_VALID(running_time)) {
    if (!impl->acc_active) {
      impl->acc_active = true;
      impl->acc_start = running_time;
      impl->acc_level = -1;
      impl->acc_dev = -1;
      impl->acc_status = GST_SF_DEVIATION_UNKNOWN;
    }
    impl->acc_level = std::max(impl->acc_level, dev.level);
    impl->acc_dev = std::max(impl->acc_dev, dev.max_deviation_mm);
    if (dev.status != GST_SF_DEVIATION_UNKNOWN && dev.status > impl->acc_status)
      impl->acc_status = dev.status;
    const GstClockTime end =
        running_time + (GST_BUFFER_DURATION_IS_VALID(buf) ? GST_BUFFER_DURATION(buf) : 0);
    post_now = end - impl->acc_start >= interval;
    if (post_now) {
      dev.duration = end - impl->acc_start;
      dev.level = impl->acc_level;
      dev.max_deviation_mm = impl->acc_dev;
      dev.status = impl->acc_status;
      impl->acc_active = false;
    }
  }

  if (impl->log) {
    std::string &l = impl->line;
    l.clear();
    l += "{\"pts\":";
    l += GST_CLOCK_TIME_IS_VALID(pts) ? std::to_string(pts) : "null";
    l += ",\"running_time\":";
    l += GST_CLOCK_TIME_IS_VALID(running_time) ? std::to_string(running_time) : "null";
    l += ",\"capture_time\":";
    l += GST_CLOCK_TIME_IS_VALID(dev.capture_time) ? std::to_string(dev.capture_time) : "null";
    l += ",\"level\":";
    append_num(l, d.level);
    l += ",\"status\":\"";
    l += sf::fusion::warningStatusName(d.status);
    l += "\",\"reason\":";
    append_json_string(l, out.reason);
    l += ",\"max_deviation_mm\":";
    append_num(l, known ? ev.worst_mm : -1);
    l += ",\"smoothed_deviation_mm\":";
    append_num(l, d.smoothed_mm);
    l += ",\"connectors\":[";
    for (size_t i = 0; i < impl->conns.size(); ++i) {
      const auto &c = impl->conns[i];
      l += i ? ",{\"index\":" : "{\"index\":";
      l += std::to_string(c.index);
      l += ",\"deviation_mm\":";
      append_num(l, c.deviation_mm);
      l += ",\"angle_deg\":";
      append_num(l, c.angle_deg);
      l += ",\"sigma_mm\":";
      append_num(l, c.sigma_mm);
      l += ",\"detected\":[";
      for (int k = 0; k < 3; ++k) {
        if (k)
          l += ',';
        append_num(l, c.detected[k]);
      }
      l += "],\"commanded\":[";
      for (int k = 0; k < 3; ++k) {
        if (k)
          l += ',';
        append_num(l, c.commanded[k]);
      }
      l += "]}";
    }
    l += "],\"backbone\":[";
    for (size_t i = 0; i < out.backbone.size(); ++i) {
      l += i ? ",[" : "[";
      for (int k = 0; k < 3; ++k) {
        if (k)
          l += ',';
        append_num(l, out.backbone[i][k]);
      }
      l += ']';
    }
    l += "],\"centerline_rms_mm\":";
    append_num(l, dev.centerline_rms_mm);
    l += "}\n";
    if (fwrite(l.data(), 1, l.size(), impl->log) != l.size() || fflush(impl->log) != 0) {
      GST_ELEMENT_ERROR(self, RESOURCE, WRITE,
                        ("Could not write the decision log: %s.", g_strerror(errno)), (NULL));
      return GST_FLOW_ERROR;
    }
  }

  GST_OBJECT_LOCK(self);
  impl->buffers++;
  if (d.entered_alarm)
    impl->alarms++;
  if (d.status == sf::fusion::WarningStatus::Unknown)
    impl->unknown++;
  impl->last_level = d.level;
  impl->last_status = (GstSfDeviationStatus)d.status;
  GST_OBJECT_UNLOCK(self);

  if (post_now) {
    GstStructure *s = gst_sf_deviation_to_structure(&dev);
    gst_element_post_message(GST_ELEMENT(self), gst_message_new_element(GST_OBJECT(self), s));
  }
  if (d.entered_alarm) {
    GST_ELEMENT_WARNING_WITH_DETAILS(
        self, STREAM, FAILED,
        ("Deviation alarm: connector %d is %.1f mm from the position commanded by the control "
         "model (unacceptable: %.1f mm).",
         ev.worst_index, ev.worst_mm, wp.unacceptable_mm),
        (NULL),
        ("warning-type", G_TYPE_STRING, "deviation-alarm", "level", G_TYPE_DOUBLE, d.level,
         "connector", G_TYPE_INT, ev.worst_index, "deviation-mm", G_TYPE_DOUBLE, ev.worst_mm,
         NULL));
  } else if (d.left_alarm) {
    GST_ELEMENT_INFO_WITH_DETAILS(
        self, STREAM, FAILED,
        ("Deviation alarm ended: status %s.", sf::fusion::warningStatusName(d.status)), (NULL),
        ("info-type", G_TYPE_STRING, "deviation-alarm-ended", "status", G_TYPE_STRING,
         sf::fusion::warningStatusName(d.status), NULL));
  }
  return GST_FLOW_OK;
}

static gboolean gst_deviation_sink_push_sample(GstDeviationSink *self, sf::tf::PoseSample &s,
                                               guint64 stamp) {
  gint64 t;
  if (GST_CLOCK_TIME_IS_VALID(stamp))
    t = (gint64)stamp;
  else if (s.has_time)
    t = (gint64)llround(s.time_s * 1e9);
  else {
    const GstClockTime now = sf::elementRunningTimeClock(GST_ELEMENT(self))();
    if (!GST_CLOCK_TIME_IS_VALID(now))
      return FALSE;
    t = (gint64)now;
  }
  std::string why;
  if (!self->impl->monitor.takeSample(s, t, &why)) {
    GST_DEBUG_OBJECT(self, "pushed connector pose rejected: %s", why.c_str());
    return FALSE;
  }
  return TRUE;
}

static gboolean gst_deviation_sink_push_pose(GstDeviationSink *self, const gchar *name,
                                             const gchar *parent, guint64 running_time, gdouble x,
                                             gdouble y, gdouble z, gdouble qw, gdouble qx,
                                             gdouble qy, gdouble qz) {
  if (!name)
    return FALSE;
  sf::tf::PoseSample s;
  s.name = name;
  s.parent = parent ? parent : "";
  s.position[0] = x;
  s.position[1] = y;
  s.position[2] = z;
  s.quaternion[0] = qw;
  s.quaternion[1] = qx;
  s.quaternion[2] = qy;
  s.quaternion[3] = qz;
  s.has_quaternion = true;
  return gst_deviation_sink_push_sample(self, s, running_time);
}

static gboolean gst_deviation_sink_push_json(GstDeviationSink *self, const gchar *json,
                                             guint64 running_time) {
  std::vector<sf::tf::PoseSample> v;
  std::string why;
  if (!json || !sf::parsePoseJson(json, -1, &v, &why))
    return FALSE;
  gboolean ok = TRUE;
  for (auto &s : v)
    ok &= gst_deviation_sink_push_sample(self, s, running_time);
  return ok;
}

static void gst_deviation_sink_finalize(GObject *object) {
  GstDeviationSink *self = GST_DEVIATION_SINK(object);
  delete self->deviation;
  g_free(self->location);
  delete self->impl;
  G_OBJECT_CLASS(gst_deviation_sink_parent_class)->finalize(object);
}

static void gst_deviation_sink_class_init(GstDeviationSinkClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseSinkClass *sink_class = GST_BASE_SINK_CLASS(klass);

  gobject_class->set_property = gst_deviation_sink_set_property;
  gobject_class->get_property = gst_deviation_sink_get_property;
  gobject_class->finalize = gst_deviation_sink_finalize;

  const GParamFlags rw = (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS);
  const GParamFlags ready = (GParamFlags)(rw | GST_PARAM_MUTABLE_READY);
  const GParamFlags playing = (GParamFlags)(rw | GST_PARAM_MUTABLE_PLAYING);
  const GParamFlags ro = (GParamFlags)(G_PARAM_READABLE | G_PARAM_STATIC_STRINGS);

  sf::installDeviationProperties(
      gobject_class, PROP_CONTROL,
      "Pose source of the commanded connector frames (samples named connector<i>): "
      "igtl://HOST:PORT, udp://[ADDR:]PORT or file:///path; unset: poses are pushed with the "
      "push-pose / push-json signals");
  g_object_class_install_property(
      gobject_class, PROP_POST_MESSAGES,
      g_param_spec_boolean(
          "post-messages", "Post messages",
          "Post a stiffflop-deviation element message per buffer (or per interval)",
          DEFAULT_POST_MESSAGES, playing));
  g_object_class_install_property(
      gobject_class, PROP_INTERVAL,
      g_param_spec_uint64(
          "interval", "Interval",
          "Post one message per this much running time (ns) carrying the worst level, "
          "deviation and status of the interval; 0 = one message per buffer",
          0, G_MAXUINT64, DEFAULT_INTERVAL, playing));
  g_object_class_install_property(
      gobject_class, PROP_LOCATION,
      g_param_spec_string(
          "location", "Location",
          "Write every decision as one JSON line to this file (truncated at start); unset: no log",
          DEFAULT_LOCATION, ready));
  g_object_class_install_property(
      gobject_class, PROP_LEVEL,
      g_param_spec_double("level", "Level",
                          "Warning level of the last buffer (0..1, -1 when unknown)", -1.0, 1.0,
                          -1.0, ro));
  g_object_class_install_property(
      gobject_class, PROP_STATUS,
      g_param_spec_string("status", "Status",
                          "Status of the last buffer: ok, warning, alarm or unknown", "unknown",
                          ro));
  g_object_class_install_property(
      gobject_class, PROP_STATS,
      g_param_spec_boxed(
          "stats", "Statistics",
          "Counters: buffers, alarms entered, unknown decisions, control-model samples accepted, "
          "rejected and unmatched, and the source's received / malformed counts",
          GST_TYPE_STRUCTURE, ro));

  /**
   * GstDeviationSink::push-pose:
   * @name: connector<i>
   * @parent: frame of the pose (empty: model-frame)
   * @running_time: time the pose is commanded for (ns, running time)
   *
   * Pushes one commanded connector pose (mm, quaternion w x y z; its z axis is the backbone
   * tangent). Returns %TRUE when stored.
   */
  g_signal_new_class_handler(
      "push-pose", G_TYPE_FROM_CLASS(klass), (GSignalFlags)(G_SIGNAL_RUN_LAST | G_SIGNAL_ACTION),
      G_CALLBACK(gst_deviation_sink_push_pose), NULL, NULL, NULL, G_TYPE_BOOLEAN, 10, G_TYPE_STRING,
      G_TYPE_STRING, G_TYPE_UINT64, G_TYPE_DOUBLE, G_TYPE_DOUBLE, G_TYPE_DOUBLE, G_TYPE_DOUBLE,
      G_TYPE_DOUBLE, G_TYPE_DOUBLE, G_TYPE_DOUBLE);
  /**
   * GstDeviationSink::push-json:
   * @json: one connector sample or an array of them (docs/pose-streams.md, optional "normal")
   * @running_time: stamp (ns), or GST_CLOCK_TIME_NONE to use the samples' "time"
   */
  g_signal_new_class_handler("push-json", G_TYPE_FROM_CLASS(klass),
                             (GSignalFlags)(G_SIGNAL_RUN_LAST | G_SIGNAL_ACTION),
                             G_CALLBACK(gst_deviation_sink_push_json), NULL, NULL, NULL,
                             G_TYPE_BOOLEAN, 2, G_TYPE_STRING, G_TYPE_UINT64);

  gst_element_class_set_static_metadata(
      element_class, "Control model vs. vision deviation warning", "Sink/Analyzer/Metadata",
      "Compares the connector frames commanded by the arm's control model with the registered "
      "ring detections and posts a normalised warning level and status on the bus",
      "gst-stiffflop developers");
  gst_element_class_add_static_pad_template(element_class, &sink_template);

  sink_class->start = GST_DEBUG_FUNCPTR(gst_deviation_sink_start);
  sink_class->stop = GST_DEBUG_FUNCPTR(gst_deviation_sink_stop);
  sink_class->render = GST_DEBUG_FUNCPTR(gst_deviation_sink_render);
}

static void gst_deviation_sink_init(GstDeviationSink *self) {
  self->deviation = new sf::DeviationProps();
  self->post_messages = DEFAULT_POST_MESSAGES;
  self->interval = DEFAULT_INTERVAL;
  self->location = DEFAULT_LOCATION;
  self->impl = new Impl();
  gst_base_sink_set_sync(GST_BASE_SINK(self), TRUE);
}
