/* framexform element tests (gst-check): registration accuracy against exact ground truth with
 * interpolated tracker poses, the 40 ms delayed stream with and without the configured latency,
 * stale / future / no-data status, bad configuration, NaN samples, the push API, UDP input and
 * a gst_parse_launch pipeline with sfmetatest. */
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

#include <gio/gio.h>
#include <gst/check/gstcheck.h>
#include <gst/check/gstharness.h>
#include <gst/stiffflop/stiffflop.h>

namespace {

using Eigen::Quaterniond;
using Eigen::Vector3d;

struct P {
  Quaterniond q = Quaterniond::Identity();
  Vector3d t = Vector3d::Zero();
  P operator*(const P &o) const { return {q * o.q, q * o.t + t}; }
  Vector3d operator*(const Vector3d &p) const { return q * p + t; }
  P inv() const { return {q.conjugate(), -(q.conjugate() * t)}; }
};

P rot(Vector3d axis, double deg, Vector3d t) {
  return {Quaterniond(Eigen::AngleAxisd(deg * M_PI / 180, axis.normalized())), t};
}

/* The scene: a moving endoscope (about 60 mm/s and 15 deg/s at peak), a base locator that
 * drifts slightly, the hand-eye and base registrations, three rings fixed in sf_base. */
const P kHandEye = rot({0.2, 1, 0}, 12, {3, -4, 160});   /* endoscope_locator <- camera */
const P kBaseReg = rot({1, 0, 0.3}, -20, {40, 15, -60}); /* base_locator <- sf_base */
P endoAt(double t) {
  return rot({0.1, 0.2, 1}, 180 + 15 * std::sin(2 * M_PI * 0.5 * t),
             {20 * std::sin(2 * M_PI * 0.5 * t), 10 * std::cos(2 * M_PI * 0.5 * t), 1100}) *
         rot({1, 0, 0}, 150, Vector3d::Zero());
}
P baseAt(double t) {
  return rot({1, 0, 0}, 170, {60 + 0.5 * t, -20, 1250});
}
const Vector3d kRings[3] = {{0, 0, 0}, {6, -3, 45}, {14, -5, 88}};
const Vector3d kNormals[3] = {{0, 0, 1}, {0.1, 0, 0.995}, {0.2, -0.1, 0.975}};

P cameraInBase(double t) {
  return (baseAt(t) * kBaseReg).inv() * endoAt(t) * kHandEye;
}

std::string tmpDir() {
  static std::string dir;
  if (dir.empty()) {
    gchar *d = g_dir_make_tmp("sf-framexform-XXXXXX", NULL);
    dir = d;
    g_free(d);
  }
  return dir;
}

std::string num(double v) {
  char b[64];
  g_ascii_formatd(b, sizeof b, "%.9g", v);
  return b;
}

std::string poseJson(const char *name, double time, const P &p) {
  return std::string("{\"name\": \"") + name +
         "\", \"parent\": \"tracker\", \"time\": " + num(time) + ", \"position\": [" +
         num(p.t.x()) + ", " + num(p.t.y()) + ", " + num(p.t.z()) + "], \"quaternion\": [" +
         num(p.q.w()) + ", " + num(p.q.x()) + ", " + num(p.q.y()) + ", " + num(p.q.z()) + "]}";
}

/* Tracker file: both locators at 100 Hz (not aligned with the 50 Hz video), stamped delay
 * seconds late, covering [0, until]. */
std::string writeTrackerFile(const char *name, double delay, double until) {
  const std::string path = tmpDir() + "/" + name;
  std::ofstream f(path);
  for (int i = 0; i * 0.01 + 0.003 <= until; ++i) {
    const double t = i * 0.01 + 0.003;
    f << poseJson("endoscope_locator", t + delay, endoAt(t)) << "\n";
    f << poseJson("base_locator", t + delay, baseAt(t)) << "\n";
  }
  return path;
}

std::string staticJson(const char *parent, const char *child, const P &p) {
  return std::string("{\"parent\": \"") + parent + "\", \"child\": \"" + child +
         "\", \"position\": [" + num(p.t.x()) + ", " + num(p.t.y()) + ", " + num(p.t.z()) +
         "], \"quaternion\": [" + num(p.q.w()) + ", " + num(p.q.x()) + ", " + num(p.q.y()) + ", " +
         num(p.q.z()) + "]}";
}

std::string writeConfig(const char *name, const std::string &endo_source,
                        const std::string &base_source, double latency_ms,
                        const std::string &extra = "") {
  const std::string path = tmpDir() + "/" + name;
  std::ofstream f(path);
  f << "{\"frames\": [\"tracker\", \"endoscope_locator\", \"camera\", \"base_locator\", "
       "\"sf_base\"],\n"
    << " \"static\": [" << staticJson("endoscope_locator", "camera", kHandEye) << ",\n"
    << staticJson("base_locator", "sf_base", kBaseReg) << "],\n"
    << " \"moving\": [{\"parent\": \"tracker\", \"child\": \"endoscope_locator\""
    << (endo_source.empty() ? "" : ", \"source\": \"" + endo_source + "\"")
    << ", \"latency_ms\": " << latency_ms << "},\n"
    << "  {\"parent\": \"tracker\", \"child\": \"base_locator\""
    << (base_source.empty() ? "" : ", \"source\": \"" + base_source + "\"")
    << ", \"latency_ms\": " << latency_ms << "}]" << extra << "}\n";
  return path;
}

const int W = 64, H = 48;

GstHarness *makeHarness(const std::string &config, guint64 max_wait = 0) {
  /* properties first: the harness starts the element right away */
  GstElement *e = gst_element_factory_make("framexform", NULL);
  g_object_set(e, "config", config.c_str(), "max-wait", max_wait, NULL);
  GstHarness *h = gst_harness_new_with_element(e, "sink", "src");
  gst_object_unref(e);
  gst_harness_set_src_caps_str(h, "video/x-raw,format=GRAY8,width=64,height=48,framerate=50/1");
  return h;
}

/* A frame at time t whose meta holds the rings and an arm centre line as the camera sees them. */
GstBuffer *frameAt(double t, bool with_meta = true) {
  GstBuffer *buf = gst_buffer_new_allocate(NULL, W * H, NULL);
  gst_buffer_memset(buf, 0, 0, W * H);
  GST_BUFFER_PTS(buf) = (GstClockTime)llround(t * GST_SECOND);
  GST_BUFFER_DURATION(buf) = 20 * GST_MSECOND;
  if (!with_meta)
    return buf;
  GstSfDetectionMeta *m = gst_buffer_add_sf_detection_meta(buf, W, H);
  const P base_to_cam = cameraInBase(t).inv();
  for (int i = 0; i < 3; ++i) {
    GstSfRing r;
    gst_sf_ring_init(&r);
    r.index = i;
    r.has_pose = TRUE;
    const Vector3d c = base_to_cam * kRings[i];
    const Vector3d n = base_to_cam.q * kNormals[i].normalized();
    for (int k = 0; k < 3; ++k) {
      r.center[k] = c[k];
      r.normal[k] = n[k];
    }
    if (i == 1) { /* an uncertainty mostly along the camera's viewing axis: 1, 4, 9 mm^2 */
      r.has_covariance = TRUE;
      const double cov[6] = {1, 0, 0, 4, 0, 9};
      std::copy(cov, cov + 6, r.center_cov);
    }
    gst_sf_detection_meta_add_ring(m, &r);
  }
  GstSfRing nopose;
  gst_sf_ring_init(&nopose);
  gst_sf_detection_meta_add_ring(m, &nopose);
  double c3[9];
  for (int i = 0; i < 3; ++i) {
    const Vector3d c = base_to_cam * kRings[i];
    for (int k = 0; k < 3; ++k)
      c3[3 * i + k] = c[k];
  }
  double cl[6] = {1, 1, 2, 2, 3, 3}, d[3] = {5, 5, 5};
  GstSfArm arm = {};
  arm.n_points = 3;
  arm.centerline = cl;
  arm.diameter_px = d;
  arm.has_3d = TRUE;
  arm.centerline_3d = c3;
  arm.plausibility = -1;
  gst_sf_detection_meta_add_arm(m, &arm);
  return buf;
}

struct FrameResult {
  GstSfRegistrationStatus status;
  std::string reason;
  double max_err_mm = 0, max_normal_deg = 0, max_arm_err_mm = 0;
  bool any_registered = false, all_posed_registered = true;
  gint64 age = -1;
};

FrameResult check(GstBuffer *out, double t) {
  FrameResult r;
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(out);
  fail_unless(m != NULL);
  r.status = m->registration.status;
  r.reason = m->registration.reason ? m->registration.reason : "";
  r.age = m->registration.age;
  for (guint i = 0; i < gst_sf_detection_meta_get_n_rings(m); ++i) {
    GstSfRing *ring = gst_sf_detection_meta_get_ring(m, i);
    if (!ring->has_pose) {
      fail_if(ring->registered, "a ring without pose was registered");
      continue;
    }
    if (!ring->registered) {
      r.all_posed_registered = false;
      continue;
    }
    r.any_registered = true;
    if (ring->index == 1) {
      /* The covariance is rotated with the centre: its variance along the camera's axes (as
       * the registration used them: the rotation of the transform in the meta, whatever the
       * tracker's timing error), seen in the target frame, is what the detector put in. */
      fail_unless(ring->has_covariance);
      const double *v = ring->center_cov_target;
      Eigen::Matrix3d ct;
      ct << v[0], v[1], v[2], v[1], v[3], v[4], v[2], v[4], v[5];
      const double *T = m->registration.transform;
      Eigen::Matrix3d cam_axes;
      cam_axes << T[0], T[1], T[2], T[4], T[5], T[6], T[8], T[9], T[10];
      const double want[3] = {1, 4, 9};
      for (int k = 0; k < 3; ++k) {
        const double var = cam_axes.col(k).dot(ct * cam_axes.col(k));
        fail_unless(std::fabs(var - want[k]) < 1e-6, "axis %d variance %f, want %f", k, var,
                    want[k]);
      }
    }
    const Vector3d c(ring->center_target[0], ring->center_target[1], ring->center_target[2]);
    const Vector3d n(ring->normal_target[0], ring->normal_target[1], ring->normal_target[2]);
    r.max_err_mm = std::max(r.max_err_mm, (c - kRings[ring->index]).norm());
    r.max_normal_deg =
        std::max(r.max_normal_deg,
                 std::acos(std::min(1.0, n.normalized().dot(kNormals[ring->index].normalized()))) *
                     180 / M_PI);
  }
  GstSfArm *arm = gst_sf_detection_meta_get_arm(m, 0);
  if (arm->registered) {
    fail_unless(arm->centerline_target != NULL);
    for (int i = 0; i < 3; ++i) {
      const Vector3d c(arm->centerline_target[3 * i], arm->centerline_target[3 * i + 1],
                       arm->centerline_target[3 * i + 2]);
      r.max_arm_err_mm = std::max(r.max_arm_err_mm, (c - kRings[i]).norm());
    }
  } else {
    fail_unless(arm->centerline_target == NULL, "unregistered arm kept a centre line");
  }
  if (r.status == GST_SF_REGISTRATION_OK) {
    /* the recorded transform is the true camera -> sf_base one */
    const P truth = cameraInBase(t);
    const double *T = m->registration.transform;
    const Vector3d p(1, 2, 50);
    const Vector3d mp(T[0] * p[0] + T[1] * p[1] + T[2] * p[2] + T[3],
                      T[4] * p[0] + T[5] * p[1] + T[6] * p[2] + T[7],
                      T[8] * p[0] + T[9] * p[1] + T[10] * p[2] + T[11]);
    r.max_err_mm = std::max(r.max_err_mm, (mp - truth * p).norm());
    fail_unless_equals_string(m->registration.target_frame, "sf_base");
    fail_unless_equals_uint64(m->registration.stamp, (guint64)llround(t * GST_SECOND));
  }
  return r;
}

/* Runs frames at 50 Hz over [t0, t1], returns the worst error of the registered ones. */
double runAccuracy(const std::string &config, double t0, double t1, guint *n_ok, bool strict = true,
                   double *worst_normal_deg = NULL) {
  GstHarness *h = makeHarness(config);
  double worst = 0, worst_n = 0;
  *n_ok = 0;
  for (double t = t0; t <= t1 + 1e-9; t += 0.02) {
    GstBuffer *out = gst_harness_push_and_pull(h, frameAt(t));
    fail_unless(out != NULL);
    const FrameResult r = check(out, t);
    if (r.status == GST_SF_REGISTRATION_OK) {
      fail_unless(r.all_posed_registered);
      worst = std::max({worst, r.max_err_mm, r.max_arm_err_mm});
      worst_n = std::max(worst_n, r.max_normal_deg);
      if (strict)
        fail_unless(r.max_normal_deg < 0.05, "normal error %f deg", r.max_normal_deg);
      fail_unless(r.age >= 0 && r.age <= 10 * (gint64)GST_MSECOND, "age %" G_GINT64_FORMAT, r.age);
      (*n_ok)++;
    } else {
      fail_if(r.any_registered, "rings registered with status %d", r.status);
    }
    gst_buffer_unref(out);
  }
  gst_harness_teardown(h);
  if (worst_normal_deg)
    *worst_normal_deg = worst_n;
  return worst;
}

} // namespace

