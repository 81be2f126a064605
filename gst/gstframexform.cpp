/* gst-stiffflop
 *
 * SECTION:element-framexform
 * @title: framexform
 *
 * Registers the detections of every frame into the arm base frame. The element keeps a
 * transformation tree (frames, static calibration links and moving links fed by the optical
 * tracker, see docs/framexform.md and docs/pose-streams.md), looks up the transform camera ->
 * #GstFrameXform:target-frame at the frame's capture time (running time +
 * #GstFrameXform:video-offset), evaluating every moving link at that one time (linear
 * translation, SLERP rotation between the samples around it) and writes, into the detection
 * meta, the registered ring centres and normals (`center_target`, `normal_target`), the arm's
 * registered centre line (`centerline_target`) and the registration entry (transform, capture
 * time, age of the oldest tracker sample used, status and reason).
 *
 * When the lookup fails (no tracker data, stale stream, gap, data not arrived yet, locator
 * outside the measurement volume, unknown frame) the detections stay unregistered, the
 * registration entry holds the failure status and a full-sentence reason, a warning is posted
 * at most every #GstFrameXform:warning-interval, and nothing is extrapolated or invented.
 * Frames pass through untouched; buffers without a detection meta are passed on unchanged.
 *
 * Tracker poses come from the sources named in the configuration file (`igtl://HOST:PORT`
 * OpenIGTLink, `udp://[ADDR:]PORT` JSON datagrams, `file:///path` CSV / JSON Lines replay) or
 * from the application through the #GstFrameXform::push-pose and #GstFrameXform::push-json
 * action signals.
 *
 * ## Example launch lines
 * |[
 * gst-launch-1.0 armsynthsrc tracker-location=tracker.jsonl ! ringdetect ! \
 *     framexform config=pipelines/tree.json ! metajson location=registered.jsonl ! fakesink
 * gst-launch-1.0 decklinkvideosrc ! videoconvert ! ringdetect calibration=endo.yaml ! \
 *     framexform config=tree.json video-offset=-40000000 ! deviationsink config=connectors.json
 * ]|
 */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <gst/base/gstbasetransform.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>

#include <cstring>
#include <memory>
#include <mutex>

#include "common/sf-element-util.h"
#include "common/sf-tree-config.h"

GST_DEBUG_CATEGORY_STATIC(gst_frame_xform_debug);
#define GST_CAT_DEFAULT gst_frame_xform_debug

#define GST_TYPE_FRAME_XFORM (gst_frame_xform_get_type())
G_DECLARE_FINAL_TYPE(GstFrameXform, gst_frame_xform, GST, FRAME_XFORM, GstBaseTransform)

#define DEFAULT_CONFIG NULL
#define DEFAULT_TARGET_FRAME "sf_base"
#define DEFAULT_VIDEO_OFFSET 0
#define DEFAULT_MAX_AGE (200 * GST_MSECOND)
#define DEFAULT_MAX_GAP (500 * GST_MSECOND)
#define DEFAULT_TOLERANCE (5 * GST_MSECOND)
#define DEFAULT_MAX_WAIT (20 * GST_MSECOND)
#define DEFAULT_BUFFER_LENGTH (10 * GST_SECOND)
#define DEFAULT_WARNING_INTERVAL (1 * GST_SECOND)

namespace {
struct Impl {
  std::mutex inputs_mu; /* guards inputs against push signals from application threads */
  std::unique_ptr<sf::TreeInputs> inputs;
  sf::tf::TransformTree::Path path;
  std::string path_target, path_source;
  bool path_ok = false;
  sf::tf::TreeLookup path_failure;
  gint64 last_warning_us = 0;
  GstSfRegistrationStatus last_status = GST_SF_REGISTRATION_NONE;
  guint64 frames = 0, registered = 0, failed = 0, without_meta = 0;
  guint64 per_status[GST_SF_REGISTRATION_ERROR + 1] = {};
  std::string last_reason;
};
} // namespace

struct _GstFrameXform {
  GstBaseTransform parent;

  /* properties (object lock) */
  gchar *config;
  gchar *target_frame;
  gint64 video_offset;
  guint64 max_age, max_gap, tolerance, max_wait, buffer_length, warning_interval;

