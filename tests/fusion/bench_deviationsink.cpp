/* Benchmark: deviationsink per-buffer processing (3 registered rings, a registered 20-point arm
 * centre line, control model with 3 connectors at 100 Hz, one bus message per buffer) against
 * fakesink on the same buffers, measured in the same run. Goal: <= 0.2 ms per buffer. */
#include <Eigen/Core>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include <gst/check/gstharness.h>
#include <gst/stiffflop/stiffflop.h>

using Clock = std::chrono::steady_clock;

static std::vector<GstBuffer *> makeBuffers(int n) {
  std::vector<GstBuffer *> v;
  for (int f = 0; f < n; ++f) {
    const double t = 0.005 * f;
    GstBuffer *buf = gst_buffer_new_allocate(NULL, 64 * 48, NULL);
    GST_BUFFER_PTS(buf) = (GstClockTime)llround(t * GST_SECOND);
    GST_BUFFER_DURATION(buf) = 5 * GST_MSECOND;
    GstSfDetectionMeta *m = gst_buffer_add_sf_detection_meta(buf, 64, 48);
    for (int i = 0; i < 3; ++i) {
      GstSfRing r;
      gst_sf_ring_init(&r);
      r.index = i;
      r.has_pose = r.registered = TRUE;
      r.center_target[0] = 0.3 * i;
      r.center_target[2] = 45.0 * i;
      r.normal_target[2] = 1;
      gst_sf_detection_meta_add_ring(m, &r);
    }
    double cl[40], d[20], c3[60];
    for (int k = 0; k < 20; ++k) {
      cl[2 * k] = cl[2 * k + 1] = k;
      d[k] = 5;
      c3[3 * k] = 0.1;
      c3[3 * k + 1] = 0;
      c3[3 * k + 2] = 90.0 * k / 19;
    }
    GstSfArm arm = {};
    arm.n_points = 20;
    arm.centerline = cl;
    arm.diameter_px = d;
    arm.has_3d = TRUE;
    arm.centerline_3d = c3;
    GstSfArm *stored = gst_sf_detection_meta_add_arm(m, &arm);
    double *tgt = gst_sf_arm_alloc_centerline_target(stored);
    for (int k = 0; k < 60; ++k)
      tgt[k] = c3[k];
    stored->registered = TRUE;
    const double T[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    gst_sf_detection_meta_set_registration(m, GST_SF_REGISTRATION_OK, NULL, "sf_base", T,
                                           GST_BUFFER_PTS(buf), 0);
    v.push_back(buf);
  }
  return v;
}

static double run(const char *desc, const std::vector<GstBuffer *> &bufs, int passes, bool model) {
  GstElement *e = gst_parse_launch(desc, NULL);
  GstHarness *h = gst_harness_new_with_element(e, "sink", NULL);
  gst_object_unref(e);
  gst_harness_set_src_caps_str(h, "video/x-raw,format=GRAY8,width=64,height=48,framerate=200/1");
  GstBus *bus = gst_bus_new();
  gst_element_set_bus(h->element, bus);
  if (model)
    for (int i = 0; i <= 1000; ++i)
      for (int c = 0; c < 3; ++c) {
        gboolean ok;
        char name[32];
        g_snprintf(name, sizeof name, "connector%d", c);
        g_signal_emit_by_name(h->element, "push-pose", name, "sf_base",
                              (guint64)i * 10 * GST_MSECOND, 0.0, 0.0, 45.0 * c, 1.0, 0.0, 0.0, 0.0,
                              &ok);
      }
  /* warm-up */
  for (int i = 0; i < 200; ++i)
    gst_harness_push(h, gst_buffer_ref(bufs[i]));
  while (GstMessage *m = gst_bus_pop(bus))
    gst_message_unref(m);
  const auto t0 = Clock::now();
  long n = 0;
  for (int p = 0; p < passes; ++p)
    for (GstBuffer *b : bufs) {
      gst_harness_push(h, gst_buffer_ref(b));
      if ((++n & 63) == 0)
        while (GstMessage *m = gst_bus_pop(bus))
          gst_message_unref(m);
    }
  const double us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / n;
  while (GstMessage *m = gst_bus_pop(bus))
    gst_message_unref(m);
  if (model) {
    /* the figures mean something only if every buffer was really compared */
    GstStructure *st = NULL;
    g_object_get(h->element, "stats", &st, NULL);
    guint64 unknown = 1;
    gst_structure_get_uint64(st, "unknown", &unknown);
    gst_structure_free(st);
    if (unknown != 0)
      std::printf("WARNING: %s: %" G_GUINT64_FORMAT " buffers had status unknown\n", desc, unknown);
  }
  gst_element_set_bus(h->element, NULL);
  gst_object_unref(bus);
  gst_harness_teardown(h);
  return us;
}

int main(int argc, char **argv) {
  gst_init(&argc, &argv);
  const std::vector<GstBuffer *> bufs = makeBuffers(2000);
  const int passes = 5;
  const double base = run("fakesink sync=false", bufs, passes, false);
  const double dev =
      run("deviationsink sync=false acceptable=2 unacceptable=4", bufs, passes, true);
  const double smooth = run("deviationsink sync=false acceptable=2 unacceptable=4 smoothing=5 "
                            "hysteresis=0.5",
                            bufs, passes, true);
  const double logged = run("deviationsink sync=false location=/dev/null", bufs, passes, true);
  const double quiet = run("deviationsink sync=false post-messages=false", bufs, passes, true);
  std::printf("deviationsink per buffer (%d buffers: 3 registered rings, 20-point centre line, "
              "3 commanded connectors at 100 Hz)\n",
              2000 * passes);
  std::printf("| case | time per buffer (us) | ratio to fakesink |\n|---|---:|---:|\n");
  std::printf("| baseline: fakesink | %.2f | 1.00 |\n", base);
  std::printf("| deviationsink, one message per buffer | %.2f | %.2f |\n", dev, dev / base);
  std::printf("| + smoothing 5, hysteresis | %.2f | %.2f |\n", smooth, smooth / base);
  std::printf("| + JSON Lines log (location=/dev/null) | %.2f | %.2f |\n", logged, logged / base);
  std::printf("| post-messages=false | %.2f | %.2f |\n", quiet, quiet / base);
  std::printf("goal: <= 200 us per buffer: %s (%.1f us)\n",
              dev <= 200 && logged <= 200 ? "met" : "MISSED", std::max(dev, logged));
  for (GstBuffer *b : bufs)
    gst_buffer_unref(b);
  return 0;
}
