/* deviationsink element tests (gst-check): the scripted 5 mm deviation (alarm at frame k, k+1
 * with smoothing, back to ok), 10,000 unperturbed noisy frames (false alarms), level accuracy,
 * thresholds changed while playing, unknown status with reasons for missing data, the message
 * helpers, the JSON log, interval, and framexform -> deviationsink with a tracker that stops. */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

/* C++ headers first: gstcheck.h defines a `fail` macro that clashes with iostreams. */
#include <Eigen/Geometry>

#include <cmath>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <gst/app/gstappsrc.h>
#include <gst/check/gstcheck.h>
#include <gst/check/gstharness.h>
#include <gst/stiffflop/stiffflop.h>
#include <json-glib/json-glib.h>

namespace {

using Eigen::Vector3d;

std::string tmpDir() {
  static std::string dir;
  if (dir.empty()) {
    gchar *d = g_dir_make_tmp("sf-deviation-XXXXXX", NULL);
    dir = d;
    g_free(d);
  }
  return dir;
}

/* Commanded connector i at time t: three connectors of a slowly swaying arm (mm, sf_base). */
Vector3d commanded(int i, double t) {
  const double sway = 8 * std::sin(2 * M_PI * 0.3 * t) * i;
  return Vector3d(sway, 0.5 * sway, 45.0 * i);
}

struct Sink {
  GstHarness *h;
  GstBus *bus;
};

Sink makeSink(const char *props) {
  std::string desc = std::string("deviationsink sync=false ") + props;
  GError *err = NULL;
  GstElement *e = gst_parse_launch(desc.c_str(), &err);
  fail_unless(e != NULL, "%s", err ? err->message : "?");
  GstHarness *h = gst_harness_new_with_element(e, "sink", NULL);
  gst_object_unref(e);
  gst_harness_set_src_caps_str(h, "video/x-raw,format=GRAY8,width=64,height=48,framerate=50/1");
  GstBus *bus = gst_bus_new();
  gst_element_set_bus(h->element, bus);
  return {h, bus};
}

void destroy(Sink &s) {
  gst_element_set_bus(s.h->element, NULL);
  gst_object_unref(s.bus);
  gst_harness_teardown(s.h);
}

void pushModel(GstElement *sink, double t) {
  for (int i = 0; i < 3; ++i) {
    const Vector3d c = commanded(i, t);
    gboolean ok = FALSE;
    const std::string name = "connector" + std::to_string(i);
    g_signal_emit_by_name(sink, "push-pose", name.c_str(), "sf_base",
                          (guint64)llround(t * GST_SECOND), c.x(), c.y(), c.z(), 1.0, 0.0, 0.0, 0.0,
                          &ok);
    fail_unless(ok);
  }
}

/* A registered frame at time t; offsets[i] displaces detected ring i. */
GstBuffer *frame(double t, const Vector3d offsets[3],
                 GstSfRegistrationStatus status = GST_SF_REGISTRATION_OK, int n_rings = 3) {
  GstBuffer *buf = gst_buffer_new_allocate(NULL, 64 * 48, NULL);
  GST_BUFFER_PTS(buf) = (GstClockTime)llround(t * GST_SECOND);
  GST_BUFFER_DURATION(buf) = 20 * GST_MSECOND;
  GstSfDetectionMeta *m = gst_buffer_add_sf_detection_meta(buf, 64, 48);
  for (int i = 0; i < n_rings; ++i) {
    GstSfRing r;
    gst_sf_ring_init(&r);
    r.index = i;
    r.has_pose = TRUE;
    r.registered = status == GST_SF_REGISTRATION_OK;
    const Vector3d c = commanded(i, t) + offsets[i];
    for (int k = 0; k < 3; ++k)
      r.center_target[k] = c[k];
    r.normal_target[2] = 1;
    gst_sf_detection_meta_add_ring(m, &r);
  }
  const double T[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  gst_sf_detection_meta_set_registration(
      m, status, status == GST_SF_REGISTRATION_OK ? NULL : "the newest pose is 300 ms old",
      "sf_base", T, GST_BUFFER_PTS(buf), 0);
  return buf;
}

/* Pops everything queued; returns the last deviation (if any), counts warnings/infos. */
bool drain(GstBus *bus, GstSfDeviation *last, int *warnings, int *infos, int *n_dev = NULL) {
  bool got = false;
  GstMessage *msg;
  while ((msg = gst_bus_pop(bus))) {
    if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ELEMENT) {
      GstSfDeviation d;
      if (gst_sf_deviation_message_parse(msg, &d)) {
        gst_sf_deviation_clear(last);
        *last = d;
        got = true;
        if (n_dev)
          (*n_dev)++;
      }
    } else if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_WARNING) {
      (*warnings)++;
    } else if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_INFO) {
      (*infos)++;
    }
    gst_message_unref(msg);
  }
  return got;
}

