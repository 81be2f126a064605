/* detectoverlay and modelview as elements: caps, in-place drawing, pass-through of clean frames,
 * output size/format/timestamps of the 3-D view. */
#include <gst/check/gstcheck.h>
#include <gst/check/gstharness.h>
#include <gst/video/video.h>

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

static Suite *overlay_suite(void) {
  Suite *s = suite_create("overlay-elements");
  TCase *tc = tcase_create("general");
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_overlay_draws_meta);
  tcase_add_test(tc, test_overlay_without_meta_or_layers_leaves_frame);
  tcase_add_test(tc, test_overlay_refuses_yuv);
  tcase_add_test(tc, test_modelview_output);
  tcase_add_test(tc, test_modelview_defaults_to_input_size);
  return s;
}

GST_CHECK_MAIN(overlay);
