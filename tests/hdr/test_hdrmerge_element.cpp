/* hdrmerge element: two harnesses (one per sink pad), the alternating single-input mode,
 * formats with padded strides, metadata, latency, and the degraded modes (EOS on one pad,
 * a starved pad in a live pipeline, wildly different time stamps, mismatched sizes). The
 * expected pixels are computed with the algorithm library on the same frames. */
/* OpenCV and the C++ library before gstcheck.h: check's macros clash with <ostream>. */
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "exposure_pairs.h"
#include "hdr/hdr_merge.h"

#include <gst/check/gstcheck.h>
#include <gst/check/gstharness.h>
#include <gst/stiffflop/stiffflop.h>
#include <gst/video/video.h>

namespace {

const int W = 61, H = 37; /* odd width: RGB/BGR strides are padded to 4 bytes */

std::string capsFor(const char *format, int fps_n = 25, int w = W, int h = H) {
  return std::string("video/x-raw,format=") + format + ",width=" + std::to_string(w) +
         ",height=" + std::to_string(h) + ",framerate=" + std::to_string(fps_n) + "/1";
}

GstVideoFormat formatOf(const char *name) {
  return gst_video_format_from_string(name);
}

int colorOffset(GstVideoFormat f) {
  return (f == GST_VIDEO_FORMAT_xRGB || f == GST_VIDEO_FORMAT_xBGR) ? 1 : 0;
}

bool isRgbOrder(GstVideoFormat f) {
  return f == GST_VIDEO_FORMAT_RGB || f == GST_VIDEO_FORMAT_RGBx || f == GST_VIDEO_FORMAT_xRGB;
}

int channelsOf(GstVideoFormat f) {
  return (f == GST_VIDEO_FORMAT_RGB || f == GST_VIDEO_FORMAT_BGR) ? 3 : 4;
}

/* A BGR test image in the given format's packed layout (tight rows). */
cv::Mat inLayout(const cv::Mat &bgr, GstVideoFormat f) {
  return sfhdrtest::toLayout(bgr, channelsOf(f), colorOffset(f), isRgbOrder(f));
}

GstBuffer *bufferFrom(const cv::Mat &img, GstVideoFormat f, GstClockTime pts, GstClockTime dur) {
  GstVideoInfo info;
  gst_video_info_set_format(&info, f, img.cols, img.rows);
  GstBuffer *buf = gst_buffer_new_allocate(NULL, info.size, NULL);
  GstVideoFrame frame;
  fail_unless(gst_video_frame_map(&frame, &info, buf, GST_MAP_WRITE));
  const size_t row = img.cols * img.elemSize();
  for (int y = 0; y < img.rows; ++y)
    memcpy((guint8 *)GST_VIDEO_FRAME_PLANE_DATA(&frame, 0) +
               y * GST_VIDEO_FRAME_PLANE_STRIDE(&frame, 0),
           img.ptr(y), row);
  gst_video_frame_unmap(&frame);
  GST_BUFFER_PTS(buf) = pts;
  GST_BUFFER_DURATION(buf) = dur;
  return buf;
}

cv::Mat matFrom(GstBuffer *buf, GstVideoFormat f, int w = W, int h = H) {
  GstVideoInfo info;
  gst_video_info_set_format(&info, f, w, h);
  GstVideoFrame frame;
  fail_unless(gst_video_frame_map(&frame, &info, buf, GST_MAP_READ));
  cv::Mat view(h, w, channelsOf(f) == 3 ? CV_8UC3 : CV_8UC4, GST_VIDEO_FRAME_PLANE_DATA(&frame, 0),
               GST_VIDEO_FRAME_PLANE_STRIDE(&frame, 0));
  cv::Mat copy = view.clone();
  gst_video_frame_unmap(&frame);
  return copy;
}

cv::Mat reference(const cv::Mat &l, const cv::Mat &s, GstVideoFormat f, sf::hdr::Method m) {
  sf::hdr::HdrMerger merger;
  sf::hdr::MergeParams p;
  p.method = m;
  cv::Mat out(l.size(), l.type());
  merger.merge(l, s, colorOffset(f), p, out);
  return out;
}

double maxDiff(const cv::Mat &a, const cv::Mat &b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  double m = 0;
  cv::minMaxLoc(d.reshape(1), NULL, &m);
  return m;
}

void waitEos(GstHarness *h) {
  for (;;) {
    GstEvent *ev = gst_harness_pull_event(h);
    fail_unless(ev != NULL, "no EOS within the harness timeout");
    const bool eos = GST_EVENT_TYPE(ev) == GST_EVENT_EOS;
    gst_event_unref(ev);
    if (eos)
      return;
  }
}

guint64 u64Prop(GstElement *e, const char *name) {
  guint64 v = 0;
  g_object_get(e, name, &v, NULL);
  return v;
}

sfhdrtest::Pair smallPair(int motion = 0) {
  sfhdrtest::PairSpec spec;
  spec.size = cv::Size(W, H);
  spec.motion_px = motion;
  return sfhdrtest::makePair(spec);
}

const GstClockTime FRAME = GST_SECOND / 25;

struct TwoPads {
  GstHarness *hl, *hs;
  TwoPads(const std::string &caps_l, const std::string &caps_s, const char *props = NULL) {
    hl = gst_harness_new_with_padnames("hdrmerge", "long", "src");
    hs = gst_harness_new_with_element(hl->element, "short", NULL);
    if (props)
      gst_util_set_object_arg(G_OBJECT(hl->element), "method", props);
    gst_harness_set_src_caps_str(hl, caps_l.c_str());
    gst_harness_set_src_caps_str(hs, caps_s.c_str());
  }
  ~TwoPads() {
    gst_harness_teardown(hs);
    gst_harness_teardown(hl);
  }
};

} // namespace

