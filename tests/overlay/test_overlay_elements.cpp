/* detectoverlay and modelview as elements: caps, in-place drawing, pass-through of clean frames,
 * output size/format/timestamps of the 3-D view. */
#include <gst/check/gstcheck.h>
#include <gst/check/gstharness.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>
#include <glib/gstdio.h>
#include <cstring>

static guint64 sum_bytes(GstBuffer *buf) {
  GstMapInfo map;
  fail_unless(gst_buffer_map(buf, &map, GST_MAP_READ));
  guint64 s = 0;
  for (gsize i = 0; i < map.size; ++i)
    s += map.data[i];
  gst_buffer_unmap(buf, &map);
  return s;
}

static GstBuffer *black_frame(const char *fmt, int w, int h, GstClockTime pts) {
  GstVideoInfo info;
  gst_video_info_set_format(&info, gst_video_format_from_string(fmt), w, h);
  GstBuffer *b = gst_buffer_new_allocate(NULL, GST_VIDEO_INFO_SIZE(&info), NULL);
  gst_buffer_memset(b, 0, 0, GST_VIDEO_INFO_SIZE(&info));
  GST_BUFFER_PTS(b) = pts;
  GST_BUFFER_DURATION(b) = 20 * GST_MSECOND;
  return b;
}

GST_START_TEST(test_overlay_draws_meta) {
  const char *formats[] = {"RGB", "BGR", "RGBx", "BGRx", "RGBA", "BGRA"};
  for (const char *fmt : formats) {
    GstHarness *h = gst_harness_new_parse("sfmetatest ! detectoverlay");
    gchar *caps = g_strdup_printf("video/x-raw,format=%s,width=321,height=240,framerate=50/1", fmt);
    gst_harness_set_src_caps_str(h, caps);
    g_free(caps);
    GstBuffer *out = gst_harness_push_and_pull(h, black_frame(fmt, 321, 240, 0));
    fail_unless(out != NULL);
    fail_unless(sum_bytes(out) > 1000, "nothing drawn on %s", fmt);
    gst_buffer_unref(out);
    gst_harness_teardown(h);
  }
}
GST_END_TEST;

GST_START_TEST(test_overlay_without_meta_or_layers_leaves_frame) {
  GstHarness *h = gst_harness_new("detectoverlay");
  gst_harness_set_src_caps_str(h, "video/x-raw,format=BGRx,width=64,height=48,framerate=50/1");
  GstBuffer *out = gst_harness_push_and_pull(h, black_frame("BGRx", 64, 48, 0));
  fail_unless_equals_int(sum_bytes(out), 0);
  gst_buffer_unref(out);
  gst_harness_teardown(h);

  h = gst_harness_new_parse("sfmetatest ! detectoverlay layers=0");
  gst_harness_set_src_caps_str(h, "video/x-raw,format=BGRx,width=64,height=48,framerate=50/1");
  out = gst_harness_push_and_pull(h, black_frame("BGRx", 64, 48, 0));
  fail_unless_equals_int(sum_bytes(out), 0);
  gst_buffer_unref(out);
  gst_harness_teardown(h);
}
GST_END_TEST;

GST_START_TEST(test_overlay_refuses_yuv) {
  GstHarness *h = gst_harness_new("detectoverlay");
  gst_harness_set_src_caps_str(h, "video/x-raw,format=UYVY,width=64,height=48,framerate=50/1");
  GstBuffer *b = gst_buffer_new_allocate(NULL, 64 * 48 * 2, NULL);
  fail_unless_equals_int(gst_harness_push(h, b), GST_FLOW_NOT_NEGOTIATED);
  gst_harness_teardown(h);
}
GST_END_TEST;

GST_START_TEST(test_modelview_output) {
  GstHarness *h = gst_harness_new_parse("modelview azimuth=10");
  gst_harness_set_src_caps_str(h, "video/x-raw,format=I420,width=320,height=240,framerate=25/1");
  gst_harness_set_sink_caps_str(h, "video/x-raw,format=RGB,width=200,height=100");
  for (int i = 0; i < 3; ++i) {
    GstBuffer *in = black_frame("I420", 320, 240, i * 40 * GST_MSECOND);
    GstBuffer *out = gst_harness_push_and_pull(h, in);
    fail_unless(out != NULL);
    fail_unless_equals_int(gst_buffer_get_size(out), 200 * 3 * 100 + 0);
    fail_unless_equals_uint64(GST_BUFFER_PTS(out), i * 40 * GST_MSECOND);
    fail_unless(sum_bytes(out) > 0); /* background and grid */
    gst_buffer_unref(out);
  }
  GstCaps *caps = gst_pad_get_current_caps(h->sinkpad);
  GstStructure *s = gst_caps_get_structure(caps, 0);
  gint n, d;
  fail_unless(gst_structure_get_fraction(s, "framerate", &n, &d));
  fail_unless_equals_int(n, 25);
  gst_caps_unref(caps);
  gst_harness_teardown(h);
}
GST_END_TEST;