const Vector3d kZero[3] = {Vector3d::Zero(), Vector3d::Zero(), Vector3d::Zero()};

/* Runs the scripted deviation: 5 mm on connector 2 during frames [k, k + 15). Returns the first
 * alarm frame and the first ok frame after it. */
void scripted(guint smoothing, int *alarm_frame, int *ok_frame, int *warnings, int *infos) {
  char props[128];
  g_snprintf(props, sizeof props, "acceptable=2 unacceptable=4 smoothing=%u", smoothing);
  Sink s = makeSink(props);
  const int k = 40;
  *alarm_frame = *ok_frame = -1;
  *warnings = *infos = 0;
  for (int f = 0; f < 100; ++f) {
    const double t = 0.02 * f;
    pushModel(s.h->element, t);
    pushModel(s.h->element, t + 0.01);
    Vector3d off[3] = {Vector3d::Zero(), Vector3d::Zero(), Vector3d::Zero()};
    if (f >= k && f < k + 15)
      off[2] = Vector3d(3, 0, 4); /* 5 mm */
    fail_unless_equals_int(gst_harness_push(s.h, frame(t, off)), GST_FLOW_OK);
    GstSfDeviation d;
    gst_sf_deviation_init(&d);
    fail_unless(drain(s.bus, &d, warnings, infos));
    if (d.status == GST_SF_DEVIATION_ALARM && *alarm_frame < 0)
      *alarm_frame = f;
    if (*alarm_frame >= 0 && *ok_frame < 0 && d.status == GST_SF_DEVIATION_OK)
      *ok_frame = f;
    if (f < k)
      fail_unless_equals_int(d.status, GST_SF_DEVIATION_OK);
    if (d.status == GST_SF_DEVIATION_ALARM && f >= k && f < k + 15) {
      fail_unless_equals_int(d.worst_connector, 2);
      fail_unless(std::abs(d.max_deviation_mm - 5.0) < 1e-6, "%f", d.max_deviation_mm);
    }
    gst_sf_deviation_clear(&d);
  }
  destroy(s);
}

} // namespace

GST_START_TEST(test_scripted_deviation) {
  int alarm, ok, w, i;
  scripted(1, &alarm, &ok, &w, &i);
  g_print("scripted 5 mm deviation at frame 40 (unacceptable 4 mm): smoothing 1 -> alarm at frame "
          "%d, ok again at %d; ",
          alarm, ok);
  fail_unless_equals_int(alarm, 40);
  fail_unless_equals_int(ok, 55);
  fail_unless_equals_int(w, 1); /* one warning message on entering alarm */
  fail_unless_equals_int(i, 1); /* one info message on leaving it */
  scripted(3, &alarm, &ok, &w, &i);
  g_print("smoothing 3 -> alarm at frame %d, ok again at %d\n", alarm, ok);
  fail_unless_equals_int(alarm, 41);
  fail_unless_equals_int(ok, 56);
  fail_unless_equals_int(w, 1);
}
GST_END_TEST;