/* Pairs by time stamp, one output per pair, pixels equal to the library's merge, for every
 * supported format with a padded stride. */
GST_START_TEST(test_pairs_all_formats) {
  const char *formats[] = {"RGB", "BGR", "RGBx", "BGRx", "xRGB", "xBGR"};
  const char *methods[] = {"fusion", "hsv"};
  const auto pair = smallPair();
  for (const char *fname : formats) {
    for (const char *mname : methods) {
      const GstVideoFormat f = formatOf(fname);
      TwoPads t(capsFor(fname), capsFor(fname), mname);
      const cv::Mat l = inLayout(pair.long_img, f), s = inLayout(pair.short_img, f);
      const cv::Mat expect = reference(
          l, s, f, g_str_equal(mname, "hsv") ? sf::hdr::Method::Hsv : sf::hdr::Method::Fusion);
      for (int i = 0; i < 3; ++i) {
        fail_unless_equals_int(gst_harness_push(t.hl, bufferFrom(l, f, i * FRAME, FRAME)),
                               GST_FLOW_OK);
        fail_unless_equals_int(gst_harness_push(t.hs, bufferFrom(s, f, i * FRAME, FRAME)),
                               GST_FLOW_OK);
      }
      for (int i = 0; i < 3; ++i) {
        GstBuffer *out = gst_harness_pull(t.hl);
        fail_unless(out != NULL);
        fail_unless_equals_uint64(GST_BUFFER_PTS(out), i * FRAME);
        fail_unless_equals_uint64(GST_BUFFER_DURATION(out), FRAME);
        const cv::Mat o = matFrom(out, f);
        fail_unless(maxDiff(o, expect) == 0, "%s %s frame %d differs from the library", fname,
                    mname, i);
        fail_unless(maxDiff(o, l) > 10, "%s: output is just the long frame", fname);
        gst_buffer_unref(out);
      }
      fail_unless_equals_uint64(u64Prop(t.hl->element, "pairs-merged"), 3);
    }
  }
}
GST_END_TEST;

