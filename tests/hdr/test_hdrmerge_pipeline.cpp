/* hdrmerge behind armsynthsrc's alternating long/short exposure mode, through
 * gst_parse_launch: consecutive frames paired, the long one found by brightness (checked
 * against the ground truth the source attaches), half the frame rate with the pairs' time
 * stamps, and less clipping than the long frames alone. */
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "exposure_pairs.h"

#include <gst/app/gstappsink.h>
#include <gst/check/gstcheck.h>
#include <gst/stiffflop/stiffflop.h>
#include <gst/video/video.h>

namespace {

const char *kSource = "armsynthsrc exposure-mode=alternate exposure=2.5 exposure-ratio=6 "
                      "seed=11 num-buffers=16 ! "
                      "video/x-raw,format=BGRx,width=320,height=240,framerate=50/1";

std::vector<GstSample *> runToEos(const std::string &desc) {
  GError *err = NULL;
  GstElement *p = gst_parse_launch(desc.c_str(), &err);
  fail_unless(p != NULL, "%s", err ? err->message : desc.c_str());
  GstElement *sink = gst_bin_get_by_name(GST_BIN(p), "out");
  fail_unless(sink != NULL);
  gst_element_set_state(p, GST_STATE_PLAYING);
  std::vector<GstSample *> samples;
  for (;;) {
    GstSample *s = gst_app_sink_try_pull_sample(GST_APP_SINK(sink), 30 * GST_SECOND);
    if (!s)
      break;
    samples.push_back(s);
  }
  fail_unless(gst_app_sink_is_eos(GST_APP_SINK(sink)), "no EOS: %s", desc.c_str());
  GstBus *bus = gst_element_get_bus(p);
  GstMessage *m = gst_bus_pop_filtered(bus, GST_MESSAGE_ERROR);
  fail_unless(m == NULL, "pipeline error");
  gst_object_unref(bus);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(sink);
  gst_object_unref(p);
  return samples;
}

cv::Mat bgrOf(GstSample *s) {
  GstVideoInfo info;
  gst_video_info_from_caps(&info, gst_sample_get_caps(s));
  GstVideoFrame f;
  fail_unless(gst_video_frame_map(&f, &info, gst_sample_get_buffer(s), GST_MAP_READ));
  cv::Mat view(info.height, info.width, CV_8UC4, GST_VIDEO_FRAME_PLANE_DATA(&f, 0),
               GST_VIDEO_FRAME_PLANE_STRIDE(&f, 0));
  cv::Mat bgr;
  cv::Mat ch[4];
  cv::split(view, ch);
  cv::merge(ch, 3, bgr);
  gst_video_frame_unmap(&f);
  return bgr;
}

} // namespace

GST_START_TEST(test_alternating_armsynthsrc) {
  /* the same seed renders bit-identical frames: first the raw stream, then merged */
  std::vector<GstSample *> raw = runToEos(std::string(kSource) + " ! appsink name=out sync=false");
  std::vector<GstSample *> merged =
      runToEos(std::string(kSource) + " ! hdrmerge mode=alternating ! appsink name=out sync=false");
  fail_unless_equals_int((int)raw.size(), 16);
  fail_unless_equals_int((int)merged.size(), 8);

  GstCaps *caps = gst_sample_get_caps(merged[0]);
  gint n = 0, d = 0;
  gst_structure_get_fraction(gst_caps_get_structure(caps, 0), "framerate", &n, &d);
  fail_unless(n == 25 && d == 1, "framerate %d/%d", n, d);

  double over_long = 0, over_merged = 0, under_short = 0, under_merged = 0;
  for (int k = 0; k < 8; ++k) {
    GstBuffer *ob = gst_sample_get_buffer(merged[k]);
    GstBuffer *b0 = gst_sample_get_buffer(raw[2 * k]);
    GstBuffer *b1 = gst_sample_get_buffer(raw[2 * k + 1]);
    fail_unless_equals_uint64(GST_BUFFER_PTS(ob), GST_BUFFER_PTS(b0));
    fail_unless_equals_uint64(GST_BUFFER_DURATION(ob),
                              GST_BUFFER_PTS(b1) + GST_BUFFER_DURATION(b1) - GST_BUFFER_PTS(b0));
    /* the output carries the metadata of the frame hdrmerge took as long: the truth says
     * whether that was right (hdrmerge itself never reads it) */
    GstSfTruthMeta *t = gst_buffer_get_sf_truth_meta(ob);
    fail_unless(t != NULL, "no truth meta on output %d", k);
    fail_unless(t->exposure_long, "pair %d: the short frame was taken as the long one", k);
    GstSfTruthMeta *t1 = gst_buffer_get_sf_truth_meta(b0);
    const bool first_is_long = t1 && t1->exposure_long;
    const cv::Mat L = bgrOf(first_is_long ? raw[2 * k] : raw[2 * k + 1]);
    const cv::Mat S = bgrOf(first_is_long ? raw[2 * k + 1] : raw[2 * k]);
    const cv::Mat O = bgrOf(merged[k]);
    over_long += sfhdrtest::overFraction(L);
    over_merged += sfhdrtest::overFraction(O);
    under_short += sfhdrtest::underFraction(S);
    under_merged += sfhdrtest::underFraction(O);
  }
  GST_INFO("over-exposed: long %.4f merged %.4f; under-exposed: short %.4f merged %.4f",
           over_long / 8, over_merged / 8, under_short / 8, under_merged / 8);
  fail_unless(over_long / 8 > 0.005, "the test scene should clip in the long frames (%.4f)",
              over_long / 8);
  fail_unless(over_merged < 0.5 * over_long, "merged %.4f vs long %.4f", over_merged / 8,
              over_long / 8);
  /* under-exposure may grow by at most 0.1 % of the pixels (the tone blend darkens a few) */
  fail_unless(under_merged / 8 <= under_short / 8 + 0.001, "under: merged %.4f short %.4f",
              under_merged / 8, under_short / 8);
  for (GstSample *s : raw)
    gst_sample_unref(s);
  for (GstSample *s : merged)
    gst_sample_unref(s);
}
GST_END_TEST;

static Suite *hdrmerge_pipeline_suite(void) {
  Suite *s = suite_create("hdrmerge-pipeline");
  TCase *tc = tcase_create("general");
  tcase_set_timeout(tc, 120);
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_alternating_armsynthsrc);
  return s;
}

GST_CHECK_MAIN(hdrmerge_pipeline);