GST_START_TEST(test_no_false_alarms) {
  Sink s = makeSink("acceptable=2 unacceptable=4 smoothing=3");
  std::mt19937 rng(2024);
  std::normal_distribution<double> noise(0.0, 0.5);
  std::uniform_real_distribution<double> u(0, 1);
  int alarms = 0, warning_frames = 0, unknown = 0, w = 0, inf = 0, outliers = 0;
  const int N = 10000;
  for (int f = 0; f < N; ++f) {
    const double t = 0.02 * f;
    pushModel(s.h->element, t);
    Vector3d off[3];
    for (int i = 0; i < 3; ++i)
      off[i] = Vector3d(noise(rng), noise(rng), noise(rng)); /* ring pose noise, 0.5 mm/axis */
    if (u(rng) < 0.01) {
      /* a highlight on a ring: one-frame outlier of 3 mm */
      off[rng() % 3] += Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5).normalized() * 3.0;
      outliers++;
    }
    gst_harness_push(s.h, frame(t, off));
    GstSfDeviation d;
    gst_sf_deviation_init(&d);
    drain(s.bus, &d, &w, &inf);
    alarms += d.status == GST_SF_DEVIATION_ALARM;
    warning_frames += d.status == GST_SF_DEVIATION_WARNING;
    unknown += d.status == GST_SF_DEVIATION_UNKNOWN;
    gst_sf_deviation_clear(&d);
  }
  g_print("unperturbed scene, %d frames, noise 0.5 mm/axis, %d highlight outliers of 3 mm, "
          "acceptable 2 / unacceptable 4 mm, smoothing 3: %d alarm frames (false alarm rate "
          "%.4f%%), %d warning frames (%.2f%%), %d unknown\n",
          N, outliers, alarms, 100.0 * alarms / N, warning_frames, 100.0 * warning_frames / N,
          unknown);
  fail_unless_equals_int(alarms, 0);
  fail_unless_equals_int(w, 0);
  fail_unless_equals_int(unknown, 0);
  destroy(s);
}
GST_END_TEST;

GST_START_TEST(test_level_accuracy_and_live_thresholds) {
  Sink s = makeSink("acceptable=2 unacceptable=8");
  /* model at 100 Hz, frames at 50 Hz offset by 3 ms: interpolated */
  for (int i = 0; i <= 100; ++i)
    pushModel(s.h->element, 0.01 * i);
  const Vector3d off[3] = {Vector3d::Zero(), Vector3d(1.1, -2.2, 2.2), Vector3d(0, 0.5, 0)};
  const double truth = off[1].norm(); /* 3.3 mm */
  double worst_err = 0;
  int w = 0, inf = 0;
  for (int f = 0; f < 20; ++f) {
    const double t = 0.003 + 0.02 * f;
    if (f == 10) /* changed while playing: effective on the next buffer */
      g_object_set(s.h->element, "unacceptable", 4.0, "acceptable", 3.0, NULL);
    gst_harness_push(s.h, frame(t, off));
    GstSfDeviation d;
    gst_sf_deviation_init(&d);
    fail_unless(drain(s.bus, &d, &w, &inf));
    fail_unless_equals_int(d.n_connectors, 3);
    worst_err = std::max(worst_err, std::abs(d.max_deviation_mm - truth));
    fail_unless(std::abs(d.connectors[1].deviation_mm - truth) < 0.5);
    fail_unless(std::abs(d.connectors[1].commanded[0] - commanded(1, t).x()) < 1e-3);
    const double expect = f < 10 ? (truth - 2) / 6 : (truth - 3) / 1;
    fail_unless(std::abs(d.level - expect) < 1e-6, "frame %d level %f expected %f", f, d.level,
                expect);
    fail_unless_equals_int(d.status, GST_SF_DEVIATION_WARNING);
    gst_sf_deviation_clear(&d);
  }
  g_print("exact inputs: reported deviation within %.2e mm of the true %.3f mm\n", worst_err,
          truth);
  fail_unless(worst_err < 0.5);
  gdouble level = 0;
  gchar *status = NULL;
  g_object_get(s.h->element, "level", &level, "status", &status, NULL);
  fail_unless_equals_string(status, "warning");
  g_free(status);
  destroy(s);
}
GST_END_TEST;