  Impl *impl;
};

enum {
  PROP_0,
  PROP_CONFIG,
  PROP_TARGET_FRAME,
  PROP_VIDEO_OFFSET,
  PROP_MAX_AGE,
  PROP_MAX_GAP,
  PROP_TOLERANCE,
  PROP_MAX_WAIT,
  PROP_BUFFER_LENGTH,
  PROP_WARNING_INTERVAL,
  PROP_STATS,
};

enum { SIGNAL_PUSH_POSE, SIGNAL_PUSH_JSON, N_SIGNALS };
static guint signals[N_SIGNALS];

G_DEFINE_TYPE_WITH_CODE(
    GstFrameXform, gst_frame_xform, GST_TYPE_BASE_TRANSFORM,
    GST_DEBUG_CATEGORY_INIT(gst_frame_xform_debug, "framexform", 0,
                            "stiffflop registration of detections into the arm base frame"));
GST_ELEMENT_REGISTER_DEFINE(framexform, "framexform", GST_RANK_NONE, GST_TYPE_FRAME_XFORM);

static GstStaticPadTemplate sink_template = GST_STATIC_PAD_TEMPLATE(
    "sink", GST_PAD_SINK, GST_PAD_ALWAYS, GST_STATIC_CAPS("video/x-raw(ANY)"));
static GstStaticPadTemplate src_template = GST_STATIC_PAD_TEMPLATE(
    "src", GST_PAD_SRC, GST_PAD_ALWAYS, GST_STATIC_CAPS("video/x-raw(ANY)"));

static GstSfRegistrationStatus status_from_lookup(sf::tf::LookupStatus s) {
  using L = sf::tf::LookupStatus;
  switch (s) {
  case L::Ok:
    return GST_SF_REGISTRATION_OK;
  case L::NoData:
  case L::TooOld:
  case L::NotVisible:
    return GST_SF_REGISTRATION_NO_TRACKER_DATA;
  case L::Future:
    return GST_SF_REGISTRATION_FUTURE;
  case L::Stale:
    return GST_SF_REGISTRATION_STALE;
  case L::Gap:
    return GST_SF_REGISTRATION_GAP;
  case L::OutOfVolume:
    return GST_SF_REGISTRATION_OUT_OF_VOLUME;
  case L::UnknownFrame:
  case L::NotConnected:
    return GST_SF_REGISTRATION_ERROR;
  }
  return GST_SF_REGISTRATION_ERROR;
}

