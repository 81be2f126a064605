/* ringdetect element: metadata on rendered frames, pixels-only mode, calibration errors, odd
 * sizes and camera formats, frames untouched, a gst_parse_launch pipeline. */
/* C++ and OpenCV headers first: gstcheck.h defines a fail() macro that breaks <ios>. */
#include <cstring>
#include <string>

#include "ring_scene.h"

#include <glib/gstdio.h>
#include <gst/check/gstcheck.h>
#include <gst/check/gstharness.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>

static sftest::SceneParams scene(int w, int h) {
  sftest::SceneParams p;
  p.cam = sf::CameraModel::fromFov(w, h, 80);
  p.seed = 21;
  p.rings = sftest::armRings({-24, 3.5, 54}, {1, 0.12, 0.3}, 3, 20, 11, {0.1, 0.3, 1});
  return p;
}

/* An RGB buffer with GStreamer's stride (rows padded to 4 bytes). */
static GstBuffer *rgb_buffer(const cv::Mat &rgb) {
  GstVideoInfo info;
  gst_video_info_set_format(&info, GST_VIDEO_FORMAT_RGB, rgb.cols, rgb.rows);
  GstBuffer *buf = gst_buffer_new_allocate(NULL, GST_VIDEO_INFO_SIZE(&info), NULL);
  GstMapInfo map;
  gst_buffer_map(buf, &map, GST_MAP_WRITE);
  const int stride = GST_VIDEO_INFO_PLANE_STRIDE(&info, 0);
  for (int j = 0; j < rgb.rows; ++j)
    memcpy(map.data + (size_t)j * stride, rgb.ptr(j), rgb.cols * 3);
  gst_buffer_unmap(buf, &map);
  return buf;
}

static gchar *caps_string(const char *fmt, int w, int h) {
  return g_strdup_printf("video/x-raw,format=%s,width=%d,height=%d,framerate=30/1", fmt, w, h);
}

static std::string write_calibration(const sf::CameraModel &cam) {
  gchar *path = g_build_filename(g_get_tmp_dir(), "ringdetect-test-XXXXXX.yaml", NULL);
  gint fd = g_mkstemp(path);
  close(fd);
  sf::saveCameraModel(cam, path);
  std::string s(path);
  g_free(path);
  return s;
}

static guint count_rois(GstBuffer *buf) {
  guint n = 0;
  gpointer state = NULL;
  GstMeta *m;
  while ((m = gst_buffer_iterate_meta_filtered(buf, &state,
                                               GST_VIDEO_REGION_OF_INTEREST_META_API_TYPE)))
    ++n;
  return n;
}