/* A ring the detector knows only to +-1.5 mm along the deviation: with a margin of 2
 * sigma a 5 mm reading is a warning (at least 2 mm), not an alarm; with the margin set to 0
 * while playing, the next buffer alarms. The message carries sigma-mm and the deviation as read. */
GST_START_TEST(test_uncertainty_margin) {
  {
    Sink d = makeSink("");
    gdouble k = -1;
    g_object_get(d.h->element, "uncertainty-margin", &k, NULL);
    fail_unless_equals_float(k, 1.0); /* the documented default */
    destroy(d);
  }
  Sink s = makeSink("acceptable=0.5 unacceptable=4 uncertainty-margin=2");
  for (int i = 0; i <= 100; ++i)
    pushModel(s.h->element, 0.01 * i);
  const Vector3d off[3] = {Vector3d::Zero(), Vector3d::Zero(), Vector3d(0, 0, 5)};
  int w = 0, inf = 0;
  for (int f = 0; f < 6; ++f) {
    const double t = 0.02 * f;
    if (f == 3)
      g_object_set(s.h->element, "uncertainty-margin", 0.0, NULL);
    GstBuffer *buf = frame(t, off);
    GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(buf);
    GstSfRing *r = gst_sf_detection_meta_get_ring(m, 2);
    r->has_covariance = TRUE;
    const double cov[6] = {0.01, 0, 0, 0.01, 0, 2.25};
    std::copy(cov, cov + 6, r->center_cov_target);
    gst_harness_push(s.h, buf);
    GstSfDeviation d;
    gst_sf_deviation_init(&d);
    fail_unless(drain(s.bus, &d, &w, &inf));
    fail_unless_equals_int(d.n_connectors, 3);
    fail_unless(std::abs(d.connectors[2].deviation_mm - 5.0) < 1e-6);
    fail_unless(std::abs(d.connectors[2].sigma_mm - 1.5) < 1e-6, "sigma %f",
                d.connectors[2].sigma_mm);
    fail_unless_equals_float(d.connectors[0].sigma_mm, -1.0);
    fail_unless(std::abs(d.max_deviation_mm - 5.0) < 1e-6);
    if (f < 3) {
      fail_unless_equals_int(d.status, GST_SF_DEVIATION_WARNING);
      fail_unless(std::abs(d.smoothed_deviation_mm - 2.0) < 1e-6, "smoothed %f",
                  d.smoothed_deviation_mm);
    } else {
      fail_unless_equals_int(d.status, GST_SF_DEVIATION_ALARM);
    }
    gst_sf_deviation_clear(&d);
  }
  fail_unless_equals_int(w, 1);
  /* every ring known only to +-10 mm: nothing to decide on: unknown with the reason, never ok */
  g_object_set(s.h->element, "uncertainty-margin", 2.0, NULL);
  GstBuffer *buf = frame(0.2, off);
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(buf);
  for (guint i = 0; i < gst_sf_detection_meta_get_n_rings(m); ++i) {
    GstSfRing *r = gst_sf_detection_meta_get_ring(m, i);
    r->has_covariance = TRUE;
    const double cov[6] = {100, 0, 0, 100, 0, 100};
    std::copy(cov, cov + 6, r->center_cov_target);
  }
  gst_harness_push(s.h, buf);
  GstSfDeviation d;
  gst_sf_deviation_init(&d);
  fail_unless(drain(s.bus, &d, &w, &inf));
  fail_unless_equals_int(d.status, GST_SF_DEVIATION_UNKNOWN);
  fail_unless_equals_float(d.level, -1.0);
  fail_unless(strstr(d.reason, "too uncertain") != NULL, "%s", d.reason);
  gst_sf_deviation_clear(&d);
  destroy(s);
}
GST_END_TEST;