GST_START_TEST(test_identical_exposures) {
  const auto pair = smallPair();
  const GstVideoFormat f = GST_VIDEO_FORMAT_BGR;
  for (const char *m : {"fusion", "hsv"}) {
    TwoPads t(capsFor("BGR"), capsFor("BGR"), m);
    gst_harness_push(t.hl, bufferFrom(pair.long_img, f, 0, FRAME));
    gst_harness_push(t.hs, bufferFrom(pair.long_img, f, 0, FRAME));
    GstBuffer *out = gst_harness_pull(t.hl);
    const double d = maxDiff(matFrom(out, f), pair.long_img);
    /* stated bound: fusion within 1 level, hsv exact */
    fail_unless(d <= (g_str_equal(m, "hsv") ? 0.0 : 1.0), "%s: max difference %f", m, d);
    gst_buffer_unref(out);
  }
}
GST_END_TEST;

/* EOS on one pad: the other exposure passes through unchanged, with one warning, and the
 * element finishes when the other pad ends too. */
GST_START_TEST(test_eos_on_one_pad) {
  const auto pair = smallPair();
  const GstVideoFormat f = GST_VIDEO_FORMAT_BGR;
  TwoPads t(capsFor("BGR"), capsFor("BGR"));
  GstBus *bus = gst_bus_new();
  gst_element_set_bus(t.hl->element, bus);
  for (int i = 0; i < 2; ++i) {
    gst_harness_push(t.hl, bufferFrom(pair.long_img, f, i * FRAME, FRAME));
    gst_harness_push(t.hs, bufferFrom(pair.short_img, f, i * FRAME, FRAME));
  }
  fail_unless(gst_harness_push_event(t.hs, gst_event_new_eos()));
  for (int i = 2; i < 5; ++i)
    fail_unless_equals_int(gst_harness_push(t.hl, bufferFrom(pair.long_img, f, i * FRAME, FRAME)),
                           GST_FLOW_OK);
  fail_unless(gst_harness_push_event(t.hl, gst_event_new_eos()));
  waitEos(t.hl);
  fail_unless_equals_int(gst_harness_buffers_received(t.hl), 5);
  for (int i = 0; i < 5; ++i) {
    GstBuffer *out = gst_harness_pull(t.hl);
    fail_unless_equals_uint64(GST_BUFFER_PTS(out), i * FRAME);
    const double d = maxDiff(matFrom(out, f), pair.long_img);
    if (i < 2)
      fail_unless(d > 10, "frame %d should be merged", i);
    else
      fail_unless(d == 0, "frame %d should be the long exposure unchanged", i);
    gst_buffer_unref(out);
  }
  fail_unless_equals_uint64(u64Prop(t.hl->element, "pairs-merged"), 2);
  fail_unless_equals_uint64(u64Prop(t.hl->element, "single-exposure-frames"), 3);
  GstMessage *w = gst_bus_pop_filtered(bus, GST_MESSAGE_WARNING);
  fail_unless(w != NULL, "no warning about the missing exposure");
  const GstStructure *details = NULL;
  gst_message_parse_warning_details(w, &details);
  fail_unless(details &&
              g_str_equal(gst_structure_get_string(details, "warning-type"), "single-exposure"));
  gst_message_unref(w);
  fail_unless(gst_bus_pop_filtered(bus, GST_MESSAGE_WARNING) == NULL, "one warning only");
  gst_element_set_bus(t.hl->element, NULL);
  gst_object_unref(bus);
}
GST_END_TEST;

/* The short stream is 10 s ahead: every long frame would be paired with nothing near it, so
 * those pairs are dropped with a warning; once the long stream has ended the short frames
 * pass through. */