GST_START_TEST(test_rings_with_pose) {
  const int W = 1920, H = 1080;
  sftest::SceneParams p = scene(W, H);
  std::vector<sftest::RingTruth> truth;
  const cv::Mat rgb = sftest::renderScene(p, &truth);
  const std::string calib = write_calibration(p.cam);
  GstHarness *h = gst_harness_new("ringdetect");
  g_object_set(h->element, "calibration", calib.c_str(), "ring-diameter", 15.0, "band-width", 3.0,
               NULL);
  gchar *caps = caps_string("RGB", W, H);
  gst_harness_set_src_caps_str(h, caps);
  g_free(caps);
  GstBuffer *in = rgb_buffer(rgb);
  GstBuffer *copy = gst_buffer_copy_deep(in);
  GstBuffer *out = gst_harness_push_and_pull(h, in);
  fail_unless(out != NULL);
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(out);
  fail_unless(m != NULL);
  fail_unless(m->camera.valid);
  fail_unless_equals_int(gst_sf_detection_meta_get_n_rings(m), 3);
  fail_unless_equals_int(count_rois(out), 3);
  for (guint i = 0; i < 3; ++i) {
    GstSfRing *r = gst_sf_detection_meta_get_ring(m, i);
    fail_unless(r->has_pose);
    fail_unless_equals_int(r->index, (gint)i);
    fail_unless_equals_int(r->n_edges, 2);
    fail_unless(r->track_id > 0);
    const cv::Vec3d c(r->center[0], r->center[1], r->center[2]);
    /* Goal: 0.3 mm RMS; one ring of one frame is allowed 3x that. */
    fail_unless(cv::norm(c - p.rings[i].center) < 0.9, "ring %u centre off by %f mm", i,
                cv::norm(c - p.rings[i].center));
    fail_unless(r->confidence > 0.5 && r->confidence <= 1.0);
    fail_unless(r->inlier_ratio > 0.5 && r->arc_fraction > 0.2);
    /* The centre covariance: present, positive definite, of a plausible size (the NEES against
     * the truth is measured by bench_ringdetect, not per ring here). */
    fail_unless(r->has_covariance);
    const double *q = r->center_cov;
    const cv::Matx33d C(q[0], q[1], q[2], q[1], q[3], q[4], q[2], q[4], q[5]);
    cv::Vec3d ev;
    cv::eigen(cv::Mat(C), ev);
    fail_unless(ev[2] > 0, "ring %u covariance not positive definite (%g)", i, ev[2]);
    fail_unless(std::sqrt(ev[0]) > 0.005 && std::sqrt(ev[0]) < 5.0, "ring %u sigma_max %g mm", i,
                std::sqrt(ev[0]));
  }
  /* Frames pass untouched. */
  GstMapInfo a, b;
  gst_buffer_map(out, &a, GST_MAP_READ);
  gst_buffer_map(copy, &b, GST_MAP_READ);
  fail_unless(a.size == b.size && memcmp(a.data, b.data, a.size) == 0);
  gst_buffer_unmap(out, &a);
  gst_buffer_unmap(copy, &b);
  gst_buffer_unref(copy);
  std::vector<cv::Vec3d> centres;
  for (guint i = 0; i < 3; ++i) {
    const GstSfRing *r = gst_sf_detection_meta_get_ring(m, i);
    centres.emplace_back(r->center[0], r->center[1], r->center[2]);
  }
  gst_buffer_unref(out);
  gst_harness_teardown(h);
  /* outline-weight reaches the detector: the same frame through a fresh element with 12 px gives
   * the same rings, as accurate, at (slightly) other centres. */
  h = gst_harness_new("ringdetect");
  g_object_set(h->element, "calibration", calib.c_str(), "ring-diameter", 15.0, "band-width", 3.0,
               "outline-weight", 12.0, NULL);
  caps = caps_string("RGB", W, H);
  gst_harness_set_src_caps_str(h, caps);
  g_free(caps);
  out = gst_harness_push_and_pull(h, rgb_buffer(rgb));
  m = gst_buffer_get_sf_detection_meta(out);
  fail_unless(m != NULL);
  fail_unless_equals_int(gst_sf_detection_meta_get_n_rings(m), 3);
  bool moved = false;
  for (guint i = 0; i < 3; ++i) {
    const GstSfRing *r = gst_sf_detection_meta_get_ring(m, i);
    fail_unless(r->has_pose);
    const cv::Vec3d c(r->center[0], r->center[1], r->center[2]);
    fail_unless(cv::norm(c - p.rings[i].center) < 0.9, "ring %u centre off by %f mm", i,
                cv::norm(c - p.rings[i].center));
    moved = moved || cv::norm(c - centres[i]) > 0;
  }
  fail_unless(moved, "outline-weight changed no ring centre");
  gst_buffer_unref(out);
  gst_harness_teardown(h);
  g_unlink(calib.c_str());
}
GST_END_TEST;