GST_START_TEST(test_unknown_with_reasons) {
  int w = 0, inf = 0;
  GstSfDeviation d;
  gst_sf_deviation_init(&d);
  /* no control model configured */
  Sink s = makeSink("");
  gst_harness_push(s.h, frame(0.1, kZero));
  fail_unless(drain(s.bus, &d, &w, &inf));
  fail_unless_equals_int(d.status, GST_SF_DEVIATION_UNKNOWN);
  fail_unless(d.level == -1.0);
  fail_unless(strstr(d.reason, "no control-model source") != NULL, "%s", d.reason);
  pushModel(s.h->element, 0.1);
  pushModel(s.h->element, 0.12);
  /* a buffer without meta */
  GstBuffer *plain = gst_buffer_new_allocate(NULL, 64 * 48, NULL);
  GST_BUFFER_PTS(plain) = 110 * GST_MSECOND;
  gst_harness_push(s.h, plain);
  fail_unless(drain(s.bus, &d, &w, &inf));
  fail_unless_equals_int(d.status, GST_SF_DEVIATION_UNKNOWN);
  fail_unless(strstr(d.reason, "no detection metadata") != NULL, "%s", d.reason);
  /* tracker stale upstream */
  gst_harness_push(s.h, frame(0.11, kZero, GST_SF_REGISTRATION_STALE));
  fail_unless(drain(s.bus, &d, &w, &inf));
  fail_unless_equals_int(d.status, GST_SF_DEVIATION_UNKNOWN);
  fail_unless(g_str_has_prefix(d.reason, "tracker stale"), "%s", d.reason);
  /* connectors with unknown indices and NaN positions */
  GstBuffer *b = frame(0.11, kZero, GST_SF_REGISTRATION_OK, 0);
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(b);
  GstSfRing r;
  gst_sf_ring_init(&r);
  r.index = 9;
  r.has_pose = r.registered = TRUE;
  gst_sf_detection_meta_add_ring(m, &r);
  r.index = 1;
  r.center_target[0] = NAN;
  gst_sf_detection_meta_add_ring(m, &r);
  gst_harness_push(s.h, b);
  fail_unless(drain(s.bus, &d, &w, &inf));
  fail_unless_equals_int(d.status, GST_SF_DEVIATION_UNKNOWN);
  fail_unless(d.level == -1.0);
  fail_unless(strstr(d.reason, "index 9 unknown") != NULL, "%s", d.reason);
  /* stale control model (no sample for 1 s) */
  gst_harness_push(s.h, frame(1.2, kZero));
  fail_unless(drain(s.bus, &d, &w, &inf));
  fail_unless_equals_int(d.status, GST_SF_DEVIATION_UNKNOWN);
  fail_unless(strstr(d.reason, "stale") != NULL, "%s", d.reason);
  /* NaN commanded pose rejected */
  gboolean ok = TRUE;
  g_signal_emit_by_name(s.h->element, "push-pose", "connector0", "sf_base", (guint64)0, NAN, 0.0,
                        0.0, 1.0, 0.0, 0.0, 0.0, &ok);
  fail_if(ok);
  g_signal_emit_by_name(s.h->element, "push-pose", "connector0", "camera", (guint64)0, 0.0, 0.0,
                        0.0, 1.0, 0.0, 0.0, 0.0, &ok);
  fail_if(ok, "a connector in the wrong frame was accepted");
  GstStructure *stats = NULL;
  g_object_get(s.h->element, "stats", &stats, NULL);
  guint64 rejected = 0, unknown = 0;
  gst_structure_get_uint64(stats, "model-samples-rejected", &rejected);
  gst_structure_get_uint64(stats, "unknown", &unknown);
  fail_unless_equals_uint64(rejected, 2);
  fail_unless_equals_uint64(unknown, 5);
  gst_structure_free(stats);
  gst_sf_deviation_clear(&d);
  destroy(s);
}
GST_END_TEST;