GST_START_TEST(test_exact_tracker_data) {
  const std::string file = writeTrackerFile("exact.jsonl", 0.0, 3.0);
  const std::string cfg = writeConfig("exact.json", "file://" + file, "file://" + file, 0);
  guint n_ok = 0;
  const double worst = runAccuracy(cfg, 0.02, 2.9, &n_ok);
  g_print("exact tracker data: %u frames registered, max ring/arm error %.6f mm\n", n_ok, worst);
  fail_unless_equals_int(n_ok, 145);
  fail_unless(worst < 0.5, "max error %f mm", worst); /* the goal */
  fail_unless(worst < 0.05, "interpolation error %f mm larger than expected", worst);
}
GST_END_TEST;

GST_START_TEST(test_delayed_stream) {
  const std::string file = writeTrackerFile("delayed.jsonl", 0.040, 3.0);
  const std::string with = writeConfig("delayed40.json", "file://" + file, "file://" + file, 40);
  const std::string without = writeConfig("delayed0.json", "file://" + file, "file://" + file, 0);
  guint n_with = 0, n_without = 0;
  const double e_with = runAccuracy(with, 0.1, 2.9, &n_with);
  double n_err = 0;
  const double e_without = runAccuracy(without, 0.1, 2.9, &n_without, false, &n_err);
  g_print("40 ms delayed tracker stream: latency_ms=40 -> max error %.6f mm (%u frames); "
          "latency_ms=0 -> max error %.3f mm, max normal error %.3f deg (%u frames)\n",
          e_with, n_with, e_without, n_err, n_without);
  fail_unless_equals_int(n_with, 141);
  fail_unless(e_with < 0.5, "max error %f mm with the latency configured", e_with);
  fail_unless(e_without > 0.5, "the scenario does not exercise the delay (%f mm)", e_without);
}
GST_END_TEST;