GST_START_TEST(test_pixels_only_and_formats) {
  const int W = 1920, H = 1080;
  sftest::SceneParams p = scene(W, H);
  const cv::Mat rgb = sftest::renderScene(p, NULL);
  guint n_rgb = 0;
  {
    GstHarness *h = gst_harness_new("ringdetect");
    gchar *caps = caps_string("RGB", W, H);
    gst_harness_set_src_caps_str(h, caps);
    g_free(caps);
    GstBuffer *out = gst_harness_push_and_pull(h, rgb_buffer(rgb));
    GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(out);
    fail_unless(m != NULL);
    fail_if(m->camera.valid);
    n_rgb = gst_sf_detection_meta_get_n_rings(m);
    fail_unless_equals_int(n_rgb, 3);
    for (guint i = 0; i < n_rgb; ++i)
      fail_if(gst_sf_detection_meta_get_ring(m, i)->has_pose ||
              gst_sf_detection_meta_get_ring(m, i)->has_covariance);
    gst_buffer_unref(out);
    gst_harness_teardown(h);
  }
  {
    /* UYVY straight from a capture card (read in place, chroma at half horizontal resolution):
     * the same rings as from RGB. (The first element lost the side-on base ring of this scene
     * in UYVY and this checked "all but one"; the thirteenth session found all three, with and
     * without greennessYuv's luma-placed chroma.) */
    GstHarness *h = gst_harness_new("ringdetect");
    gchar *caps = caps_string("UYVY", W, H);
    gst_harness_set_src_caps_str(h, caps);
    g_free(caps);
    std::vector<std::uint8_t> uyvy = sftest::toUyvy(rgb, W * 2);
    GstBuffer *buf = gst_buffer_new_memdup(uyvy.data(), uyvy.size());
    GstBuffer *out = gst_harness_push_and_pull(h, buf);
    GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(out);
    fail_unless(m != NULL);
    fail_unless_equals_int(gst_sf_detection_meta_get_n_rings(m), n_rgb);
    std::vector<GstSfRing> alone;
    for (guint i = 0; i < n_rgb; ++i)
      alone.push_back(*gst_sf_detection_meta_get_ring(m, i));
    gst_buffer_unref(out);
    gst_harness_teardown(h);
    /* The capture scripts' order (pipelines/lib.sh sf_analysis): ringdetect reads the camera's
     * UYVY in place, then videoconvert, despecular (in place) and svmdetect run on RGB. The
     * rings must reach the end of that chain unchanged, beside svmdetect's arm. */
    h = gst_harness_new_parse(
        "ringdetect ! videoconvert ! video/x-raw,format=RGB ! despecular ! svmdetect");
    caps = caps_string("UYVY", W, H);
    gst_harness_set_src_caps_str(h, caps);
    g_free(caps);
    out = gst_harness_push_and_pull(h, gst_buffer_new_memdup(uyvy.data(), uyvy.size()));
    fail_unless(out != NULL);
    m = gst_buffer_get_sf_detection_meta(out);
    fail_unless(m != NULL);
    fail_unless_equals_int(gst_sf_detection_meta_get_n_rings(m), n_rgb);
    for (guint i = 0; i < n_rgb; ++i) {
      const GstSfRing *r = gst_sf_detection_meta_get_ring(m, i);
      fail_unless(r->n_edges == alone[i].n_edges && r->index == alone[i].index);
      fail_unless(r->edges[0].cx == alone[i].edges[0].cx && r->edges[0].cy == alone[i].edges[0].cy);
    }
    gst_buffer_unref(out);
    gst_harness_teardown(h);
  }
}
GST_END_TEST;

/* A buffer of toI420's or toNv12's bytes, their strides told to GStreamer through a video meta. */
static GstBuffer *planar_buffer(const std::vector<std::uint8_t> &bytes, GstVideoFormat format,
                                int W, int H, int ys, int cs) {
  GstBuffer *buf = gst_buffer_new_memdup(bytes.data(), bytes.size());
  const gsize c0 = (gsize)ys * H;
  gsize offset[GST_VIDEO_MAX_PLANES] = {0, c0, c0 + (gsize)cs * ((H + 1) / 2), 0};
  gint stride[GST_VIDEO_MAX_PLANES] = {ys, cs, cs, 0};
  gst_buffer_add_video_meta_full(buf, GST_VIDEO_FRAME_FLAG_NONE, format, W, H,
                                 format == GST_VIDEO_FORMAT_I420 ? 3 : 2, offset, stride);
  return buf;
}

/* Edge-ellipse centres of one NV12 frame through ringdetect (with calibration) under the given
 * caps, ring by ring and edge by edge. */
static std::vector<cv::Point2d> nv12_edge_centres(const std::string &calib, const char *caps,
                                                  const std::vector<std::uint8_t> &nv12, int ys,
                                                  int cs, int W, int H) {
  GstHarness *h = gst_harness_new("ringdetect");
  g_object_set(h->element, "calibration", calib.c_str(), "ring-diameter", 15.0, "band-width", 3.0,
               NULL);
  gst_harness_set_src_caps_str(h, caps);
  GstBuffer *out =
      gst_harness_push_and_pull(h, planar_buffer(nv12, GST_VIDEO_FORMAT_NV12, W, H, ys, cs));
  std::vector<cv::Point2d> c;
  GstSfDetectionMeta *m = out ? gst_buffer_get_sf_detection_meta(out) : NULL;
  for (guint i = 0; m && i < gst_sf_detection_meta_get_n_rings(m); ++i) {
    const GstSfRing *r = gst_sf_detection_meta_get_ring(m, i);
    for (guint k = 0; k < r->n_edges; ++k)
      c.emplace_back(r->edges[k].cx, r->edges[k].cy);
  }
  if (out)
    gst_buffer_unref(out);
  gst_harness_teardown(h);
  return c;
}