GST_START_TEST(test_message_shape_log_interval) {
  const std::string log = tmpDir() + "/decisions.jsonl";
  std::string props = "acceptable=1 unacceptable=3 interval=100000000 location=" + log;
  Sink s = makeSink(props.c_str());
  int n_messages = 0;
  for (int f = 0; f < 25; ++f) {
    const double t = 0.02 * f;
    pushModel(s.h->element, t);
    const Vector3d off[3] = {Vector3d::Zero(), Vector3d(0, 0, f == 12 ? 2.5 : 0.5),
                             Vector3d::Zero()};
    gst_harness_push(s.h, frame(t, off));
    GstMessage *msg;
    while ((msg = gst_bus_pop_filtered(s.bus, GST_MESSAGE_ELEMENT))) {
      const GstStructure *st = gst_message_get_structure(msg);
      fail_unless(gst_structure_has_name(st, "stiffflop-deviation"));
      const char *names[] = {"timestamp", "stream-time", "running-time", "duration",
                             "level",     "status",      "reason",       "max-deviation-mm"};
      for (int k = 0; k < 8; ++k)
        fail_unless_equals_string(gst_structure_nth_field_name(st, k), names[k]);
      GstSfDeviation d;
      fail_unless(gst_sf_deviation_message_parse(msg, &d));
      fail_unless_equals_uint64(d.duration, 100 * GST_MSECOND);
      if (n_messages == 2) /* frames 10..14 hold the 2.5 mm frame: the interval's worst */
        fail_unless(std::abs(d.max_deviation_mm - 2.5) < 1e-6, "%f", d.max_deviation_mm);
      else
        fail_unless(std::abs(d.max_deviation_mm - 0.5) < 1e-6, "%d: %f", n_messages,
                    d.max_deviation_mm);
      /* round trip through the builder */
      GstStructure *again = gst_sf_deviation_to_structure(&d);
      fail_unless(gst_structure_is_equal(again, st));
      /* a message of an earlier version (no sigma-mm) parses, without sigmas; a wrong one not */
      fail_unless(gst_structure_has_field(again, "sigma-mm"));
      gst_structure_remove_field(again, "sigma-mm");
      GstSfDeviation old;
      fail_unless(gst_sf_deviation_from_structure(again, &old));
      fail_unless_equals_int(old.n_connectors, d.n_connectors);
      for (guint c = 0; c < old.n_connectors; ++c)
        fail_unless_equals_float(old.connectors[c].sigma_mm, -1.0);
      gst_sf_deviation_clear(&old);
      gst_structure_set(again, "sigma-mm", G_TYPE_DOUBLE, 1.0, NULL);
      fail_if(gst_sf_deviation_from_structure(again, &old));
      gst_structure_free(again);
      gst_sf_deviation_clear(&d);
      n_messages++;
      gst_message_unref(msg);
    }
  }
  fail_unless_equals_int(n_messages, 5);
  destroy(s);
  /* one JSON line per buffer */
  std::ifstream in(log);
  std::string line;
  int lines = 0;
  while (std::getline(in, line)) {
    JsonParser *p = json_parser_new();
    fail_unless(json_parser_load_from_data(p, line.c_str(), -1, NULL), "%s", line.c_str());
    JsonObject *o = json_node_get_object(json_parser_get_root(p));
    fail_unless(json_object_has_member(o, "level") && json_object_has_member(o, "connectors") &&
                json_object_has_member(o, "backbone"));
    g_object_unref(p);
    lines++;
  }
  fail_unless_equals_int(lines, 25);
  /* parse helper rejects other messages */
  GstSfDeviation d;
  GstMessage *eos = gst_message_new_eos(NULL);
  fail_if(gst_sf_deviation_message_parse(eos, &d));
  gst_message_unref(eos);
  GstElement *e = gst_element_factory_make("deviationsink", NULL);
  gboolean sync = FALSE;
  g_object_get(e, "sync", &sync, NULL);
  fail_unless(sync, "sync must default to TRUE");
  gst_object_unref(e);
}
GST_END_TEST;