GST_START_TEST(test_stale_and_future) {
  const std::string file = writeTrackerFile("stops.jsonl", 0.0, 1.0); /* last sample at 0.993 s */
  const std::string cfg = writeConfig("stops.json", "file://" + file, "file://" + file, 0);
  GstHarness *h = makeHarness(cfg);
  g_object_set(h->element, "max-age", (guint64)(200 * GST_MSECOND), NULL);
  GstBus *bus = gst_bus_new();
  gst_element_set_bus(h->element, bus);
  const double last = 0.993;
  guint n_stale = 0, n_future = 0, n_ok = 0;
  for (double t = 0.02; t <= 2.0 + 1e-9; t += 0.02) {
    GstBuffer *out = gst_harness_push_and_pull(h, frameAt(t));
    const FrameResult r = check(out, t);
    if (t <= last + 0.005) {
      fail_unless_equals_int(r.status, GST_SF_REGISTRATION_OK);
      n_ok++;
    } else if (t - last > 0.2 + 1e-6) {
      /* beyond the age limit: stale, every frame, nothing registered */
      fail_unless_equals_int(r.status, GST_SF_REGISTRATION_STALE);
      fail_if(r.any_registered);
      fail_unless(r.reason.find("older than the frame") != std::string::npos, "%s",
                  r.reason.c_str());
      n_stale++;
    } else {
      fail_unless_equals_int(r.status, GST_SF_REGISTRATION_FUTURE);
      fail_if(r.any_registered);
      n_future++;
    }
    gst_buffer_unref(out);
  }
  g_print("tracker stopped at %.3f s: %u ok, %u future, %u stale frames\n", last, n_ok, n_future,
          n_stale);
  fail_unless(n_stale > 30);
  /* rate-limited warnings: one when the status became "future", one when it became "stale"
   * (the run takes far less than warning-interval = 1 s), each with the status in its details */
  int warnings = 0;
  std::vector<std::string> statuses;
  while (GstMessage *msg = gst_bus_pop_filtered(bus, GST_MESSAGE_WARNING)) {
    const GstStructure *details = NULL;
    gst_message_parse_warning_details(msg, &details);
    fail_unless(details != NULL);
    fail_unless_equals_string(gst_structure_get_string(details, "warning-type"), "registration");
    statuses.push_back(gst_structure_get_string(details, "status"));
    warnings++;
    gst_message_unref(msg);
  }
  fail_unless_equals_int(warnings, 2);
  fail_unless_equals_string(statuses[0].c_str(), "future");
  fail_unless_equals_string(statuses[1].c_str(), "stale");
  gst_element_set_bus(h->element, NULL);
  gst_object_unref(bus);
  GstStructure *stats = NULL;
  g_object_get(h->element, "stats", &stats, NULL);
  fail_unless(stats != NULL);
  fail_unless_equals_string(gst_structure_get_string(stats, "last-status"), "stale");
  gst_structure_free(stats);
  gst_harness_teardown(h);
}
GST_END_TEST;