GST_START_TEST(test_wild_timestamps_dropped) {
  const auto pair = smallPair();
  const GstVideoFormat f = GST_VIDEO_FORMAT_BGR;
  TwoPads t(capsFor("BGR"), capsFor("BGR"));
  GstBus *bus = gst_bus_new();
  gst_element_set_bus(t.hl->element, bus);
  const GstClockTime ahead = 10 * GST_SECOND;
  gst_harness_push(t.hl, bufferFrom(pair.long_img, f, 0, FRAME));
  gst_harness_push(t.hs, bufferFrom(pair.short_img, f, ahead, FRAME));
  gst_harness_push(t.hl, bufferFrom(pair.long_img, f, FRAME, FRAME));
  gst_harness_push(t.hl, bufferFrom(pair.long_img, f, 2 * FRAME, FRAME));
  gst_harness_push(t.hs, bufferFrom(pair.short_img, f, ahead + FRAME, FRAME));
  gst_harness_push_event(t.hl, gst_event_new_eos());
  gst_harness_push_event(t.hs, gst_event_new_eos());
  waitEos(t.hl);
  fail_unless_equals_uint64(u64Prop(t.hl->element, "pairs-dropped"), 3);
  fail_unless_equals_uint64(u64Prop(t.hl->element, "pairs-merged"), 0);
  fail_unless_equals_int(gst_harness_buffers_received(t.hl), 2);
  GstBuffer *out = gst_harness_pull(t.hl);
  fail_unless_equals_uint64(GST_BUFFER_PTS(out), ahead);
  fail_unless(maxDiff(matFrom(out, f), pair.short_img) == 0);
  gst_buffer_unref(out);
  GstMessage *w = gst_bus_pop_filtered(bus, GST_MESSAGE_WARNING);
  fail_unless(w != NULL);
  const GstStructure *details = NULL;
  gst_message_parse_warning_details(w, &details);
  fail_unless(g_str_equal(gst_structure_get_string(details, "warning-type"), "pair-offset"));
  gst_message_unref(w);
  gst_element_set_bus(t.hl->element, NULL);
  gst_object_unref(bus);
}
GST_END_TEST;

GST_START_TEST(test_size_mismatch_is_an_error) {
  GstHarness *hl = gst_harness_new_with_padnames("hdrmerge", "long", "src");
  GstHarness *hs = gst_harness_new_with_element(hl->element, "short", NULL);
  GstBus *bus = gst_bus_new();
  gst_element_set_bus(hl->element, bus);
  gst_harness_set_src_caps_str(hl, capsFor("BGR").c_str());
  gst_harness_set_src_caps_str(hs, capsFor("BGR", 25, W + 2, H).c_str());
  const auto pair = smallPair();
  GstVideoInfo info;
  gst_video_info_set_format(&info, GST_VIDEO_FORMAT_BGR, W + 2, H);
  GstBuffer *wide = gst_buffer_new_allocate(NULL, info.size, NULL);
  GST_BUFFER_PTS(wide) = 0;
  /* the caps event is handled on the aggregator thread: the push itself may still succeed */
  gst_harness_push(hs, wide);
  GstMessage *e = gst_bus_timed_pop_filtered(bus, 10 * GST_SECOND, GST_MESSAGE_ERROR);
  fail_unless(e != NULL, "no error message");
  GError *err = NULL;
  gst_message_parse_error(e, &err, NULL);
  fail_unless(strstr(err->message, "same size") != NULL, "unclear message: %s", err->message);
  g_error_free(err);
  gst_message_unref(e);
  gst_element_set_bus(hl->element, NULL);
  gst_object_unref(bus);
  gst_harness_teardown(hs);
  gst_harness_teardown(hl);
}
GST_END_TEST;

/* The long frame's metadata (here the ground-truth meta) reaches the output. */
GST_START_TEST(test_long_metadata_copied) {
  const auto pair = smallPair();
  const GstVideoFormat f = GST_VIDEO_FORMAT_BGR;
  TwoPads t(capsFor("BGR"), capsFor("BGR"));
  GstBuffer *lb = bufferFrom(pair.long_img, f, 0, FRAME);
  GstSfTruthMeta *m = gst_buffer_add_sf_truth_meta(lb, W, H);
  m->frame_number = 41;
  m->exposure_long = TRUE;
  GstBuffer *sb = bufferFrom(pair.short_img, f, 0, FRAME);
  gst_buffer_add_sf_truth_meta(sb, W, H)->frame_number = 42;
  gst_harness_push(t.hl, lb);
  gst_harness_push(t.hs, sb);
  GstBuffer *out = gst_harness_pull(t.hl);
  GstSfTruthMeta *om = gst_buffer_get_sf_truth_meta(out);
  fail_unless(om != NULL);
  fail_unless_equals_uint64(om->frame_number, 41);
  gst_buffer_unref(out);
}
GST_END_TEST;

/* Alternating mode on either pad, starting with either exposure: consecutive frames are
 * paired, the brighter is the long one, output at half rate with the pair's start time. */