/* The caps' chroma-site reaches the detector: NV12 whose chroma is each 2x2 cell's mean (sited
 * in the cell's centre, chroma-site jpeg, as JPEG decoders give it). Read with that siting, the
 * band edges must come out nearer the truth than read as MPEG-2 (the default when the caps do
 * not say), summed over the scene's edges. GStreamer 1.22.0's gst_video_info_from_caps drops the
 * chroma-site of caps without colorimetry; the element must still see it. */
GST_START_TEST(test_chroma_site_from_caps) {
  const int W = 1920, H = 1080;
  sftest::SceneParams p = scene(W, H);
  std::vector<sftest::RingTruth> truth;
  const cv::Mat rgb = sftest::renderScene(p, &truth);
  const std::string calib = write_calibration(p.cam);
  int ys = 0, cs = 0;
  const std::vector<std::uint8_t> nv12 = sftest::toNv12(rgb, ys, cs, sftest::Chroma420::Box);
  auto run = [&](const char *extra) {
    gchar *caps =
        g_strdup_printf("video/x-raw,format=NV12,width=%d,height=%d,framerate=30/1%s", W, H, extra);
    std::vector<cv::Point2d> c = nv12_edge_centres(calib, caps, nv12, ys, cs, W, H);
    g_free(caps);
    return c;
  };
  /* Sum over the detected edges of the distance to the nearer true edge of the nearest ring. */
  auto error = [&](const std::vector<cv::Point2d> &c) {
    double sum = 0;
    for (const cv::Point2d &q : c) {
      double best = 1e9;
      for (const auto &t : truth)
        for (const auto &e : t.edges)
          best = std::min(best, std::hypot(q.x - e.cx, q.y - e.cy));
      sum += best;
    }
    return sum;
  };
  const std::vector<cv::Point2d> jpeg = run(",chroma-site=jpeg,colorimetry=bt601");
  const std::vector<cv::Point2d> mpeg2 = run(",chroma-site=mpeg2,colorimetry=bt601");
  const std::vector<cv::Point2d> unsaid = run(",colorimetry=bt601");
  fail_unless_equals_int(jpeg.size(), 6);
  fail_unless_equals_int(mpeg2.size(), 6);
  fail_unless(unsaid == mpeg2, "caps without chroma-site are read as MPEG-2");
  const double ej = error(jpeg), em = error(mpeg2);
  std::printf("box-averaged NV12, edge centre error summed over 6 edges: chroma-site jpeg %.3f px, "
              "read as mpeg2 %.3f px\n",
              ej, em);
  fail_unless(ej < em, "jpeg %f px, mpeg2 %f px", ej, em);
  /* Without colorimetry in the caps (GStreamer 1.22.0's default replaces the chroma-site). */
  const std::vector<cv::Point2d> jpeg_only = run(",chroma-site=jpeg");
  const std::vector<cv::Point2d> plain = run("");
  fail_unless_equals_int(jpeg_only.size(), 6);
  fail_unless(jpeg_only != plain, "chroma-site=jpeg is read without colorimetry too");
  g_unlink(calib.c_str());
}
GST_END_TEST;

/* Full-range YUV (jpegdec's colorimetry 1:4:0:0, a V4L2 MJPEG camera) is read as full range: a
 * dark scene (the RGB frame x 0.15, band G ~ 26 DN; two of its three rings are found in RGB) in
 * full-range I420 gives the RGB frame's rings with the caps' range, and loses them read as
 * limited range (luma 16 and below is black there, so the dark bands fall under val-min). */