GST_START_TEST(test_nan_and_invalid_samples) {
  /* CSV with NaN and non-unit quaternion rows among good ones: rejected and counted, the good
   * rows still register correctly */
  const std::string path = tmpDir() + "/nan.csv";
  {
    std::ofstream f(path);
    f << "time,name,parent,x,y,z,qw,qx,qy,qz\n";
    for (int i = 0; i <= 150; ++i) {
      const double t = i * 0.01;
      const P e = endoAt(t), b = baseAt(t);
      f << num(t) << ",endoscope_locator,tracker," << num(e.t.x()) << "," << num(e.t.y()) << ","
        << num(e.t.z()) << "," << num(e.q.w()) << "," << num(e.q.x()) << "," << num(e.q.y()) << ","
        << num(e.q.z()) << "\n";
      f << num(t) << ",base_locator,tracker," << num(b.t.x()) << "," << num(b.t.y()) << ","
        << num(b.t.z()) << "," << num(b.q.w()) << "," << num(b.q.x()) << "," << num(b.q.y()) << ","
        << num(b.q.z()) << "\n";
      if (i % 10 == 5) {
        f << num(t + 0.005) << ",endoscope_locator,tracker,nan,0,0,1,0,0,0\n";
        f << num(t + 0.005) << ",base_locator,tracker,0,0,1000,2,0,0,0\n";
      }
    }
  }
  const std::string cfg = writeConfig("nan.json", "file://" + path, "file://" + path, 0);
  GstHarness *h = makeHarness(cfg);
  double worst = 0;
  for (double t = 0.02; t < 1.4; t += 0.02) {
    GstBuffer *out = gst_harness_push_and_pull(h, frameAt(t));
    const FrameResult r = check(out, t);
    fail_unless_equals_int(r.status, GST_SF_REGISTRATION_OK);
    worst = std::max(worst, r.max_err_mm);
    gst_buffer_unref(out);
  }
  fail_unless(worst < 0.5, "%f mm", worst);
  GstStructure *stats = NULL;
  g_object_get(h->element, "stats", &stats, NULL);
  guint64 rejected = 0;
  fail_unless(gst_structure_get_uint64(stats, "samples-rejected", &rejected));
  fail_unless(rejected >= 28, "only %" G_GUINT64_FORMAT " rejected", rejected);
  gst_structure_free(stats);
  gst_harness_teardown(h);
}
GST_END_TEST;