/* framexform -> deviationsink through a real pipeline: tracker replay file that stops at 1 s,
 * control model from a file. */
/* Thresholds set from another thread while buffers flow, and pushes from a third (locking). */
GST_START_TEST(test_property_stress) {
  Sink s = makeSink("acceptable=2 unacceptable=4");
  GValue v = G_VALUE_INIT;
  g_value_init(&v, G_TYPE_DOUBLE);
  g_value_set_double(&v, 3.0);
  GstHarnessThread *t1 =
      gst_harness_stress_property_start_full(s.h, "unacceptable", &v, G_USEC_PER_SEC / 1000);
  g_value_set_double(&v, 1.0);
  GstHarnessThread *t2 =
      gst_harness_stress_property_start_full(s.h, "acceptable", &v, G_USEC_PER_SEC / 1000);
  g_value_unset(&v);
  int w = 0, inf = 0;
  for (int f = 0; f < 200; ++f) {
    const double t = 0.02 * f;
    pushModel(s.h->element, t);
    gst_harness_push(s.h, frame(t, kZero));
    GstSfDeviation d;
    gst_sf_deviation_init(&d);
    fail_unless(drain(s.bus, &d, &w, &inf));
    fail_unless_equals_int(d.status, GST_SF_DEVIATION_OK);
    gst_sf_deviation_clear(&d);
    GstStructure *st = NULL;
    g_object_get(s.h->element, "stats", &st, NULL);
    gst_structure_free(st);
  }
  gst_harness_stress_thread_stop(t1);
  gst_harness_stress_thread_stop(t2);
  destroy(s);
}
GST_END_TEST;

