/* Detection and truth metas: API, copy, scale transform, JSON round trip and parse errors. */
#include <gst/check/gstcheck.h>
#include <gst/stiffflop/stiffflop.h>

#include <cmath>
#include <cstring>
#include <string>

static GstSfDetectionMeta *make_meta(GstBuffer *buf) {
  GstSfDetectionMeta *m = gst_buffer_add_sf_detection_meta(buf, 640, 480);
  GstSfCameraModel cam = {};
  cam.valid = TRUE;
  cam.width = 640;
  cam.height = 480;
  cam.fx = 700.125;
  cam.fy = 701.5;
  cam.cx = 319.5;
  cam.cy = 239.5;
  cam.dist[0] = -0.125;
  gst_sf_detection_meta_set_camera(m, &cam);
  GstSfRing r;
  gst_sf_ring_init(&r);
  r.index = 2;
  r.track_id = 7;
  r.n_edges = 2;
  r.edges[0] = {100.25, 200.5, 40.0, 20.0, 30.0};
  r.edges[1] = {104.25, 200.5, 40.0, 20.0, 30.0};
  r.fit_residual_px = 0.05;
  r.inlier_ratio = 0.97;
  r.arc_fraction = 0.6;
  r.confidence = 0.88;
  r.has_pose = TRUE;
  r.center[0] = 1.5;
  r.center[1] = -2.25;
  r.center[2] = 61.0;
  r.normal[2] = -1.0;
  r.alt_center[2] = 61.0;
  r.alt_normal[0] = 1.0;
  r.has_covariance = TRUE;
  const double cov[6] = {0.01, 0.002, -0.003, 0.02, 0.001, 0.25};
  std::copy(cov, cov + 6, r.center_cov);
  gst_sf_detection_meta_add_ring(m, &r);

  double cl[6] = {10, 20, 30, 40, 50, 60}, d[3] = {30, 31, 32}, c3[9] = {0, 1, 2, 3, 4, 5, 6, 7, 8};
  float scores[6] = {1.5f, -2.0f, 0.25f, 3.0f, -1.0f, 0.0f};
  GstSfArm arm = {};
  arm.patch_width = arm.patch_height = arm.stride_x = arm.stride_y = 25;
  arm.origin_x = 2;
  arm.origin_y = 3;
  arm.grid_cols = 3;
  arm.grid_rows = 2;
  arm.scores = scores;
  arm.n_points = 3;
  arm.centerline = cl;
  arm.diameter_px = d;
  arm.has_3d = TRUE;
  arm.centerline_3d = c3;
  arm.distance_mm = 55.5;
  arm.confidence = 0.75;
  arm.plausibility = 0.5;
  gst_sf_detection_meta_add_arm(m, &arm);
  double T[16] = {0, -1, 0, 10, 1, 0, 0, 20, 0, 0, 1, 30, 0, 0, 0, 1};
  gst_sf_detection_meta_set_registration(m, GST_SF_REGISTRATION_OK, "fine", "sf_base", T, 123456789,
                                         4000000);
  return m;
}

GST_START_TEST(test_add_get) {
  GstBuffer *buf = gst_buffer_new();
  fail_unless(gst_buffer_get_sf_detection_meta(buf) == NULL);
  GstSfDetectionMeta *m = make_meta(buf);
  fail_unless(gst_buffer_get_sf_detection_meta(buf) == m);
  fail_unless(gst_buffer_get_or_add_sf_detection_meta(buf, 1, 1) == m);
  fail_unless_equals_int(gst_sf_detection_meta_get_n_rings(m), 1);
  fail_unless_equals_int(gst_sf_detection_meta_get_ring(m, 0)->index, 2);
  fail_unless_equals_int(gst_sf_detection_meta_get_n_arms(m), 1);
  GstSfArm *a = gst_sf_detection_meta_get_arm(m, 0);
  fail_unless_equals_float(a->scores[3], 3.0);
  fail_unless_equals_string(m->frame, "camera");
  fail_unless_equals_string(gst_sf_buffer_get_registration_status(buf), "ok");
  gdouble x, y, z;
  fail_unless(gst_sf_buffer_get_ring_center(buf, 0, FALSE, &x, &y, &z));
  fail_unless_equals_float(z, 61.0);
  fail_if(gst_sf_buffer_get_ring_center(buf, 0, TRUE, &x, &y, &z)); /* not registered */
  fail_if(gst_sf_buffer_get_ring_center(buf, 1, FALSE, &x, &y, &z));
  gst_buffer_unref(buf);
}
GST_END_TEST;