GST_START_TEST(test_unknown_target_and_no_meta) {
  const std::string file = writeTrackerFile("unk.jsonl", 0.0, 1.0);
  const std::string cfg = writeConfig("unk.json", "file://" + file, "file://" + file, 0);
  GstHarness *h = makeHarness(cfg);
  g_object_set(h->element, "target-frame", "sf_bsae", NULL);
  GstBuffer *out = gst_harness_push_and_pull(h, frameAt(0.5));
  FrameResult r = check(out, 0.5);
  fail_unless_equals_int(r.status, GST_SF_REGISTRATION_ERROR);
  fail_unless(r.reason.find("sf_bsae") != std::string::npos, "%s", r.reason.c_str());
  fail_if(r.any_registered);
  gst_buffer_unref(out);
  /* changed while playing: effective on the next buffer */
  g_object_set(h->element, "target-frame", "sf_base", NULL);
  out = gst_harness_push_and_pull(h, frameAt(0.52));
  r = check(out, 0.52);
  fail_unless_equals_int(r.status, GST_SF_REGISTRATION_OK);
  gst_buffer_unref(out);
  /* a buffer without meta passes untouched and gets none */
  out = gst_harness_push_and_pull(h, frameAt(0.54, false));
  fail_unless(gst_buffer_get_sf_detection_meta(out) == NULL);
  gst_buffer_unref(out);
  /* a buffer without timestamp: error status, nothing registered */
  GstBuffer *in = frameAt(0.56);
  GST_BUFFER_PTS(in) = GST_CLOCK_TIME_NONE;
  out = gst_harness_push_and_pull(h, in);
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(out);
  fail_unless_equals_int(m->registration.status, GST_SF_REGISTRATION_ERROR);
  fail_if(gst_sf_detection_meta_get_ring(m, 0)->registered);
  gst_buffer_unref(out);
  gst_harness_teardown(h);
}
GST_END_TEST;

