/* despecular element tests: caps, in-place processing through a harness, the alpha mask,
 * live method switching, odd widths, and a parsed pipeline. */
#include "specular_scenes.h"

#include <gst/check/gstcheck.h>
#include <gst/check/gstharness.h>
#include <gst/video/video.h>

#include <cstring>

namespace {

/* A BGR/BGRA/... frame from a synthetic scene with highlights, honouring the stride GStreamer
 * uses for @width (RGB rows are padded to 4 bytes, e.g. 321 px -> 964 bytes). */
GstBuffer *sceneBuffer(const char *format, int width, int height, double peak, cv::Mat *bgr_out) {
  GstVideoInfo info;
  gst_video_info_set_format(&info, gst_video_format_from_string(format), width, height);
  cv::Mat bgr = sf_test::addHighlights(sf_test::diffuseScene(width, height, 2.0), peak);
  if (bgr_out)
    *bgr_out = bgr;
  GstBuffer *buf = gst_buffer_new_allocate(NULL, GST_VIDEO_INFO_SIZE(&info), NULL);
  GstMapInfo map;
  gst_buffer_map(buf, &map, GST_MAP_WRITE);
  memset(map.data, 0, map.size);
  const bool four = GST_VIDEO_INFO_COMP_PSTRIDE(&info, 0) == 4;
  const bool rgb_order = format[0] == 'R';
  const int stride = GST_VIDEO_INFO_PLANE_STRIDE(&info, 0);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
      guint8 *d = map.data + y * stride + x * (four ? 4 : 3);
      d[0] = rgb_order ? p[2] : p[0];
      d[1] = p[1];
      d[2] = rgb_order ? p[0] : p[2];
      if (four)
        d[3] = 77;
    }
  gst_buffer_unmap(buf, &map);
  gst_buffer_add_video_meta_full(buf, GST_VIDEO_FRAME_FLAG_NONE, GST_VIDEO_INFO_FORMAT(&info),
                                 width, height, 1, info.offset, info.stride);
  return buf;
}

GstHarness *newHarness(const char *format, int width, int height, const char *props) {
  GstHarness *h = gst_harness_new("despecular");
  /* "name=value name=value" set on the element itself */
  gchar **kv = g_strsplit(props ? props : "", " ", -1);
  for (gchar **p = kv; *p; ++p) {
    gchar **nv = g_strsplit(*p, "=", 2);
    if (nv[0] && nv[1])
      gst_util_set_object_arg(G_OBJECT(h->element), nv[0], nv[1]);
    g_strfreev(nv);
  }
  g_strfreev(kv);
  gchar *caps = g_strdup_printf("video/x-raw,format=%s,width=%d,height=%d,framerate=30/1", format,
                                width, height);
  gst_harness_set_src_caps_str(h, caps);
  g_free(caps);
  return h;
}

bool sameBytes(GstBuffer *a, GstBuffer *b) {
  GstMapInfo ma, mb;
  gst_buffer_map(a, &ma, GST_MAP_READ);
  gst_buffer_map(b, &mb, GST_MAP_READ);
  const bool same = ma.size == mb.size && memcmp(ma.data, mb.data, ma.size) == 0;
  gst_buffer_unmap(a, &ma);
  gst_buffer_unmap(b, &mb);
  return same;
}

GstBuffer *processOnce(const char *format, int w, int h, const char *props, GstBuffer *in) {
  GstHarness *hs = newHarness(format, w, h, props);
  GstBuffer *out = gst_harness_push_and_pull(hs, gst_buffer_copy_deep(in));
  gst_harness_teardown(hs);
  return out;
}

} // namespace