GST_START_TEST(test_status_strings) {
  for (int s = GST_SF_REGISTRATION_NONE; s <= GST_SF_REGISTRATION_ERROR; ++s) {
    GstSfRegistrationStatus back;
    fail_unless(gst_sf_registration_status_from_string(
        gst_sf_registration_status_to_string((GstSfRegistrationStatus)s), &back));
    fail_unless_equals_int(back, s);
  }
  GstSfRegistrationStatus st;
  fail_if(gst_sf_registration_status_from_string("bogus", &st));
}
GST_END_TEST;

GST_START_TEST(test_copy_is_deep) {
  GstBuffer *buf = gst_buffer_new();
  make_meta(buf);
  GstBuffer *copy = gst_buffer_copy(buf);
  GstSfDetectionMeta *a = gst_buffer_get_sf_detection_meta(buf);
  GstSfDetectionMeta *b = gst_buffer_get_sf_detection_meta(copy);
  fail_unless(b != NULL && b != a);
  fail_unless(gst_sf_detection_meta_get_arm(b, 0)->centerline !=
              gst_sf_detection_meta_get_arm(a, 0)->centerline);
  gchar *ja = gst_sf_detection_meta_to_json(a);
  gchar *jb = gst_sf_detection_meta_to_json(b);
  fail_unless_equals_string(ja, jb);
  g_free(ja);
  g_free(jb);
  gst_buffer_unref(buf); /* the copy must survive its source */
  fail_unless_equals_float(gst_sf_detection_meta_get_arm(b, 0)->centerline[5], 60.0);
  gst_buffer_unref(copy);
}
GST_END_TEST;

GST_START_TEST(test_json_round_trip) {
  GstBuffer *buf = gst_buffer_new();
  GST_BUFFER_PTS(buf) = 40 * GST_MSECOND;
  make_meta(buf);
  GstSfTruthMeta *t = gst_buffer_add_sf_truth_meta(buf, 640, 480);
  t->frame_number = 3;
  t->arm_in_view = TRUE;
  t->arm_diameter_mm = 14.0;
  double bb[6] = {0, 0, 50, 1, 2, 60}, bpx[4] = {320, 240, 330.5, 250.25};
  gst_sf_truth_meta_set_backbone(t, 2, bb, bpx);
  GstSfTruthRing tr = {};
  tr.index = 1;
  tr.center[2] = 55;
  tr.normal[1] = 1;
  tr.edges[0] = {1, 2, 3, 2, 10};
  tr.visible_fraction = 0.5;
  tr.in_view = TRUE;
  gst_sf_truth_meta_add_ring(t, &tr);
  GstSfTruthConnector c = {};
  c.index = 1;
  c.commanded[2] = 40;
  c.actual[0] = 5;
  c.actual[2] = 40;
  gst_sf_truth_meta_add_connector(t, &c);
  t->perturbation_mm = 5.0;

  gchar *j1 = gst_sf_buffer_to_json(buf, 3, 40 * GST_MSECOND);
  GstBuffer *back = gst_buffer_new();
  GError *err = NULL;
  fail_unless(gst_sf_buffer_add_meta_from_json(back, j1, &err), "%s", err ? err->message : "");
  gchar *j2 = gst_sf_buffer_to_json(back, 3, 40 * GST_MSECOND);
  fail_unless_equals_string(j1, j2);
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(back);
  fail_unless_equals_float(m->registration.transform[3], 10.0);
  fail_unless_equals_float(gst_sf_detection_meta_get_ring(m, 0)->edges[1].cx, 104.25);
  fail_unless(gst_sf_detection_meta_get_ring(m, 0)->has_covariance);
  fail_unless_equals_float(gst_sf_detection_meta_get_ring(m, 0)->center_cov[5], 0.25);
  fail_unless_equals_int(GST_BUFFER_PTS(back), 40 * GST_MSECOND);
  fail_unless_equals_float(gst_buffer_get_sf_truth_meta(back)->perturbation_mm, 5.0);
  g_free(j1);
  g_free(j2);
  gst_buffer_unref(back);
  gst_buffer_unref(buf);
}
GST_END_TEST;

GST_START_TEST(test_json_missing_values_are_null) {
  GstBuffer *buf = gst_buffer_new();
  GstSfDetectionMeta *m = gst_buffer_add_sf_detection_meta(buf, 10, 10);
  GstSfRing r;
  gst_sf_ring_init(&r);
  r.n_edges = 1;
  r.edges[0] = {1, 1, 1, 1, 0};
  r.fit_residual_px = NAN; /* JSON has no NaN */
  gst_sf_detection_meta_add_ring(m, &r);
  gchar *j = gst_sf_detection_meta_to_json(m);
  fail_unless(strstr(j, "\"fit_residual_px\":null") != NULL, "%s", j);
  fail_unless(strstr(j, "\"center\":null") != NULL, "%s", j); /* no pose: no number */
  fail_unless(strstr(j, "\"center_cov\":null") != NULL, "%s", j);
  fail_unless(strstr(j, "\"camera\":null") != NULL, "%s", j);
  fail_unless(strstr(j, "\"status\":\"none\"") != NULL, "%s", j);
  g_free(j);
  gst_buffer_unref(buf);
}
GST_END_TEST;