static std::string runPipelineExpectError(const std::string &desc) {
  GError *err = NULL;
  GstElement *pipe = gst_parse_launch(desc.c_str(), &err);
  fail_unless(pipe != NULL, "%s", err ? err->message : "?");
  gst_element_set_state(pipe, GST_STATE_PLAYING);
  GstBus *bus = gst_element_get_bus(pipe);
  GstMessage *msg = gst_bus_timed_pop_filtered(
      bus, 10 * GST_SECOND, (GstMessageType)(GST_MESSAGE_ERROR | GST_MESSAGE_EOS));
  std::string text;
  fail_unless(msg != NULL, "pipeline hung");
  if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ERROR) {
    GError *e = NULL;
    gst_message_parse_error(msg, &e, NULL);
    text = e->message;
    g_error_free(e);
  }
  gst_message_unref(msg);
  gst_object_unref(bus);
  gst_element_set_state(pipe, GST_STATE_NULL);
  gst_object_unref(pipe);
  return text;
}

GST_START_TEST(test_bad_configuration) {
  std::string e = runPipelineExpectError("videotestsrc num-buffers=2 ! framexform ! fakesink");
  fail_unless(e.find("No transformation tree configuration") != std::string::npos, "%s", e.c_str());
  e = runPipelineExpectError(
      "videotestsrc num-buffers=2 ! framexform config=/nonexistent/tree.json ! fakesink");
  fail_unless(e.find("/nonexistent/tree.json") != std::string::npos, "%s", e.c_str());
  const std::string cyc = tmpDir() + "/cycle.json";
  {
    std::ofstream f(cyc);
    f << "{\"static\": [" << staticJson("a", "b", P()) << "," << staticJson("b", "camera", P())
      << "," << staticJson("camera", "a", P()) << "]}";
  }
  e = runPipelineExpectError("videotestsrc num-buffers=2 ! framexform config=" + cyc +
                             " ! fakesink");
  fail_unless(e.find("cycle") != std::string::npos, "%s", e.c_str());
  const std::string unk = tmpDir() + "/unknown.json";
  {
    std::ofstream f(unk);
    f << "{\"frames\": [\"camera\", \"sf_base\"], \"static\": ["
      << staticJson("sf_base", "camrea", P()) << "]}";
  }
  e = runPipelineExpectError("videotestsrc num-buffers=2 ! framexform config=" + unk +
                             " ! fakesink");
  fail_unless(e.find("camrea") != std::string::npos, "%s", e.c_str());
  const std::string bad_src = tmpDir() + "/missingfile.json";
  {
    std::ofstream f(bad_src);
    f << "{\"moving\": [{\"parent\": \"tracker\", \"child\": \"camera\", \"source\": "
         "\"file:///nonexistent/t.jsonl\"}]}";
  }
  e = runPipelineExpectError("videotestsrc num-buffers=2 ! framexform config=" + bad_src +
                             " ! fakesink");
  fail_unless(e.find("/nonexistent/t.jsonl") != std::string::npos, "%s", e.c_str());
}
GST_END_TEST;

GST_START_TEST(test_push_api) {
  const std::string cfg = writeConfig("push.json", "", "", 0);
  GstHarness *h = makeHarness(cfg);
  GstBuffer *out = gst_harness_push_and_pull(h, frameAt(0.1));
  fail_unless_equals_int(check(out, 0.1).status, GST_SF_REGISTRATION_NO_TRACKER_DATA);
  gst_buffer_unref(out);
  for (int i = 0; i <= 30; ++i) {
    const double t = i * 0.01;
    const P e = endoAt(t), b = baseAt(t);
    gboolean ok = FALSE;
    g_signal_emit_by_name(h->element, "push-pose", "endoscope_locator", "tracker",
                          (guint64)llround(t * GST_SECOND), e.t.x(), e.t.y(), e.t.z(), e.q.w(),
                          e.q.x(), e.q.y(), e.q.z(), &ok);
    fail_unless(ok);
    const std::string js = poseJson("base_locator", t, b);
    g_signal_emit_by_name(h->element, "push-json", js.c_str(), GST_CLOCK_TIME_NONE, &ok);
    fail_unless(ok);
  }
  gboolean ok = TRUE;
  g_signal_emit_by_name(h->element, "push-pose", "endoscope_locator", "tracker", (guint64)0, NAN,
                        0.0, 0.0, 1.0, 0.0, 0.0, 0.0, &ok);
  fail_if(ok, "NaN pose accepted");
  g_signal_emit_by_name(h->element, "push-json", "{garbage", GST_CLOCK_TIME_NONE, &ok);
  fail_if(ok);
  for (double t = 0.02; t < 0.29; t += 0.02) {
    out = gst_harness_push_and_pull(h, frameAt(t));
    const FrameResult r = check(out, t);
    fail_unless_equals_int(r.status, GST_SF_REGISTRATION_OK);
    fail_unless(r.max_err_mm < 0.5);
    gst_buffer_unref(out);
  }
  gst_harness_teardown(h);
}
GST_END_TEST;