GST_START_TEST(test_removes_highlights_in_all_formats) {
  const char *formats[] = {"RGB", "BGR", "RGBx", "BGRx", "RGBA", "BGRA"};
  for (const char *f : formats) {
    cv::Mat bgr;
    GstBuffer *in = sceneBuffer(f, 321, 97, 140, &bgr);
    GstBuffer *out = processOnce(f, 321, 97, NULL, in);
    fail_unless(out != NULL, "%s: no output", f);
    fail_if(sameBytes(in, out), "%s: highlights were not touched", f);
    /* Colour is lowered, never raised, and the pad byte of x formats is kept. */
    GstVideoInfo info;
    gst_video_info_set_format(&info, gst_video_format_from_string(f), 321, 97);
    GstMapInfo mi, mo;
    gst_buffer_map(in, &mi, GST_MAP_READ);
    gst_buffer_map(out, &mo, GST_MAP_READ);
    const int ps = GST_VIDEO_INFO_COMP_PSTRIDE(&info, 0),
              stride = GST_VIDEO_INFO_PLANE_STRIDE(&info, 0);
    for (int y = 0; y < 97; ++y)
      for (int x = 0; x < 321; ++x) {
        const guint8 *a = mi.data + y * stride + x * ps, *b = mo.data + y * stride + x * ps;
        for (int c = 0; c < 3; ++c)
          fail_unless(b[c] <= a[c], "%s: channel raised at %d,%d", f, x, y);
        if (ps == 4 && f[3] == 'x')
          fail_unless(b[3] == 77, "%s: pad byte changed", f);
        if (ps == 4 && f[3] == 'A')
          fail_unless(b[3] == 0 || b[3] == 255, "%s: alpha is not a mask", f);
      }
    /* padding bytes after each RGB row untouched */
    for (int y = 0; y < 97; ++y)
      for (int x = 321 * ps; x < stride; ++x)
        fail_unless(mo.data[y * stride + x] == 0, "%s: row padding written", f);
    gst_buffer_unmap(in, &mi);
    gst_buffer_unmap(out, &mo);
    gst_buffer_unref(in);
    gst_buffer_unref(out);
  }
}
GST_END_TEST;

GST_START_TEST(test_alpha_mask_marks_highlights) {
  GstBuffer *in = sceneBuffer("BGRA", 160, 120, 140, NULL);
  GstHarness *h = newHarness("BGRA", 160, 120, NULL);
  GstBuffer *out = gst_harness_push_and_pull(h, gst_buffer_copy_deep(in));
  GstMapInfo m;
  gst_buffer_map(out, &m, GST_MAP_READ);
  int on = 0;
  for (int i = 0; i < 160 * 120; ++i)
    on += m.data[i * 4 + 3] == 255;
  gst_buffer_unmap(out, &m);
  gdouble fraction = 0;
  g_object_get(h->element, "highlight-fraction", &fraction, NULL);
  fail_unless(on > 0 && on < 160 * 120 / 2, "mask has %d pixels", on);
  fail_unless(fabs(fraction - on / (160.0 * 120)) < 1e-9, "fraction %f vs %d", fraction, on);
  gst_buffer_unref(out);
  /* alpha-mask=false keeps alpha */
  g_object_set(h->element, "alpha-mask", FALSE, NULL);
  out = gst_harness_push_and_pull(h, gst_buffer_copy_deep(in));
  gst_buffer_map(out, &m, GST_MAP_READ);
  for (int i = 0; i < 160 * 120; ++i)
    fail_unless(m.data[i * 4 + 3] == 77);
  gst_buffer_unmap(out, &m);
  gst_buffer_unref(out);
  gst_buffer_unref(in);
  gst_harness_teardown(h);
}
GST_END_TEST;

GST_START_TEST(test_method_change_takes_effect_on_next_frame) {
  const char *names[] = {"shen-cai", "miyazaki", "intensity-ratio"};
  GstBuffer *a = sceneBuffer("BGRx", 200, 100, 140, NULL);
  GstBuffer *b = sceneBuffer("BGRx", 200, 100, 90, NULL);
  GstHarness *h = newHarness("BGRx", 200, 100, NULL);
  for (const char *from : names)
    for (const char *to : names) {
      gst_util_set_object_arg(G_OBJECT(h->element), "method", from);
      gst_buffer_unref(gst_harness_push_and_pull(h, gst_buffer_copy_deep(a)));
      gst_util_set_object_arg(G_OBJECT(h->element), "method", to);
      GstBuffer *got = gst_harness_push_and_pull(h, gst_buffer_copy_deep(b));
      gchar *props = g_strdup_printf("method=%s", to);
      GstBuffer *want = processOnce("BGRx", 200, 100, props, b);
      g_free(props);
      if (strcmp(from, to) != 0)
        fail_unless(sameBytes(got, want), "%s -> %s: next frame not processed by %s", from, to, to);
      gst_buffer_unref(got);
      gst_buffer_unref(want);
    }
  /* the three methods really differ */
  GstBuffer *r[3];
  for (int i = 0; i < 3; ++i) {
    gchar *props = g_strdup_printf("method=%s", names[i]);
    r[i] = processOnce("BGRx", 200, 100, props, b);
    g_free(props);
  }
  fail_if(sameBytes(r[0], r[1]) || sameBytes(r[1], r[2]) || sameBytes(r[0], r[2]));
  for (auto *x : r)
    gst_buffer_unref(x);
  gst_buffer_unref(a);
  gst_buffer_unref(b);
  gst_harness_teardown(h);
}
GST_END_TEST;