GST_START_TEST(test_alternating_mode) {
  const auto pair = smallPair();
  const GstVideoFormat f = GST_VIDEO_FORMAT_BGRx;
  const cv::Mat l = inLayout(pair.long_img, f), s = inLayout(pair.short_img, f);
  const cv::Mat expect = reference(l, s, f, sf::hdr::Method::Fusion);
  const GstClockTime in_frame = GST_SECOND / 50;
  for (const char *padname : {"long", "short"}) {
    for (int short_first = 0; short_first < 2; ++short_first) {
      GstElement *e = gst_element_factory_make("hdrmerge", NULL);
      gst_util_set_object_arg(G_OBJECT(e), "mode", "alternating");
      GstHarness *h = gst_harness_new_with_element(e, padname, "src");
      gst_object_unref(e);
      gst_harness_set_src_caps_str(h, capsFor("BGRx", 50).c_str());
      for (int i = 0; i < 8; ++i) {
        const bool is_long = (i % 2 == 0) != (short_first == 1);
        fail_unless_equals_int(
            gst_harness_push(h, bufferFrom(is_long ? l : s, f, i * in_frame, in_frame)),
            GST_FLOW_OK);
      }
      gst_harness_push_event(h, gst_event_new_eos());
      waitEos(h);
      fail_unless_equals_int(gst_harness_buffers_received(h), 4);
      for (int k = 0; k < 4; ++k) {
        GstBuffer *out = gst_harness_pull(h);
        fail_unless_equals_uint64(GST_BUFFER_PTS(out), 2 * k * in_frame);
        fail_unless_equals_uint64(GST_BUFFER_DURATION(out), 2 * in_frame);
        fail_unless(maxDiff(matFrom(out, f), expect) == 0, "pad %s, short first %d, pair %d",
                    padname, short_first, k);
        gst_buffer_unref(out);
      }
      GstCaps *caps = gst_pad_get_current_caps(h->sinkpad);
      gint n = 0, d = 0;
      gst_structure_get_fraction(gst_caps_get_structure(caps, 0), "framerate", &n, &d);
      fail_unless(n == 25 && d == 1, "output framerate %d/%d", n, d);
      gst_caps_unref(caps);
      gst_harness_teardown(h);
    }
  }
}
GST_END_TEST;

GST_START_TEST(test_alternating_needs_one_input) {
  GstElement *e = gst_element_factory_make("hdrmerge", NULL);
  gst_util_set_object_arg(G_OBJECT(e), "mode", "alternating");
  GstBus *bus = gst_bus_new();
  gst_element_set_bus(e, bus);
  fail_unless_equals_int(gst_element_set_state(e, GST_STATE_PAUSED), GST_STATE_CHANGE_FAILURE);
  GstMessage *m = gst_bus_pop_filtered(bus, GST_MESSAGE_ERROR);
  fail_unless(m != NULL);
  gst_message_unref(m);
  gst_element_set_state(e, GST_STATE_NULL);
  gst_element_set_bus(e, NULL);
  gst_object_unref(bus);
  gst_object_unref(e);
}
GST_END_TEST;

/* Latency: one output frame on top of upstream's (the pair's second frame, in alternating
 * mode, arrives one input frame after the pair's time stamp). */
GST_START_TEST(test_latency) {
  const auto pair = smallPair();
  const GstVideoFormat f = GST_VIDEO_FORMAT_BGR;
  TwoPads t(capsFor("BGR"), capsFor("BGR"));
  gst_harness_push(t.hl, bufferFrom(pair.long_img, f, 0, FRAME));
  gst_harness_push(t.hs, bufferFrom(pair.short_img, f, 0, FRAME));
  gst_buffer_unref(gst_harness_pull(t.hl));
  gst_harness_set_upstream_latency(t.hl, 10 * GST_MSECOND);
  gst_harness_set_upstream_latency(t.hs, 10 * GST_MSECOND);
  GstQuery *q = gst_query_new_latency();
  fail_unless(gst_pad_peer_query(t.hl->sinkpad, q));
  gboolean live = FALSE;
  GstClockTime min = 0, max = 0;
  gst_query_parse_latency(q, &live, &min, &max);
  fail_unless(live);
  fail_unless_equals_uint64(min, 10 * GST_MSECOND + FRAME);
  gst_query_unref(q);
}
GST_END_TEST;