GST_START_TEST(test_udp_source) {
  std::mt19937 rng(std::random_device{}());
  const int port = 30000 + int(rng() % 20000);
  const std::string uri = "udp://127.0.0.1:" + std::to_string(port);
  const std::string cfg = writeConfig("udp.json", uri, uri, 0);
  GstHarness *h = makeHarness(cfg, 500 * GST_MSECOND);
  GSocket *tx =
      g_socket_new(G_SOCKET_FAMILY_IPV4, G_SOCKET_TYPE_DATAGRAM, G_SOCKET_PROTOCOL_UDP, NULL);
  GInetAddress *lo = g_inet_address_new_loopback(G_SOCKET_FAMILY_IPV4);
  GSocketAddress *dst = g_inet_socket_address_new(lo, port);
  double worst = 0;
  int sent = 0;
  for (double t = 0.02; t < 0.6; t += 0.02) {
    /* one datagram per tracker frame with both tools, plus a junk datagram */
    for (; sent * 0.01 <= t + 0.01; ++sent) {
      const double ts = sent * 0.01;
      const std::string d = "[" + poseJson("endoscope_locator", ts, endoAt(ts)) + "," +
                            poseJson("base_locator", ts, baseAt(ts)) + "]";
      g_socket_send_to(tx, dst, d.data(), d.size(), NULL, NULL);
      g_socket_send_to(tx, dst, "\x01\x02garbage", 9, NULL, NULL);
    }
    if (t < 0.03) {
      /* the first frame: let the receiving thread store the first samples (a link that never
       * had data fails at once, without max-wait) */
      for (int i = 0; i < 2000; ++i) {
        GstStructure *st = NULL;
        g_object_get(h->element, "stats", &st, NULL);
        const GValue *links = gst_structure_get_value(st, "links");
        guint64 acc = G_MAXUINT64;
        for (guint k = 0; k < gst_value_list_get_size(links); ++k) {
          guint64 a = 0;
          gst_structure_get_uint64(gst_value_get_structure(gst_value_list_get_value(links, k)),
                                   "accepted", &a);
          acc = std::min(acc, a);
        }
        gst_structure_free(st);
        if (acc > 0 && acc != G_MAXUINT64)
          break;
        g_usleep(1000);
      }
    }
    GstBuffer *out = gst_harness_push_and_pull(h, frameAt(t));
    const FrameResult r = check(out, t);
    fail_unless_equals_int(r.status, GST_SF_REGISTRATION_OK);
    worst = std::max(worst, r.max_err_mm);
    gst_buffer_unref(out);
  }
  fail_unless(worst < 0.5, "%f mm", worst);
  GstStructure *stats = NULL;
  g_object_get(h->element, "stats", &stats, NULL);
  guint64 malformed = 0;
  gst_structure_get_uint64(stats, "samples-malformed", &malformed);
  fail_unless(malformed > 0);
  gst_structure_free(stats);
  gst_harness_teardown(h);
  g_object_unref(dst);
  g_object_unref(lo);
  g_object_unref(tx);
}
GST_END_TEST;

#if HAVE_IGTL
GST_START_TEST(test_tracker_never_connects) {
  /* nothing listens on port 1: frames flow, status no-tracker-data, the pipeline does not hang */
  const std::string cfg = writeConfig("igtl.json", "igtl://127.0.0.1:1", "igtl://127.0.0.1:1", 0);
  GstHarness *h = makeHarness(cfg, 20 * GST_MSECOND);
  for (double t = 0.02; t < 0.2; t += 0.02) {
    GstBuffer *out = gst_harness_push_and_pull(h, frameAt(t));
    const FrameResult r = check(out, t);
    fail_unless_equals_int(r.status, GST_SF_REGISTRATION_NO_TRACKER_DATA);
    fail_unless(r.reason.find("no pose received") != std::string::npos, "%s", r.reason.c_str());
    fail_if(r.any_registered);
    gst_buffer_unref(out);
  }
  gst_harness_teardown(h);
}
GST_END_TEST;
#endif