GST_START_TEST(test_full_range_yuv) {
  const int W = 1920, H = 1080;
  sftest::SceneParams p = scene(W, H);
  cv::Mat rgb;
  sftest::renderScene(p, NULL).convertTo(rgb, CV_8UC3, 0.15);
  auto rings = [&](const char *fmt, const char *extra, GstBuffer *buf) {
    GstHarness *h = gst_harness_new("ringdetect");
    gchar *caps = g_strdup_printf("video/x-raw,format=%s,width=%d,height=%d,framerate=30/1%s", fmt,
                                  W, H, extra);
    gst_harness_set_src_caps_str(h, caps);
    g_free(caps);
    GstBuffer *out = gst_harness_push_and_pull(h, buf);
    const guint n = out ? gst_sf_buffer_get_n_rings(out) : 0;
    if (out)
      gst_buffer_unref(out);
    gst_harness_teardown(h);
    return n;
  };
  const guint n_rgb = rings("RGB", "", rgb_buffer(rgb));
  fail_unless(n_rgb >= 2, "the dark RGB frame gives %u rings", n_rgb);
  int ys = 0, cs = 0;
  const std::vector<std::uint8_t> i420 =
      sftest::toI420(rgb, ys, cs, sftest::Chroma420::Mpeg2Filtered, true);
  auto buffer = [&]() { return planar_buffer(i420, GST_VIDEO_FORMAT_I420, W, H, ys, cs); };
  const guint n_full = rings("I420", ",chroma-site=mpeg2,colorimetry=1:4:0:0", buffer());
  const guint n_limited = rings("I420", ",chroma-site=mpeg2,colorimetry=bt601", buffer());
  std::printf("dark scene: RGB %u rings, full-range I420 %u, the same read as limited range %u\n",
              n_rgb, n_full, n_limited);
  fail_unless_equals_int(n_full, n_rgb);
  fail_unless(n_limited < n_rgb, "read as limited range the dark rings must be lost (%u)",
              n_limited);
}
GST_END_TEST;

GST_START_TEST(test_calibration_size_mismatch_is_an_error) {
  sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 80);
  const std::string calib = write_calibration(cam);
  GstHarness *h = gst_harness_new("ringdetect");
  g_object_set(h->element, "calibration", calib.c_str(), NULL);
  gst_harness_set_src_caps_str(h, "video/x-raw,format=RGB,width=640,height=480,framerate=30/1");
  cv::Mat black(480, 640, CV_8UC3, cv::Scalar(0, 0, 0));
  fail_unless(gst_harness_push(h, rgb_buffer(black)) != GST_FLOW_OK);
  gst_harness_teardown(h);
  /* A missing file is an error too. */
  h = gst_harness_new("ringdetect");
  g_object_set(h->element, "calibration", "/nonexistent/cam.yaml", NULL);
  gst_harness_set_src_caps_str(h, "video/x-raw,format=RGB,width=640,height=480,framerate=30/1");
  fail_unless(gst_harness_push(h, rgb_buffer(black)) != GST_FLOW_OK);
  gst_harness_teardown(h);
  g_unlink(calib.c_str());
}
GST_END_TEST;

GST_START_TEST(test_odd_sizes_and_no_rings) {
  const int sizes[][2] = {{1, 1}, {321, 241}, {2, 3}};
  for (const auto &s : sizes) {
    GstHarness *h = gst_harness_new("ringdetect");
    gchar *caps = caps_string("RGB", s[0], s[1]);
    gst_harness_set_src_caps_str(h, caps);
    g_free(caps);
    cv::Mat green(s[1], s[0], CV_8UC3, cv::Scalar(40, 175, 75));
    GstBuffer *out = gst_harness_push_and_pull(h, rgb_buffer(green));
    fail_unless(out != NULL);
    GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(out);
    fail_unless(m != NULL);
    fail_unless_equals_int(gst_sf_detection_meta_get_n_rings(m), 0);
    gst_buffer_unref(out);
    gst_harness_teardown(h);
  }
  /* 321 px wide RGB with a ring in it, and I420 / NV12 of odd size. */
  sftest::SceneParams p;
  p.cam = sf::CameraModel::fromFov(321, 241, 80);
  p.rings = sftest::armRings({-8, 1, 40}, {1, 0.1, 0.3}, 2, 18, 10, {0, 0.3, 1});
  const cv::Mat rgb = sftest::renderScene(p, NULL);
  GstHarness *h = gst_harness_new("ringdetect");
  gst_harness_set_src_caps_str(h, "video/x-raw,format=RGB,width=321,height=241,framerate=30/1");
  GstBuffer *out = gst_harness_push_and_pull(h, rgb_buffer(rgb));
  fail_unless(gst_sf_buffer_get_n_rings(out) >= 1);
  gst_buffer_unref(out);
  gst_harness_teardown(h);
  for (const char *fmt : {"I420", "NV12"}) {
    h = gst_harness_new("ringdetect");
    gchar *caps = caps_string(fmt, 321, 241);
    gst_harness_set_src_caps_str(h, caps);
    g_free(caps);
    GstVideoInfo info;
    gst_video_info_set_format(&info, gst_video_format_from_string(fmt), 321, 241);
    GstBuffer *buf = gst_buffer_new_allocate(NULL, GST_VIDEO_INFO_SIZE(&info), NULL);
    gst_buffer_memset(buf, 0, 128, GST_VIDEO_INFO_SIZE(&info));
    out = gst_harness_push_and_pull(h, buf);
    fail_unless(out != NULL);
    fail_unless_equals_int(gst_sf_buffer_get_n_rings(out), 0);
    gst_buffer_unref(out);
    gst_harness_teardown(h);
  }
}
GST_END_TEST;