GST_START_TEST(test_modelview_defaults_to_input_size) {
  GstHarness *h = gst_harness_new("modelview");
  gst_harness_set_src_caps_str(h, "video/x-raw,format=RGB,width=160,height=120,framerate=50/1");
  GstBuffer *out = gst_harness_push_and_pull(h, black_frame("RGB", 160, 120, 0));
  fail_unless(out != NULL);
  GstCaps *caps = gst_pad_get_current_caps(h->sinkpad);
  GstVideoInfo info;
  fail_unless(gst_video_info_from_caps(&info, caps));
  fail_unless_equals_int(GST_VIDEO_INFO_WIDTH(&info), 160);
  fail_unless_equals_int(GST_VIDEO_INFO_HEIGHT(&info), 120);
  gst_caps_unref(caps);
  gst_buffer_unref(out);
  gst_harness_teardown(h);
}
GST_END_TEST;

/* A control file with connector0..2 at (0,0,0), (0,0,40), (0,0,80) in sf_base for 0..2 s. */
static gchar *write_control_file(void) {
  gchar *path = g_build_filename(g_get_tmp_dir(), "sf-overlay-control.jsonl", NULL);
  GString *s = g_string_new(NULL);
  for (int k = 0; k <= 100; ++k)
    for (int c = 0; c < 3; ++c)
      g_string_append_printf(s,
                             "{\"name\": \"connector%d\", \"parent\": \"sf_base\", \"time\": %.3f, "
                             "\"position\": [0, 0, %d], \"quaternion\": [1, 0, 0, 0]}\n",
                             c, k * 0.02, 40 * c);
  fail_unless(g_file_set_contents(path, s->str, -1, NULL));
  g_string_free(s, TRUE);
  return path;
}