/* Properties set from another thread while buffers flow (locking). */
GST_START_TEST(test_property_stress) {
  const std::string file = writeTrackerFile("stress.jsonl", 0.0, 3.0);
  const std::string cfg = writeConfig("stress.json", "file://" + file, "file://" + file, 0);
  GstHarness *h = makeHarness(cfg);
  GValue v = G_VALUE_INIT;
  g_value_init(&v, G_TYPE_INT64);
  g_value_set_int64(&v, 0);
  GstHarnessThread *t1 =
      gst_harness_stress_property_start_full(h, "video-offset", &v, G_USEC_PER_SEC / 1000);
  g_value_unset(&v);
  g_value_init(&v, G_TYPE_STRING);
  g_value_set_string(&v, "sf_base");
  GstHarnessThread *t2 =
      gst_harness_stress_property_start_full(h, "target-frame", &v, G_USEC_PER_SEC / 1000);
  g_value_unset(&v);
  for (double t = 0.02; t < 2.0; t += 0.02) {
    GstBuffer *out = gst_harness_push_and_pull(h, frameAt(t));
    fail_unless_equals_int(check(out, t).status, GST_SF_REGISTRATION_OK);
    GstStructure *st = NULL;
    g_object_get(h->element, "stats", &st, NULL);
    gst_structure_free(st);
    gst_buffer_unref(out);
  }
  gst_harness_stress_thread_stop(t1);
  gst_harness_stress_thread_stop(t2);
  gst_harness_teardown(h);
}
GST_END_TEST;

GST_START_TEST(test_pipeline_with_sfmetatest) {
  /* static-only tree: the sfmetatest ring (camera z = 60 mm) lands at a known base position */
  const std::string cfg = tmpDir() + "/static.json";
  {
    std::ofstream f(cfg);
    f << "{\"static\": [" << staticJson("sf_base", "camera", rot({1, 0, 0}, 90, {10, 20, 30}))
      << "]}";
  }
  const std::string out = tmpDir() + "/static.jsonl";
  std::string desc = "videotestsrc num-buffers=10 ! video/x-raw,width=64,height=48 ! sfmetatest ! "
                     "framexform name=fx config=" +
                     cfg + " ! metajson location=" + out + " ! fakesink";
  GError *err = NULL;
  GstElement *pipe = gst_parse_launch(desc.c_str(), &err);
  fail_unless(pipe != NULL, "%s", err ? err->message : "?");
  gst_element_set_state(pipe, GST_STATE_PLAYING);
  GstBus *bus = gst_element_get_bus(pipe);
  GstMessage *msg = gst_bus_timed_pop_filtered(
      bus, 10 * GST_SECOND, (GstMessageType)(GST_MESSAGE_ERROR | GST_MESSAGE_EOS));
  fail_unless(msg && GST_MESSAGE_TYPE(msg) == GST_MESSAGE_EOS);
  gst_message_unref(msg);
  GstElement *fx = gst_bin_get_by_name(GST_BIN(pipe), "fx");
  GstStructure *stats = NULL;
  g_object_get(fx, "stats", &stats, NULL);
  guint64 frames = 0, registered = 0;
  gst_structure_get_uint64(stats, "frames", &frames);
  gst_structure_get_uint64(stats, "registered", &registered);
  fail_unless_equals_uint64(frames, 10);
  fail_unless_equals_uint64(registered, 10);
  gst_structure_free(stats);
  gst_object_unref(fx);
  gst_object_unref(bus);
  gst_element_set_state(pipe, GST_STATE_NULL);
  gst_object_unref(pipe);
  /* the JSON output carries the registered centre: camera (0,0,60) -> (10, 20 - 60, 30) */
  gchar *text = NULL;
  fail_unless(g_file_get_contents(out.c_str(), &text, NULL, NULL));
  const char *ct = strstr(text, "\"center_target\":[");
  fail_unless(ct != NULL, "%.600s", text);
  char *end = NULL;
  const double x = g_ascii_strtod(ct + 17, &end);
  const double y = g_ascii_strtod(end + 1, &end);
  const double z = g_ascii_strtod(end + 1, &end);
  fail_unless(std::abs(x - 10) < 1e-6 && std::abs(y + 40) < 1e-6 && std::abs(z - 30) < 1e-6,
              "center_target %f %f %f", x, y, z);
  g_free(text);
}
GST_END_TEST;

static Suite *framexform_suite(void) {
  Suite *s = suite_create("framexform");
  TCase *tc = tcase_create("general");
  tcase_set_timeout(tc, 60);
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_exact_tracker_data);
  tcase_add_test(tc, test_delayed_stream);
  tcase_add_test(tc, test_stale_and_future);
  tcase_add_test(tc, test_nan_and_invalid_samples);
  tcase_add_test(tc, test_unknown_target_and_no_meta);
  tcase_add_test(tc, test_bad_configuration);
  tcase_add_test(tc, test_push_api);
  tcase_add_test(tc, test_udp_source);
#if HAVE_IGTL
  tcase_add_test(tc, test_tracker_never_connects);
#endif
  tcase_add_test(tc, test_property_stress);
  tcase_add_test(tc, test_pipeline_with_sfmetatest);
  return s;
}

GST_CHECK_MAIN(framexform);