GST_START_TEST(test_pipeline_and_live_properties) {
  GError *err = NULL;
  GstElement *pipe = gst_parse_launch(
      "videotestsrc num-buffers=10 pattern=ball ! "
      "video/x-raw,format=BGRx,width=320,height=240 ! ringdetect name=rd ! metajson location=- "
      "empty-frames=false ! fakesink",
      &err);
  fail_unless(pipe != NULL && err == NULL);
  GstElement *rd = gst_bin_get_by_name(GST_BIN(pipe), "rd");
  gboolean track = FALSE;
  g_object_get(rd, "track-edges", &track, NULL);
  fail_unless(track, "track-edges is on by default");
  gboolean cfl = FALSE;
  g_object_get(rd, "chroma-from-luma", &cfl, NULL);
  fail_unless(cfl, "chroma-from-luma is on by default");
  gst_element_set_state(pipe, GST_STATE_PLAYING);
  /* Thresholds change while playing. */
  g_object_set(rd, "hue-min", 90.0, "sat-min", 0.4, "ransac-iterations", 32, "track-edges", FALSE,
               NULL);
  GstMessage *msg =
      gst_bus_timed_pop_filtered(GST_ELEMENT_BUS(pipe), 20 * GST_SECOND,
                                 (GstMessageType)(GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
  fail_unless(msg != NULL && GST_MESSAGE_TYPE(msg) == GST_MESSAGE_EOS);
  gst_message_unref(msg);
  gdouble hue;
  g_object_get(rd, "hue-min", &hue, NULL);
  fail_unless_equals_float(hue, 90.0);
  g_object_get(rd, "track-edges", &track, NULL);
  fail_unless(!track);
  g_object_set(rd, "chroma-from-luma", FALSE, NULL);
  g_object_get(rd, "chroma-from-luma", &cfl, NULL);
  fail_unless(!cfl);
  gdouble ow = -1;
  g_object_get(rd, "outline-weight", &ow, NULL);
  fail_unless_equals_float(ow, 0.0);
  g_object_set(rd, "outline-weight", 12.0, NULL);
  g_object_get(rd, "outline-weight", &ow, NULL);
  fail_unless_equals_float(ow, 12.0);
  gst_element_set_state(pipe, GST_STATE_NULL);
  gst_object_unref(rd);
  gst_object_unref(pipe);
}
GST_END_TEST;

static Suite *ringdetect_suite(void) {
  Suite *s = suite_create("ringdetect");
  TCase *tc = tcase_create("general");
  tcase_set_timeout(tc, 120);
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_rings_with_pose);
  tcase_add_test(tc, test_pixels_only_and_formats);
  tcase_add_test(tc, test_chroma_site_from_caps);
  tcase_add_test(tc, test_full_range_yuv);
  tcase_add_test(tc, test_calibration_size_mismatch_is_an_error);
  tcase_add_test(tc, test_odd_sizes_and_no_rings);
  tcase_add_test(tc, test_pipeline_and_live_properties);
  return s;
}

GST_CHECK_MAIN(ringdetect);