static void expect_parse_error(const char *json, const char *needle) {
  GstBuffer *buf = gst_buffer_new();
  GError *err = NULL;
  fail_if(gst_sf_buffer_add_meta_from_json(buf, json, &err), "accepted: %s", json);
  fail_unless(err != NULL);
  fail_unless(strstr(err->message, needle) != NULL, "'%s' does not mention '%s'", err->message,
              needle);
  g_error_free(err);
  gst_buffer_unref(buf);
}

GST_START_TEST(test_json_errors) {
  expect_parse_error("{", "");
  expect_parse_error("[1,2]", "object");
  expect_parse_error("{\"schema_version\": 99, \"detections\": null}", "schema_version");
  expect_parse_error("{\"schema_version\": 1}", "detections");
  expect_parse_error("{\"schema_version\": 1, \"detections\": {\"rings\": [{\"center\": [1, 2]}]}}",
                     "center");
  expect_parse_error("{\"schema_version\": 1, \"detections\": {\"rings\": 5}}", "rings");
  expect_parse_error(
      "{\"schema_version\": 1, \"detections\": {\"registration\": {\"status\": \"maybe\"}}}",
      "status");
  expect_parse_error("{\"schema_version\": 1, \"detections\": {\"arms\": [{\"patches\": "
                     "{\"cols\": 2, \"rows\": 2, \"scores\": [1]}}]}}",
                     "scores");
  expect_parse_error("{\"schema_version\": 1, \"detections\": {\"width\": \"wide\"}}", "width");
  // The error domain's name is what bindings show (GLib.Error.domain).
  fail_unless_equals_string(g_quark_to_string(GST_SF_JSON_ERROR), "gst-sf-json-error-quark");
}
GST_END_TEST;

GST_START_TEST(test_roi_metas) {
  GstBuffer *buf = gst_buffer_new();
  GstSfDetectionMeta *m = make_meta(buf);
  gst_sf_buffer_add_ring_roi(buf, gst_sf_detection_meta_get_ring(m, 0));
  gst_sf_buffer_add_arm_roi(buf, gst_sf_detection_meta_get_arm(m, 0));
  GstVideoRegionOfInterestMeta *ring = gst_buffer_get_video_region_of_interest_meta_id(buf, 0);
  guint n = 0;
  gpointer state = NULL;
  GstMeta *meta;
  gboolean saw_ring = FALSE, saw_arm = FALSE;
  (void)ring;
  while ((meta = gst_buffer_iterate_meta_filtered(buf, &state,
                                                  GST_VIDEO_REGION_OF_INTEREST_META_API_TYPE))) {
    GstVideoRegionOfInterestMeta *roi = (GstVideoRegionOfInterestMeta *)meta;
    n++;
    if (roi->roi_type == g_quark_from_string("ring-marker")) {
      saw_ring = TRUE;
      GstStructure *s = gst_video_region_of_interest_meta_get_param(roi, "ring-marker");
      fail_unless(s != NULL);
      gint idx;
      fail_unless(gst_structure_get_int(s, "index", &idx));
      fail_unless_equals_int(idx, 2);
      /* The box covers both edge ellipses. */
      fail_unless(roi->x <= 100 - 36 && roi->x + roi->w >= 104 + 36);
    } else if (roi->roi_type == g_quark_from_string("arm")) {
      saw_arm = TRUE;
      GstStructure *s = gst_video_region_of_interest_meta_get_param(roi, "arm");
      gdouble d;
      fail_unless(gst_structure_get_double(s, "distance-mm", &d));
      fail_unless_equals_float(d, 55.5);
    }
  }
  fail_unless_equals_int(n, 2);
  fail_unless(saw_ring && saw_arm);
  gst_buffer_unref(buf);
}
GST_END_TEST;

static Suite *detection_meta_suite(void) {
  Suite *s = suite_create("detection-meta");
  TCase *tc = tcase_create("general");
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_add_get);
  tcase_add_test(tc, test_status_strings);
  tcase_add_test(tc, test_copy_is_deep);
  tcase_add_test(tc, test_json_round_trip);
  tcase_add_test(tc, test_json_missing_values_are_null);
  tcase_add_test(tc, test_json_errors);
  tcase_add_test(tc, test_roi_metas);
  return s;
}

GST_CHECK_MAIN(detection_meta);