/* A starved pad in a live pipeline: the aggregator times out after its latency and the
 * other exposure keeps flowing (single-exposure mode), it does not hang. */
GST_START_TEST(test_live_starved_pad) {
  GError *err = NULL;
  GstElement *p = gst_parse_launch(
      "videotestsrc is-live=true ! video/x-raw,format=BGR,width=64,height=48,framerate=25/1 "
      "! queue ! m.long appsrc name=starved is-live=true format=time "
      "caps=video/x-raw,format=BGR,width=64,height=48,framerate=25/1 ! queue ! m.short "
      "hdrmerge name=m ! fakesink name=sink sync=false",
      &err);
  fail_unless(p != NULL, "%s", err ? err->message : "");
  GstElement *m = gst_bin_get_by_name(GST_BIN(p), "m");
  gst_element_set_state(p, GST_STATE_PLAYING);
  GstBus *bus = gst_element_get_bus(p);
  /* run for ~1 s of real time (25 frames at 25 fps) */
  GstMessage *msg =
      gst_bus_timed_pop_filtered(bus, 1000 * GST_MSECOND, (GstMessageType)GST_MESSAGE_ERROR);
  fail_unless(msg == NULL, "pipeline error");
  const guint64 single = u64Prop(m, "single-exposure-frames");
  fail_unless(single >= 5, "only %" G_GUINT64_FORMAT " frames came out", single);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(bus);
  gst_object_unref(m);
  gst_object_unref(p);
}
GST_END_TEST;

/* Moving content through the element: with deghost on, where the arm is in one frame only
 * the output follows the long frame. */
GST_START_TEST(test_moving_scene_pipeline_free_of_ghosts) {
  sfhdrtest::PairSpec spec;
  spec.size = cv::Size(320, 180);
  spec.motion_px = 16;
  const auto pair = sfhdrtest::makePair(spec);
  const GstVideoFormat f = GST_VIDEO_FORMAT_BGR;
  const std::string caps = capsFor("BGR", 25, 320, 180);
  double err[2];
  for (int deghost = 0; deghost < 2; ++deghost) {
    TwoPads t(caps, caps);
    g_object_set(t.hl->element, "deghost", deghost, NULL);
    gst_harness_push(t.hl, bufferFrom(pair.long_img, f, 0, FRAME));
    gst_harness_push(t.hs, bufferFrom(pair.short_img, f, 0, FRAME));
    GstBuffer *out = gst_harness_pull(t.hl);
    cv::Mat o = matFrom(out, f, 320, 180);
    gst_buffer_unref(out);
    cv::Mat ghost = pair.arm_long ^ pair.arm_short;
    cv::Mat d;
    cv::absdiff(o, pair.long_img, d);
    err[deghost] = cv::mean(d, ghost)[0];
  }
  fail_unless(err[1] < 0.5 * err[0], "deghost %f vs %f", err[1], err[0]);
}
GST_END_TEST;

static Suite *hdrmerge_suite(void) {
  Suite *s = suite_create("hdrmerge");
  TCase *tc = tcase_create("general");
  tcase_set_timeout(tc, 120);
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_pairs_all_formats);
  tcase_add_test(tc, test_identical_exposures);
  tcase_add_test(tc, test_eos_on_one_pad);
  tcase_add_test(tc, test_wild_timestamps_dropped);
  tcase_add_test(tc, test_size_mismatch_is_an_error);
  tcase_add_test(tc, test_long_metadata_copied);
  tcase_add_test(tc, test_alternating_mode);
  tcase_add_test(tc, test_alternating_needs_one_input);
  tcase_add_test(tc, test_latency);
  tcase_add_test(tc, test_live_starved_pad);
  tcase_add_test(tc, test_moving_scene_pipeline_free_of_ghosts);
  return s;
}

GST_CHECK_MAIN(hdrmerge);