GST_START_TEST(test_tracker_stopped_pipeline) {
  const std::string dir = tmpDir();
  {
    std::ofstream tr(dir + "/tracker.jsonl");
    for (int i = 0; i <= 100; ++i)
      tr << "{\"name\": \"endoscope_locator\", \"parent\": \"tracker\", \"time\": " << i * 0.01
         << ", \"position\": [0, 0, 0], \"quaternion\": [1, 0, 0, 0]}\n";
    std::ofstream cfg(dir + "/tree.json");
    cfg << "{\"static\": [{\"parent\": \"tracker\", \"child\": \"sf_base\", \"position\": [0,0,0],"
           " \"quaternion\": [1,0,0,0]}, {\"parent\": \"endoscope_locator\", \"child\": \"camera\","
           " \"position\": [0,0,0], \"quaternion\": [1,0,0,0]}], \"moving\": [{\"parent\": "
           "\"tracker\", \"child\": \"endoscope_locator\", \"source\": \"file://tracker.jsonl\"}]}";
    std::ofstream ctl(dir + "/control.jsonl");
    for (int i = 0; i <= 300; ++i)
      for (int c = 0; c < 3; ++c) {
        const Vector3d p = commanded(c, i * 0.01);
        ctl << "{\"name\": \"connector" << c
            << "\", \"parent\": \"sf_base\", \"time\": " << i * 0.01 << ", \"position\": [" << p.x()
            << ", " << p.y() << ", " << p.z()
            << "], \"quaternion\": [1, 0, 0, 0], \"normal\": [0, 0, 1]}\n";
      }
  }
  const std::string desc =
      "appsrc name=src format=time caps=video/x-raw,format=GRAY8,width=64,"
      "height=48,framerate=50/1 ! framexform config=" +
      dir +
      "/tree.json max-wait=0 ! deviationsink name=dev sync=false acceptable=2 unacceptable=4 "
      "control=file://" +
      dir + "/control.jsonl";
  GError *err = NULL;
  GstElement *pipe = gst_parse_launch(desc.c_str(), &err);
  fail_unless(pipe != NULL, "%s", err ? err->message : "?");
  GstElement *src = gst_bin_get_by_name(GST_BIN(pipe), "src");
  GstBus *bus = gst_element_get_bus(pipe);
  fail_unless(gst_element_set_state(pipe, GST_STATE_PLAYING) != GST_STATE_CHANGE_FAILURE);
  for (int f = 0; f < 100; ++f) {
    const double t = 0.02 * f;
    GstBuffer *b = gst_buffer_new_allocate(NULL, 64 * 48, NULL);
    GST_BUFFER_PTS(b) = (GstClockTime)llround(t * GST_SECOND);
    GST_BUFFER_DURATION(b) = 20 * GST_MSECOND;
    GstSfDetectionMeta *m = gst_buffer_add_sf_detection_meta(b, 64, 48);
    for (int i = 0; i < 3; ++i) {
      GstSfRing r;
      gst_sf_ring_init(&r);
      r.index = i;
      r.has_pose = TRUE;
      const Vector3d c = commanded(i, t); /* camera == sf_base here */
      for (int k = 0; k < 3; ++k)
        r.center[k] = c[k];
      r.normal[2] = 1;
      gst_sf_detection_meta_add_ring(m, &r);
    }
    fail_unless_equals_int(gst_app_src_push_buffer(GST_APP_SRC(src), b), GST_FLOW_OK);
  }
  gst_app_src_end_of_stream(GST_APP_SRC(src));
  int f = 0, ok = 0, stale = 0, future = 0;
  double worst = 0;
  while (true) {
    GstMessage *msg = gst_bus_timed_pop_filtered(
        bus, 10 * GST_SECOND,
        (GstMessageType)(GST_MESSAGE_ELEMENT | GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
    fail_unless(msg != NULL, "pipeline hung");
    if (GST_MESSAGE_TYPE(msg) != GST_MESSAGE_ELEMENT) {
      fail_unless(GST_MESSAGE_TYPE(msg) == GST_MESSAGE_EOS);
      gst_message_unref(msg);
      break;
    }
    GstSfDeviation d;
    if (gst_sf_deviation_message_parse(msg, &d)) {
      const double t = 0.02 * f;
      if (t <= 1.0 + 0.005) {
        fail_unless_equals_int(d.status, GST_SF_DEVIATION_OK);
        worst = std::max(worst, d.max_deviation_mm);
        ok++;
      } else if (t > 1.0 + 0.2 + 1e-6) {
        fail_unless_equals_int(d.status, GST_SF_DEVIATION_UNKNOWN);
        fail_unless(g_str_has_prefix(d.reason, "tracker stale"), "%s", d.reason);
        fail_unless(d.level == -1.0);
        stale++;
      } else {
        fail_unless_equals_int(d.status, GST_SF_DEVIATION_UNKNOWN);
        future++;
      }
      gst_sf_deviation_clear(&d);
      f++;
    }
    gst_message_unref(msg);
  }
  g_print("framexform -> deviationsink, tracker stopped at 1.0 s: %d ok (max deviation %.2e mm), "
          "%d unknown while within the age limit, %d unknown \"tracker stale\"\n",
          ok, worst, future, stale);
  fail_unless_equals_int(f, 100);
  fail_unless(stale >= 39);
  gst_element_set_state(pipe, GST_STATE_NULL);
  gst_object_unref(bus);
  gst_object_unref(src);
  gst_object_unref(pipe);
}
GST_END_TEST;

static Suite *deviationsink_suite(void) {
  Suite *s = suite_create("deviationsink");
  TCase *tc = tcase_create("general");
  tcase_set_timeout(tc, 90);
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_scripted_deviation);
  tcase_add_test(tc, test_no_false_alarms);
  tcase_add_test(tc, test_level_accuracy_and_live_thresholds);
  tcase_add_test(tc, test_uncertainty_margin);
  tcase_add_test(tc, test_unknown_with_reasons);
  tcase_add_test(tc, test_message_shape_log_interval);
  tcase_add_test(tc, test_property_stress);
  tcase_add_test(tc, test_tracker_stopped_pipeline);
  return s;
}

GST_CHECK_MAIN(deviationsink);