static void gst_frame_xform_set_property(GObject *object, guint prop_id, const GValue *value,
                                         GParamSpec *pspec) {
  GstFrameXform *self = GST_FRAME_XFORM(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_CONFIG:
    g_free(self->config);
    self->config = g_value_dup_string(value);
    break;
  case PROP_TARGET_FRAME:
    g_free(self->target_frame);
    self->target_frame = g_value_dup_string(value);
    if (!self->target_frame || !*self->target_frame) {
      g_free(self->target_frame);
      self->target_frame = g_strdup(DEFAULT_TARGET_FRAME);
    }
    break;
  case PROP_VIDEO_OFFSET:
    self->video_offset = g_value_get_int64(value);
    break;
  case PROP_MAX_AGE:
    self->max_age = g_value_get_uint64(value);
    break;
  case PROP_MAX_GAP:
    self->max_gap = g_value_get_uint64(value);
    break;
  case PROP_TOLERANCE:
    self->tolerance = g_value_get_uint64(value);
    break;
  case PROP_MAX_WAIT:
    self->max_wait = g_value_get_uint64(value);
    break;
  case PROP_BUFFER_LENGTH:
    self->buffer_length = g_value_get_uint64(value);
    break;
  case PROP_WARNING_INTERVAL:
    self->warning_interval = g_value_get_uint64(value);
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static GstStructure *gst_frame_xform_make_stats(GstFrameXform *self) {
  Impl *impl = self->impl;
  GstStructure *s;
  GST_OBJECT_LOCK(self);
  s = gst_structure_new("framexform-stats", "frames", G_TYPE_UINT64, impl->frames, "registered",
                        G_TYPE_UINT64, impl->registered, "failed", G_TYPE_UINT64, impl->failed,
                        "without-meta", G_TYPE_UINT64, impl->without_meta, "last-status",
                        G_TYPE_STRING, gst_sf_registration_status_to_string(impl->last_status),
                        "last-reason", G_TYPE_STRING, impl->last_reason.c_str(), NULL);
  GST_OBJECT_UNLOCK(self);
  std::lock_guard<std::mutex> lk(impl->inputs_mu);
  GValue links = G_VALUE_INIT, sources = G_VALUE_INIT;
  g_value_init(&links, GST_TYPE_LIST);
  g_value_init(&sources, GST_TYPE_LIST);
  guint64 rejected = 0, malformed = 0, unmatched = 0;
  if (impl->inputs) {
    for (const auto &l : impl->inputs->tree().links()) {
      if (l.is_static)
        continue;
      GValue v = G_VALUE_INIT;
      g_value_init(&v, GST_TYPE_STRUCTURE);
      GstStructure *ls = gst_structure_new(
          "link", "parent", G_TYPE_STRING, l.parent.c_str(), "child", G_TYPE_STRING,
          l.child.c_str(), "accepted", G_TYPE_UINT64, l.stats.accepted, "rejected-invalid",
          G_TYPE_UINT64, l.stats.rejected_invalid, "rejected-old", G_TYPE_UINT64,
          l.stats.rejected_old, "buffered", G_TYPE_UINT64, (guint64)l.stats.buffered,
          "last-rejection", G_TYPE_STRING, l.stats.last_rejection.c_str(), NULL);
      rejected += l.stats.rejected_invalid + l.stats.rejected_old;
      g_value_take_boxed(&v, ls);
      gst_value_list_append_and_take_value(&links, &v);
    }
    for (const auto &src : impl->inputs->sources()) {
      const sf::SourceStats st = src->stats();
      GValue v = G_VALUE_INIT;
      g_value_init(&v, GST_TYPE_STRUCTURE);
      GstStructure *ss = gst_structure_new(
          "source", "uri", G_TYPE_STRING, src->uri().c_str(), "received", G_TYPE_UINT64,
          st.received, "malformed", G_TYPE_UINT64, st.malformed, "no-clock", G_TYPE_UINT64,
          st.no_clock, "connected", G_TYPE_BOOLEAN, st.connected, "connects", G_TYPE_UINT64,
          st.connects, "last-error", G_TYPE_STRING, st.last_error.c_str(), NULL);
      malformed += st.malformed;
      g_value_take_boxed(&v, ss);
      gst_value_list_append_and_take_value(&sources, &v);
    }
    unmatched = impl->inputs->unmatched();
  }
  gst_structure_set(s, "samples-rejected", G_TYPE_UINT64, rejected, "samples-malformed",
                    G_TYPE_UINT64, malformed, "samples-unmatched", G_TYPE_UINT64, unmatched, NULL);
  gst_structure_take_value(s, "links", &links);
  gst_structure_take_value(s, "sources", &sources);
  return s;
}

static void gst_frame_xform_get_property(GObject *object, guint prop_id, GValue *value,
                                         GParamSpec *pspec) {
  GstFrameXform *self = GST_FRAME_XFORM(object);
  if (prop_id == PROP_STATS) {
    g_value_take_boxed(value, gst_frame_xform_make_stats(self));
    return;
  }
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_CONFIG:
    g_value_set_string(value, self->config);
    break;
  case PROP_TARGET_FRAME:
    g_value_set_string(value, self->target_frame);
    break;
  case PROP_VIDEO_OFFSET:
    g_value_set_int64(value, self->video_offset);
    break;
  case PROP_MAX_AGE:
    g_value_set_uint64(value, self->max_age);
    break;
  case PROP_MAX_GAP:
    g_value_set_uint64(value, self->max_gap);
    break;
  case PROP_TOLERANCE:
    g_value_set_uint64(value, self->tolerance);
    break;
  case PROP_MAX_WAIT:
    g_value_set_uint64(value, self->max_wait);
    break;
  case PROP_BUFFER_LENGTH:
    g_value_set_uint64(value, self->buffer_length);
    break;
  case PROP_WARNING_INTERVAL:
    g_value_set_uint64(value, self->warning_interval);
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static gboolean gst_frame_xform_start(GstBaseTransform *trans) {
  GstFrameXform *self = GST_FRAME_XFORM(trans);
  GST_OBJECT_LOCK(self);
  std::string config = self->config ? self->config : "";
  const guint64 buffer_length = self->buffer_length;
  GST_OBJECT_UNLOCK(self);

  if (config.empty()) {
    GST_ELEMENT_ERROR(
        self, RESOURCE, NOT_FOUND, ("No transformation tree configuration given."),
        ("set the config property to a JSON file naming the frames, the static transforms and "
         "the pose sources (see docs/framexform.md)"));
    return FALSE;
  }
  try {
    sf::TreeConfig cfg;
    std::string err;
    std::vector<std::string> warnings;
    auto inputs = std::make_unique<sf::TreeInputs>();
    if (!sf::loadTreeConfig(config, &cfg, &err) ||
        !inputs->open(cfg, (gint64)buffer_length, &warnings, &err)) {
      for (const auto &w : warnings)
        GST_WARNING_OBJECT(self, "%s", w.c_str());
      GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS,
                        ("Invalid transformation tree configuration: %s", err.c_str()), (NULL));
      return FALSE;
    }
    for (const auto &w : warnings)
      GST_ELEMENT_WARNING(self, RESOURCE, SETTINGS, ("Locator geometry: %s", w.c_str()), (NULL));
    if (!inputs->start(sf::elementRunningTimeClock(GST_ELEMENT(self)), &err)) {
      GST_ELEMENT_ERROR(self, RESOURCE, OPEN_READ, ("Cannot start a pose source: %s", err.c_str()),
                        (NULL));
      return FALSE;
    }
    Impl *impl = self->impl;
    {
      std::lock_guard<std::mutex> lk(impl->inputs_mu);
      impl->inputs = std::move(inputs);
    }
    GST_OBJECT_LOCK(self);
    impl->path_ok = false;
    impl->path_target.clear();
    impl->path_source.clear();
    impl->frames = impl->registered = impl->failed = impl->without_meta = 0;
    for (auto &c : impl->per_status)
      c = 0;
    impl->last_status = GST_SF_REGISTRATION_NONE;
    impl->last_reason.clear();
    impl->last_warning_us = 0;
    GST_OBJECT_UNLOCK(self);
  } catch (const std::exception &e) {
    GST_ELEMENT_ERROR(self, LIBRARY, INIT, ("Cannot set up the transformation tree."),
                      ("%s", e.what()));
    return FALSE;
  }
  return TRUE;
}

static gboolean gst_frame_xform_stop(GstBaseTransform *trans) {
  GstFrameXform *self = GST_FRAME_XFORM(trans);
  std::unique_ptr<sf::TreeInputs> old;
  {
    std::lock_guard<std::mutex> lk(self->impl->inputs_mu);
    old = std::move(self->impl->inputs);
  }
  if (old)
    old->stop();
  return TRUE;
}

static void register_detections(GstSfDetectionMeta *meta, const sf::tf::Pose &pose, guint *n_done) {
  const Eigen::Matrix3d r = pose.q.toRotationMatrix();
  for (guint i = 0; i < meta->rings->len; ++i) {
    GstSfRing *ring = &g_array_index(meta->rings, GstSfRing, i);
    ring->registered = FALSE;
    if (!ring->has_pose)
      continue;
    const Eigen::Vector3d c =
        r * Eigen::Vector3d(ring->center[0], ring->center[1], ring->center[2]) + pose.t;
    const Eigen::Vector3d n =
        r * Eigen::Vector3d(ring->normal[0], ring->normal[1], ring->normal[2]);
    for (int k = 0; k < 3; ++k) {
      ring->center_target[k] = c[k];
      ring->normal_target[k] = n[k];
    }
    if (ring->has_covariance) {
      const double *v = ring->center_cov;
      Eigen::Matrix3d cov;
      cov << v[0], v[1], v[2], v[1], v[3], v[4], v[2], v[4], v[5];
      // The tracker's own uncertainty is not modelled: this is the detector's part only.
      const Eigen::Matrix3d ct = r * cov * r.transpose();
      const double out[6] = {ct(0, 0), ct(0, 1), ct(0, 2), ct(1, 1), ct(1, 2), ct(2, 2)};
      std::copy(out, out + 6, ring->center_cov_target);
    }
    ring->registered = TRUE;
    ++*n_done;
  }
  for (guint i = 0; i < meta->arms->len; ++i) {
    GstSfArm *arm = &g_array_index(meta->arms, GstSfArm, i);
    arm->registered = FALSE;
    if (!arm->has_3d || !arm->centerline_3d || arm->n_points == 0)
      continue;
    gdouble *out = gst_sf_arm_alloc_centerline_target(arm);
    for (guint k = 0; k < arm->n_points; ++k) {
      const double *p = &arm->centerline_3d[3 * k];
      const Eigen::Vector3d q = r * Eigen::Vector3d(p[0], p[1], p[2]) + pose.t;
      out[3 * k] = q[0];
      out[3 * k + 1] = q[1];
      out[3 * k + 2] = q[2];
    }
    arm->registered = TRUE;
    ++*n_done;
  }
}

static void unregister_detections(GstSfDetectionMeta *meta) {
  for (guint i = 0; i < meta->rings->len; ++i)
    g_array_index(meta->rings, GstSfRing, i).registered = FALSE;
  for (guint i = 0; i < meta->arms->len; ++i) {
    GstSfArm *arm = &g_array_index(meta->arms, GstSfArm, i);
    arm->registered = FALSE;
    g_free(arm->centerline_target);
    arm->centerline_target = NULL;
  }
}

static GstFlowReturn gst_frame_xform_transform_ip(GstBaseTransform *trans, GstBuffer *buf) {
  GstFrameXform *self = GST_FRAME_XFORM(trans);
  Impl *impl = self->impl;

  GST_OBJECT_LOCK(self);
  const std::string target = self->target_frame;
  const gint64 video_offset = self->video_offset;
  sf::tf::LookupParams params;
  params.max_age_ns = (gint64)MIN(self->max_age, (guint64)G_MAXINT64);
  params.max_gap_ns = (gint64)MIN(self->max_gap, (guint64)G_MAXINT64);
  params.tolerance_ns = (gint64)MIN(self->tolerance, (guint64)G_MAXINT64);
  const gint64 max_wait = (gint64)MIN(self->max_wait, (guint64)G_MAXINT64);
  const guint64 warning_interval = self->warning_interval;
  GST_OBJECT_UNLOCK(self);

  GstSfDetectionMeta *meta = gst_buffer_get_sf_detection_meta(buf);
  if (!meta) {
    GST_OBJECT_LOCK(self);
    impl->without_meta++;
    GST_OBJECT_UNLOCK(self);
    return GST_FLOW_OK;
  }

  GstSfRegistrationStatus status = GST_SF_REGISTRATION_ERROR;
  std::string reason;
  double transform[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  gint64 age = -1;
  GstClockTime stamp = GST_CLOCK_TIME_NONE;

  try {
    const GstClockTime rt = sf::bufferRunningTime(trans, buf);
    sf::TreeInputs *inputs = impl->inputs.get();
    if (!GST_CLOCK_TIME_IS_VALID(rt)) {
      reason = "the buffer has no timestamp, so there is no capture time to look the tracker up at";
    } else if (!inputs) {
      reason = "no transformation tree loaded";
    } else {
      const gint64 t = (gint64)rt + video_offset;
      stamp = t >= 0 ? (GstClockTime)t : 0;
      inputs->poll(t);
      const std::string source = meta->frame ? meta->frame : "camera";
      if (!impl->path_ok || impl->path_target != target || impl->path_source != source) {
        impl->path_target = target;
        impl->path_source = source;
        impl->path_failure = sf::tf::TreeLookup();
        impl->path_ok = inputs->tree().resolve(target, source, &impl->path, &impl->path_failure);
      }
      sf::tf::TreeLookup res = impl->path_ok
                                   ? inputs->tree().lookupWait(impl->path, t, params, max_wait)
                                   : impl->path_failure;
      age = res.age_ns;
      status = status_from_lookup(res.status);
      if (res.ok()) {
        res.pose.toRowMajor(transform);
        guint n_done = 0;
        register_detections(meta, res.pose, &n_done);
        if (n_done == 0 && (meta->rings->len > 0 || meta->arms->len > 0)) {
          status = GST_SF_REGISTRATION_NO_POSE;
          reason = "the detections carry no 3-D pose to register (no camera calibration?)";
        }
      } else {
        reason = res.message;
      }
    }
  } catch (const std::exception &e) {
    status = GST_SF_REGISTRATION_ERROR;
    reason = std::string("internal error: ") + e.what();
  }

  if (status != GST_SF_REGISTRATION_OK && status != GST_SF_REGISTRATION_NO_POSE)
    unregister_detections(meta);
  gst_sf_detection_meta_set_registration(meta, status, reason.empty() ? NULL : reason.c_str(),
                                         target.c_str(), transform, stamp, age);

  const bool failed = status != GST_SF_REGISTRATION_OK;
  bool warn = false;
  GST_OBJECT_LOCK(self);
  impl->frames++;
  impl->per_status[status]++;
  if (failed)
    impl->failed++;
  else
    impl->registered++;
  const gint64 now = g_get_monotonic_time();
  if (failed && status != GST_SF_REGISTRATION_NO_POSE && warning_interval > 0 &&
      (impl->last_status != status ||
       (guint64)(now - impl->last_warning_us) * 1000 >= warning_interval)) {
    warn = true;
    impl->last_warning_us = now;
  }
  impl->last_status = status;
  impl->last_reason = reason;
  GST_OBJECT_UNLOCK(self);

  if (warn)
    GST_ELEMENT_WARNING_WITH_DETAILS(self, STREAM, FAILED,
                                     ("Detections not registered (%s): %s",
                                      gst_sf_registration_status_to_string(status), reason.c_str()),
                                     (NULL),
                                     ("warning-type", G_TYPE_STRING, "registration", "status",
                                      G_TYPE_STRING, gst_sf_registration_status_to_string(status),
                                      NULL));
  else if (failed)
    GST_LOG_OBJECT(self, "not registered (%s): %s", gst_sf_registration_status_to_string(status),
                   reason.c_str());
  return GST_FLOW_OK;
}

static gboolean gst_frame_xform_push_sample(GstFrameXform *self, const sf::tf::PoseSample &s,
                                            guint64 stamp) {
  std::lock_guard<std::mutex> lk(self->impl->inputs_mu);
  if (!self->impl->inputs) {
    GST_WARNING_OBJECT(self, "pose pushed before the element started: dropped");
    return FALSE;
  }
  gint64 t;
  if (GST_CLOCK_TIME_IS_VALID(stamp)) {
    t = (gint64)stamp;
  } else if (s.has_time) {
    t = (gint64)(s.time_s * 1e9);
  } else {
    const GstClockTime now = sf::elementRunningTimeClock(GST_ELEMENT(self))();
    if (!GST_CLOCK_TIME_IS_VALID(now)) {
      GST_WARNING_OBJECT(self, "pose without time pushed while there is no clock: dropped");
      return FALSE;
    }
    t = (gint64)now;
  }
  std::string why;
  if (!self->impl->inputs->push(s, t, &why)) {
    GST_WARNING_OBJECT(self, "pushed pose rejected: %s", why.c_str());
    return FALSE;
  }
  return TRUE;
}

static gboolean gst_frame_xform_push_pose(GstFrameXform *self, const gchar *name,
                                          const gchar *parent, guint64 running_time, gdouble x,
                                          gdouble y, gdouble z, gdouble qw, gdouble qx, gdouble qy,
                                          gdouble qz) {
  if (!name || !*name)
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
  return gst_frame_xform_push_sample(self, s, running_time);
}

static gboolean gst_frame_xform_push_json(GstFrameXform *self, const gchar *json,
                                          guint64 running_time) {
  std::vector<sf::tf::PoseSample> v;
  std::string why;
  if (!json || !sf::parsePoseJson(json, -1, &v, &why)) {
    GST_WARNING_OBJECT(self, "pushed JSON rejected: %s", why.c_str());
    return FALSE;
  }
  gboolean ok = TRUE;
  for (const auto &s : v)
    ok &= gst_frame_xform_push_sample(self, s, running_time);
  return ok;
}

static void gst_frame_xform_finalize(GObject *object) {
  GstFrameXform *self = GST_FRAME_XFORM(object);
  g_free(self->config);
  g_free(self->target_frame);
  delete self->impl;
  G_OBJECT_CLASS(gst_frame_xform_parent_class)->finalize(object);
}

static void gst_frame_xform_class_init(GstFrameXformClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);

  gobject_class->set_property = gst_frame_xform_set_property;
  gobject_class->get_property = gst_frame_xform_get_property;
  gobject_class->finalize = gst_frame_xform_finalize;

  const GParamFlags rw = (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS);
  const GParamFlags ready = (GParamFlags)(rw | GST_PARAM_MUTABLE_READY);
  const GParamFlags playing = (GParamFlags)(rw | GST_PARAM_MUTABLE_PLAYING);

  g_object_class_install_property(
      gobject_class, PROP_CONFIG,
      g_param_spec_string(
          "config", "Configuration",
          "JSON file describing the transformation tree: frames, static transforms (hand-eye "
          "calibration, base registration), the pose source of each moving link, latencies and "
          "the tracker's measurement volume (docs/framexform.md)",
          DEFAULT_CONFIG, ready));
  g_object_class_install_property(
      gobject_class, PROP_TARGET_FRAME,
      g_param_spec_string(
          "target-frame", "Target frame",
          "Frame the detections are registered into (the meta's own frame, usually \"camera\", "
          "is the source)",
          DEFAULT_TARGET_FRAME, playing));
  g_object_class_install_property(
      gobject_class, PROP_VIDEO_OFFSET,
      g_param_spec_int64(
          "video-offset", "Video offset",
          "Capture time of a frame = its running time + this offset (ns); negative when the "
          "video reaches the pipeline later than the scene it shows",
          -10 * GST_SECOND, 10 * GST_SECOND, DEFAULT_VIDEO_OFFSET, playing));
  g_object_class_install_property(
      gobject_class, PROP_MAX_AGE,
      g_param_spec_uint64(
          "max-age", "Maximum age",
          "A moving link whose newest pose is more than this older than the capture time is "
          "stale (ns)",
          0, 60 * GST_SECOND, DEFAULT_MAX_AGE, playing));
  g_object_class_install_property(
      gobject_class, PROP_MAX_GAP,
      g_param_spec_uint64(
          "max-gap", "Maximum gap",
          "Poses further apart than this are not interpolated between (ns), as PLUS's "
          "MaxAllowedTimeDifference",
          0, 60 * GST_SECOND, DEFAULT_MAX_GAP, playing));
  g_object_class_install_property(
      gobject_class, PROP_TOLERANCE,
      g_param_spec_uint64(
          "tolerance", "Tolerance",
          "How far outside the buffered poses the nearest pose is still used (ns); no "
          "extrapolation beyond it",
          0, GST_SECOND, DEFAULT_TOLERANCE, playing));
  g_object_class_install_property(
      gobject_class, PROP_MAX_WAIT,
      g_param_spec_uint64(
          "max-wait", "Maximum wait",
          "When the pose for the capture time has not arrived yet, wait this long for it (ns) "
          "before registering the frame as 'future'",
          0, GST_SECOND, DEFAULT_MAX_WAIT, playing));
  g_object_class_install_property(
      gobject_class, PROP_BUFFER_LENGTH,
      g_param_spec_uint64("buffer-length", "Buffer length",
                          "How much pose history each moving link keeps (ns)", GST_SECOND / 10,
                          600 * GST_SECOND, DEFAULT_BUFFER_LENGTH, ready));
  g_object_class_install_property(
      gobject_class, PROP_WARNING_INTERVAL,
      g_param_spec_uint64(
          "warning-interval", "Warning interval",
          "Post a warning message about failed registrations at most this often (ns), and "
          "whenever the failure status changes; 0 disables the warnings",
          0, G_MAXUINT64, DEFAULT_WARNING_INTERVAL, playing));
  g_object_class_install_property(
      gobject_class, PROP_STATS,
      g_param_spec_boxed(
          "stats", "Statistics",
          "Counters: frames, registered, failed, last status and reason, and per moving link "
          "and pose source the samples accepted, rejected (NaN, non-unit, non-rigid, too old) "
          "and malformed",
          GST_TYPE_STRUCTURE, (GParamFlags)(G_PARAM_READABLE | G_PARAM_STATIC_STRINGS)));

  /**
   * GstFrameXform::push-pose:
   * @name: sample name (the moving link's child or device name)
   * @parent: frame the pose is expressed in (empty: the link's parent)
   * @running_time: time the pose describes, on the pipeline's running time (ns)
   *
   * Pushes one pose (mm, unit quaternion w x y z). Returns %TRUE when it was stored.
   */
  signals[SIGNAL_PUSH_POSE] = g_signal_new_class_handler(
      "push-pose", G_TYPE_FROM_CLASS(klass), (GSignalFlags)(G_SIGNAL_RUN_LAST | G_SIGNAL_ACTION),
      G_CALLBACK(gst_frame_xform_push_pose), NULL, NULL, NULL, G_TYPE_BOOLEAN, 10, G_TYPE_STRING,
      G_TYPE_STRING, G_TYPE_UINT64, G_TYPE_DOUBLE, G_TYPE_DOUBLE, G_TYPE_DOUBLE, G_TYPE_DOUBLE,
      G_TYPE_DOUBLE, G_TYPE_DOUBLE, G_TYPE_DOUBLE);
  /**
   * GstFrameXform::push-json:
   * @json: one sample object or an array of them (docs/pose-streams.md)
   * @running_time: stamp (ns), or GST_CLOCK_TIME_NONE to use the samples' "time"
   *
   * Returns %TRUE when every sample was stored.
   */
  signals[SIGNAL_PUSH_JSON] = g_signal_new_class_handler(
      "push-json", G_TYPE_FROM_CLASS(klass), (GSignalFlags)(G_SIGNAL_RUN_LAST | G_SIGNAL_ACTION),
      G_CALLBACK(gst_frame_xform_push_json), NULL, NULL, NULL, G_TYPE_BOOLEAN, 2, G_TYPE_STRING,
      G_TYPE_UINT64);

  gst_element_class_set_static_metadata(
      element_class, "Registration of detections into the arm base frame", "Filter/Analyzer/Video",
      "Transforms the ring and arm detections of each frame from the camera into the arm base "
      "frame through a time-buffered transformation tree fed by an optical tracker",
      "gst-stiffflop developers");
  gst_element_class_add_static_pad_template(element_class, &sink_template);
  gst_element_class_add_static_pad_template(element_class, &src_template);

  trans_class->start = GST_DEBUG_FUNCPTR(gst_frame_xform_start);
  trans_class->stop = GST_DEBUG_FUNCPTR(gst_frame_xform_stop);
  trans_class->transform_ip = GST_DEBUG_FUNCPTR(gst_frame_xform_transform_ip);
  trans_class->passthrough_on_same_caps = FALSE;
}

static void gst_frame_xform_init(GstFrameXform *self) {
  self->config = g_strdup(DEFAULT_CONFIG);
  self->target_frame = g_strdup(DEFAULT_TARGET_FRAME);
  self->video_offset = DEFAULT_VIDEO_OFFSET;
  self->max_age = DEFAULT_MAX_AGE;
  self->max_gap = DEFAULT_MAX_GAP;
  self->tolerance = DEFAULT_TOLERANCE;
  self->max_wait = DEFAULT_MAX_WAIT;
  self->buffer_length = DEFAULT_BUFFER_LENGTH;
  self->warning_interval = DEFAULT_WARNING_INTERVAL;
  self->impl = new Impl();
  gst_base_transform_set_in_place(GST_BASE_TRANSFORM(self), TRUE);
  gst_base_transform_set_passthrough(GST_BASE_TRANSFORM(self), FALSE);
}