GST_START_TEST(test_white_black_frames_untouched) {
  for (int v : {0, 255}) {
    GstHarness *h = newHarness("RGB", 321, 31, "inpaint=true");
    GstVideoInfo info;
    gst_video_info_set_format(&info, GST_VIDEO_FORMAT_RGB, 321, 31);
    GstBuffer *in = gst_buffer_new_allocate(NULL, GST_VIDEO_INFO_SIZE(&info), NULL);
    gst_buffer_memset(in, 0, v, GST_VIDEO_INFO_SIZE(&info));
    GstBuffer *out = gst_harness_push_and_pull(h, gst_buffer_copy_deep(in));
    fail_unless(sameBytes(in, out), "level %d changed", v);
    gst_buffer_unref(in);
    gst_buffer_unref(out);
    gst_harness_teardown(h);
  }
}
GST_END_TEST;

GST_START_TEST(test_rejects_unsupported_caps) {
  GstHarness *h = gst_harness_new("despecular");
  gst_harness_set_src_caps_str(h, "video/x-raw,format=I420,width=64,height=48,framerate=30/1");
  GstBuffer *buf = gst_buffer_new_allocate(NULL, 64 * 48 * 3 / 2, NULL);
  fail_unless(gst_harness_push(h, buf) == GST_FLOW_NOT_NEGOTIATED);
  gst_harness_teardown(h);
}
GST_END_TEST;

GST_START_TEST(test_pipeline_odd_width) {
  GError *err = NULL;
  GstElement *p = gst_parse_launch(
      "videotestsrc num-buffers=6 pattern=ball ! video/x-raw,format=RGB,width=321,height=97 ! "
      "despecular inpaint=true ! videoconvert ! video/x-raw,format=BGRA ! "
      "despecular method=miyazaki ! fakesink",
      &err);
  fail_unless(p != NULL && err == NULL, "parse: %s", err ? err->message : "");
  gst_element_set_state(p, GST_STATE_PLAYING);
  GstBus *bus = gst_element_get_bus(p);
  GstMessage *msg = gst_bus_timed_pop_filtered(
      bus, 20 * GST_SECOND, (GstMessageType)(GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
  fail_unless(msg != NULL && GST_MESSAGE_TYPE(msg) == GST_MESSAGE_EOS, "no EOS");
  gst_message_unref(msg);
  gst_object_unref(bus);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(p);
}
GST_END_TEST;

GST_START_TEST(test_properties_thread_safe) {
  GstHarness *h = newHarness("BGR", 64, 48, NULL);
  GstBuffer *in = sceneBuffer("BGR", 64, 48, 140, NULL);
  GValue v = G_VALUE_INIT;
  g_value_init(&v, G_TYPE_INT);
  g_value_set_int(&v, 4);
  GstHarnessThread *t = gst_harness_stress_property_start(h, "clusters", &v);
  for (int i = 0; i < 30; ++i)
    gst_buffer_unref(gst_harness_push_and_pull(h, gst_buffer_copy_deep(in)));
  gst_harness_stress_thread_stop(t);
  g_value_unset(&v);
  gst_buffer_unref(in);
  gst_harness_teardown(h);
}
GST_END_TEST;

static Suite *despecular_suite(void) {
  Suite *s = suite_create("despecular");
  TCase *tc = tcase_create("general");
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_removes_highlights_in_all_formats);
  tcase_add_test(tc, test_alpha_mask_marks_highlights);
  tcase_add_test(tc, test_method_change_takes_effect_on_next_frame);
  tcase_add_test(tc, test_white_black_frames_untouched);
  tcase_add_test(tc, test_rejects_unsupported_caps);
  tcase_add_test(tc, test_pipeline_odd_width);
  tcase_add_test(tc, test_properties_thread_safe);
  return s;
}

GST_CHECK_MAIN(despecular);