/* A frame whose rings are registered in sf_base, every ring displaced by @offset_mm along x. */
static GstBuffer *registered_frame(const char *fmt, int w, int h, GstClockTime pts,
                                   double offset_mm) {
  GstBuffer *b = black_frame(fmt, w, h, pts);
  GstSfDetectionMeta *m = gst_buffer_add_sf_detection_meta(b, w, h);
  for (int i = 0; i < 3; ++i) {
    GstSfRing r;
    gst_sf_ring_init(&r);
    r.index = i;
    r.n_edges = 1;
    r.edges[0] = {40.0 + 40 * i, 60.0, 10, 5, 0};
    r.has_pose = TRUE;
    r.center[2] = 60;
    r.normal[2] = 1;
    r.registered = TRUE;
    r.center_target[0] = offset_mm;
    r.center_target[2] = 40.0 * i;
    r.normal_target[2] = 1;
    gst_sf_detection_meta_add_ring(m, &r);
  }
  double T[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  gst_sf_detection_meta_set_registration(m, GST_SF_REGISTRATION_OK, NULL, "sf_base", T, pts, 0);
  return b;
}

/* Mean of channel @c over a horizontal part [from, to) of the warning bar (top right). */
static double bar_channel(GstBuffer *buf, int w, int h, int bpp, int c, double from, double to) {
  GstMapInfo map;
  fail_unless(gst_buffer_map(buf, &map, GST_MAP_READ));
  const int stride = GST_ROUND_UP_4(w * bpp);
  const int bw = MAX(40, w / 5), bh = MAX(6, h / 40), m = MAX(4, h / 60);
  const int x0 = w - bw - m;
  double sum = 0;
  int n = 0;
  for (int y = m + 2; y < m + bh - 2; ++y)
    for (int x = x0 + (int)(from * bw); x < x0 + (int)(to * bw); ++x, ++n)
      sum += map.data[y * stride + x * bpp + c];
  gst_buffer_unmap(buf, &map);
  return n ? sum / n : 0;
}

GST_START_TEST(test_overlay_warning_bar_follows_the_deviation) {
  gchar *control = write_control_file();
  gchar *desc =
      g_strdup_printf("detectoverlay control=file://%s acceptable=2 unacceptable=6", control);
  GstHarness *h = gst_harness_new_parse(desc);
  gst_harness_set_src_caps_str(h, "video/x-raw,format=RGB,width=400,height=240,framerate=50/1");
  /* 10 mm off: alarm, the whole bar red. */
  GstBuffer *out =
      gst_harness_push_and_pull(h, registered_frame("RGB", 400, 240, 100 * GST_MSECOND, 10.0));
  fail_unless(bar_channel(out, 400, 240, 3, 0, 0.05, 0.95) > 200, "alarm bar not red");
  fail_unless(bar_channel(out, 400, 240, 3, 1, 0.05, 0.95) < 40);
  gst_buffer_unref(out);
  /* 4 mm off: warning at level 0.5, the left half filled, the right half empty. */
  out = gst_harness_push_and_pull(h, registered_frame("RGB", 400, 240, 140 * GST_MSECOND, 4.0));
  fail_unless(bar_channel(out, 400, 240, 3, 0, 0.05, 0.45) > 200, "warning bar not filled");
  fail_unless(bar_channel(out, 400, 240, 3, 0, 0.55, 0.95) < 20, "warning bar over-filled");
  gst_buffer_unref(out);
  /* A frame without registration: unknown, never a filled "ok" bar. */
  out = gst_harness_push_and_pull(h, black_frame("RGB", 400, 240, 160 * GST_MSECOND));
  fail_unless(bar_channel(out, 400, 240, 3, 0, 0.05, 0.95) < 20);
  fail_unless(bar_channel(out, 400, 240, 3, 1, 0.05, 0.95) < 20);
  gst_buffer_unref(out);
  gst_harness_teardown(h);
  g_unlink(control);
  g_free(control);
  g_free(desc);
}
GST_END_TEST;

GST_START_TEST(test_modelview_paints_the_model_red_in_alarm) {
  gchar *control = write_control_file();
  gchar *desc = g_strdup_printf(
      "modelview control=file://%s azimuth=0 elevation=0 distance=250 target-z=40", control);
  GstHarness *h = gst_harness_new_parse(desc);
  gst_harness_set_src_caps_str(h, "video/x-raw,format=RGB,width=320,height=240,framerate=50/1");
  gst_harness_set_sink_caps_str(h, "video/x-raw,format=RGB,width=320,height=240");
  GstBuffer *ok =
      gst_harness_push_and_pull(h, registered_frame("RGB", 320, 240, 100 * GST_MSECOND, 0.0));
  GstBuffer *alarm =
      gst_harness_push_and_pull(h, registered_frame("RGB", 320, 240, 120 * GST_MSECOND, 12.0));
  /* Looking along -x at the arm (z 0..80): the tube crosses the image centre column. */
  GstMapInfo a, b;
  fail_unless(gst_buffer_map(ok, &a, GST_MAP_READ) && gst_buffer_map(alarm, &b, GST_MAP_READ));
  const int stride = 320 * 3, x = 167, y = 150; /* in the tube, off the backbone line */
  const guint8 *pa = a.data + y * stride + x * 3, *pb = b.data + y * stride + x * 3;
  fail_unless(pa[2] > pa[0], "ok model should be blue-ish: %d %d %d", pa[0], pa[1], pa[2]);
  fail_unless(pb[0] > 180 && pb[1] < 80, "alarm model should be red: %d %d %d", pb[0], pb[1],
              pb[2]);
  gst_buffer_unmap(ok, &a);
  gst_buffer_unmap(alarm, &b);
  gst_buffer_unref(ok);
  gst_buffer_unref(alarm);
  gst_harness_teardown(h);
  g_unlink(control);
  g_free(control);
  g_free(desc);
}
GST_END_TEST;

GST_START_TEST(test_missing_control_source_is_a_clear_error) {
  GstElement *p = gst_parse_launch(
      "videotestsrc num-buffers=2 ! detectoverlay control=file:///nonexistent/control.jsonl ! "
      "fakesink",
      NULL);
  gst_element_set_state(p, GST_STATE_PLAYING);
  GstBus *bus = gst_element_get_bus(p);
  GstMessage *msg = gst_bus_timed_pop_filtered(
      bus, 10 * GST_SECOND, (GstMessageType)(GST_MESSAGE_ERROR | GST_MESSAGE_EOS));
  fail_unless(msg && GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ERROR);
  GError *err = NULL;
  gst_message_parse_error(msg, &err, NULL);
  fail_unless(strstr(err->message, "control-model source") != NULL, "%s", err->message);
  g_error_free(err);
  gst_message_unref(msg);
  gst_object_unref(bus);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(p);
}
GST_END_TEST;

static Suite *overlay_suite(void) {
  Suite *s = suite_create("overlay-elements");
  TCase *tc = tcase_create("general");
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_overlay_draws_meta);
  tcase_add_test(tc, test_overlay_without_meta_or_layers_leaves_frame);
  tcase_add_test(tc, test_overlay_refuses_yuv);
  tcase_add_test(tc, test_modelview_output);
  tcase_add_test(tc, test_modelview_defaults_to_input_size);
  tcase_add_test(tc, test_overlay_warning_bar_follows_the_deviation);
  tcase_add_test(tc, test_modelview_paints_the_model_red_in_alarm);
  tcase_add_test(tc, test_missing_control_source_is_a_clear_error);
  return s;
}

GST_CHECK_MAIN(overlay);
