/* metajson and the meta transforms through real pipelines (videoscale, videoconvert, videocrop). */
#include <gst/check/gstcheck.h>
#include <gst/check/gstharness.h>
#include <gst/stiffflop/stiffflop.h>
#include <glib/gstdio.h>
#include <unistd.h>
#include <json-glib/json-glib.h>

#include <cmath>
#include <string>
#include <vector>

static gchar *tmp_file(const char *name) {
  gchar *unique = g_strdup_printf("%d-%s", (int)getpid(), name);
  gchar *path = g_build_filename(g_get_tmp_dir(), unique, NULL);
  g_free(unique);
  return path;
}

/* Runs a pipeline to EOS; returns the error message text if it failed ("" when fine). */
static std::string run_pipeline(const std::string &desc) {
  GError *err = NULL;
  GstElement *p = gst_parse_launch(desc.c_str(), &err);
  fail_unless(p != NULL, "%s", err ? err->message : desc.c_str());
  g_clear_error(&err);
  gst_element_set_state(p, GST_STATE_PLAYING);
  GstBus *bus = gst_element_get_bus(p);
  GstMessage *msg = gst_bus_timed_pop_filtered(
      bus, 60 * GST_SECOND, (GstMessageType)(GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
  std::string result;
  fail_unless(msg != NULL, "pipeline timed out: %s", desc.c_str());
  if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ERROR) {
    GError *e = NULL;
    gst_message_parse_error(msg, &e, NULL);
    result = e->message;
    g_error_free(e);
  }
  gst_message_unref(msg);
  gst_object_unref(bus);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(p);
  return result;
}

static std::vector<JsonObject *> read_lines(const char *path, std::vector<JsonParser *> &keep) {
  gchar *text = NULL;
  fail_unless(g_file_get_contents(path, &text, NULL, NULL));
  std::vector<JsonObject *> out;
  gchar **lines = g_strsplit(text, "\n", -1);
  for (gchar **l = lines; *l; ++l) {
    if (!**l)
      continue;
    JsonParser *parser = json_parser_new();
    fail_unless(json_parser_load_from_data(parser, *l, -1, NULL), "bad JSON line: %s", *l);
    keep.push_back(parser);
    out.push_back(json_node_get_object(json_parser_get_root(parser)));
  }
  g_strfreev(lines);
  g_free(text);
  return out;
}

static void free_parsers(std::vector<JsonParser *> &keep) {
  for (auto *p : keep)
    g_object_unref(p);
  keep.clear();
}

static JsonObject *first_ring_edge(JsonObject *frame) {
  JsonObject *det = json_object_get_object_member(frame, "detections");
  JsonArray *rings = json_object_get_array_member(det, "rings");
  fail_unless_equals_int(json_array_get_length(rings), 1);
  JsonObject *ring = json_array_get_object_element(rings, 0);
  return json_array_get_object_element(json_object_get_array_member(ring, "edges"), 0);
}

GST_START_TEST(test_scaled_through_videoscale) {
  gchar *out = tmp_file("sf-metajson-scale.jsonl");
  std::string err = run_pipeline(
      std::string("videotestsrc num-buffers=10 ! "
                  "video/x-raw,format=RGB,width=640,height=480 ! sfmetatest ! videoscale ! "
                  "video/x-raw,width=320,height=240 ! metajson location=") +
      out + " ! fakesink");
  fail_unless(err.empty(), "%s", err.c_str());
  std::vector<JsonParser *> keep;
  auto lines = read_lines(out, keep);
  fail_unless_equals_int(lines.size(), 10);
  for (guint i = 0; i < lines.size(); ++i) {
    JsonObject *f = lines[i];
    fail_unless_equals_int(json_object_get_int_member(f, "schema_version"), 1);
    fail_unless_equals_int(json_object_get_int_member(f, "frame"), i);
    JsonObject *det = json_object_get_object_member(f, "detections");
    fail_unless_equals_int(json_object_get_int_member(det, "width"), 320);
    JsonObject *e = first_ring_edge(f);
    /* sfmetatest puts the ring at (w/4, h/2) with a = w/8 on the 640x480 input. */
    fail_unless_equals_float(json_object_get_double_member(e, "cx"), 80.0);
    fail_unless_equals_float(json_object_get_double_member(e, "cy"), 120.0);
    fail_unless_equals_float(json_object_get_double_member(e, "a"), 40.0);
    fail_unless_equals_float(json_object_get_double_member(e, "b"), 20.0);
    fail_unless_equals_float(json_object_get_double_member(e, "angle"), 30.0);
    JsonObject *cam = json_object_get_object_member(det, "camera");
    fail_unless_equals_float(json_object_get_double_member(cam, "fx"), 320.0);
    fail_unless_equals_float(json_object_get_double_member(cam, "cx"), 159.5);
    JsonObject *arm = json_array_get_object_element(json_object_get_array_member(det, "arms"), 0);
    JsonArray *p0 =
        json_array_get_array_element(json_object_get_array_member(arm, "centerline"), 0);
    fail_unless_equals_float(json_array_get_double_element(p0, 0), 32.0);
    fail_unless_equals_float(json_array_get_double_element(p0, 1), 24.0);
    /* Metric numbers do not change with the image size. */
    fail_unless_equals_float(json_object_get_double_member(arm, "distance_mm"), 52.0);
  }
  free_parsers(keep);
  g_unlink(out);
  g_free(out);
}
GST_END_TEST;

GST_START_TEST(test_anisotropic_scale_and_videoconvert) {
  gchar *out = tmp_file("sf-metajson-aniso.jsonl");
  std::string err = run_pipeline(
      std::string(
          "videotestsrc num-buffers=3 ! "
          "video/x-raw,format=RGB,width=640,height=480 ! sfmetatest ! videoconvert ! videoscale ! "
          "video/x-raw,format=I420,width=320,height=480 ! metajson location=") +
      out + " ! fakesink");
  fail_unless(err.empty(), "%s", err.c_str());
  std::vector<JsonParser *> keep;
  auto lines = read_lines(out, keep);
  fail_unless_equals_int(lines.size(), 3);
  JsonObject *e = first_ring_edge(lines[0]);
  /* Exact image of the ellipse (a=80, b=40, 30 deg) under x' = x/2: check that points of the
   * original map onto the new ellipse. */
  const double a = json_object_get_double_member(e, "a"), b = json_object_get_double_member(e, "b");
  const double th = json_object_get_double_member(e, "angle") * G_PI / 180.0;
  const double cx = json_object_get_double_member(e, "cx"),
               cy = json_object_get_double_member(e, "cy");
  fail_unless_equals_float(cx, 80.0);
  fail_unless_equals_float(cy, 240.0);
  for (int k = 0; k < 16; ++k) {
    const double t = k * G_PI / 8, t0 = 30.0 * G_PI / 180.0;
    double x = 160 + 80 * cos(t) * cos(t0) - 40 * sin(t) * sin(t0);
    double y = 240 + 80 * cos(t) * sin(t0) + 40 * sin(t) * cos(t0);
    x *= 0.5;
    const double u = (x - cx) * cos(th) + (y - cy) * sin(th);
    const double v = -(x - cx) * sin(th) + (y - cy) * cos(th);
    fail_unless(fabs(u * u / (a * a) + v * v / (b * b) - 1.0) < 1e-9, "point %d off", k);
  }
  free_parsers(keep);
  g_unlink(out);
  g_free(out);
}
GST_END_TEST;

GST_START_TEST(test_videocrop_with_crop_meta) {
  gchar *out = tmp_file("sf-metajson-crop.jsonl");
  std::string err = run_pipeline(
      std::string(
          "videotestsrc num-buffers=4 ! "
          "video/x-raw,format=RGB,width=640,height=480 ! sfmetatest ! "
          "videocrop left=100 top=50 right=20 bottom=10 ! metajson crop-meta=true location=") +
      out + " ! fakesink");
  fail_unless(err.empty(), "%s", err.c_str());
  std::vector<JsonParser *> keep;
  auto lines = read_lines(out, keep);
  fail_unless_equals_int(lines.size(), 4);
  JsonObject *det = json_object_get_object_member(lines[0], "detections");
  fail_unless_equals_int(json_object_get_int_member(det, "width"), 520);
  fail_unless_equals_int(json_object_get_int_member(det, "height"), 420);
  JsonObject *e = first_ring_edge(lines[0]);
  fail_unless_equals_float(json_object_get_double_member(e, "cx"), 160.0 - 100.0);
  fail_unless_equals_float(json_object_get_double_member(e, "cy"), 240.0 - 50.0);
  fail_unless_equals_float(json_object_get_double_member(e, "a"), 80.0);
  JsonObject *cam = json_object_get_object_member(det, "camera");
  fail_unless_equals_float(json_object_get_double_member(cam, "cx"), 319.5 - 100.0);
  free_parsers(keep);
  g_unlink(out);
  g_free(out);
}
GST_END_TEST;

GST_START_TEST(test_videocrop_copy_drops_rather_than_lies) {
  /* A copying videocrop (GStreamer 1.22) gives metas no crop offset: ours must be dropped,
   * never passed on with uncropped coordinates. */
  gchar *out = tmp_file("sf-metajson-crop2.jsonl");
  std::string err = run_pipeline(
      std::string("videotestsrc num-buffers=2 ! "
                  "video/x-raw,format=RGB,width=640,height=480 ! sfmetatest ! videocrop left=100 ! "
                  "metajson location=") +
      out + " ! fakesink");
  fail_unless(err.empty(), "%s", err.c_str());
  std::vector<JsonParser *> keep;
  auto lines = read_lines(out, keep);
  fail_unless_equals_int(lines.size(), 2);
  fail_unless(json_object_get_null_member(lines[0], "detections"));
  free_parsers(keep);
  g_unlink(out);
  g_free(out);
}
GST_END_TEST;

GST_START_TEST(test_truth_and_timing_fields) {
  gchar *out = tmp_file("sf-metajson-truth.jsonl");
  std::string err =
      run_pipeline(std::string("videotestsrc num-buffers=3 ! "
                               "video/x-raw,format=RGB,width=320,height=240,framerate=50/1 ! "
                               "sfmetatest with-truth=true ! "
                               "metajson location=") +
                   out + " ! fakesink");
  fail_unless(err.empty(), "%s", err.c_str());
  std::vector<JsonParser *> keep;
  auto lines = read_lines(out, keep);
  fail_unless_equals_int(lines.size(), 3);
  fail_unless_equals_int(json_object_get_int_member(lines[2], "pts"), 40 * GST_MSECOND);
  fail_unless_equals_int(json_object_get_int_member(lines[2], "running_time"), 40 * GST_MSECOND);
  fail_unless_equals_int(json_object_get_int_member(lines[2], "duration"), 20 * GST_MSECOND);
  JsonObject *truth = json_object_get_object_member(lines[0], "truth");
  fail_unless(truth != NULL);
  fail_unless(json_object_get_boolean_member(truth, "arm_in_view"));
  free_parsers(keep);
  g_unlink(out);
  g_free(out);
}
GST_END_TEST;

GST_START_TEST(test_empty_frames_property) {
  gchar *out = tmp_file("sf-metajson-empty.jsonl");
  std::string err = run_pipeline(std::string("videotestsrc num-buffers=5 ! "
                                             "metajson empty-frames=false location=") +
                                 out + " ! fakesink");
  fail_unless(err.empty(), "%s", err.c_str());
  std::vector<JsonParser *> keep;
  fail_unless_equals_int(read_lines(out, keep).size(), 0);
  err = run_pipeline(std::string("videotestsrc num-buffers=5 ! metajson location=") + out +
                     " ! fakesink");
  fail_unless_equals_int(read_lines(out, keep).size(), 5);
  free_parsers(keep);
  g_unlink(out);
  g_free(out);
}
GST_END_TEST;

GST_START_TEST(test_unwritable_location_is_a_clear_error) {
  std::string err = run_pipeline("videotestsrc num-buffers=5 ! "
                                 "metajson location=/nonexistent-dir/x.jsonl ! fakesink");
  fail_unless(err.find("/nonexistent-dir/x.jsonl") != std::string::npos, "%s", err.c_str());
}
GST_END_TEST;

GST_START_TEST(test_flushes_every_line) {
  gchar *out = tmp_file("sf-metajson-flush.jsonl");
  GstHarness *h =
      gst_harness_new_parse((std::string("sfmetatest ! metajson location=") + out).c_str());
  gst_harness_set_src_caps_str(h, "video/x-raw,format=GRAY8,width=16,height=16,framerate=1/1");
  for (int i = 0; i < 3; ++i) {
    GstBuffer *b = gst_buffer_new_allocate(NULL, 256, NULL);
    GST_BUFFER_PTS(b) = i * GST_SECOND;
    fail_unless_equals_int(gst_harness_push(h, b), GST_FLOW_OK);
    gst_buffer_unref(gst_harness_pull(h));
  }
  /* Still running: every line so far must already be on disk. */
  std::vector<JsonParser *> keep;
  fail_unless_equals_int(read_lines(out, keep).size(), 3);
  guint64 written = 0;
  GstElement *mj = gst_harness_find_element(h, "metajson");
  g_object_get(mj, "lines-written", &written, NULL);
  fail_unless_equals_int(written, 3);
  gst_object_unref(mj);
  free_parsers(keep);
  gst_harness_teardown(h);
  g_unlink(out);
  g_free(out);
}
GST_END_TEST;

static Suite *metajson_suite(void) {
  Suite *s = suite_create("metajson");
  TCase *tc = tcase_create("pipelines");
  tcase_set_timeout(tc, 120);
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_scaled_through_videoscale);
  tcase_add_test(tc, test_anisotropic_scale_and_videoconvert);
  tcase_add_test(tc, test_videocrop_with_crop_meta);
  tcase_add_test(tc, test_videocrop_copy_drops_rather_than_lies);
  tcase_add_test(tc, test_truth_and_timing_fields);
  tcase_add_test(tc, test_empty_frames_property);
  tcase_add_test(tc, test_unwritable_location_is_a_clear_error);
  tcase_add_test(tc, test_flushes_every_line);
  return s;
}

GST_CHECK_MAIN(metajson);
