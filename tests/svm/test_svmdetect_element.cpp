// Element tests of svmdetect (GstHarness and gst_parse_launch pipelines): results in the meta,
// frames untouched, formats, bad models, tiny frames, empty scenes, ring plausibility.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include <gst/check/gstharness.h>
#include <gst/gst.h>
#include <gst/stiffflop/stiffflop.h>
#include <gst/video/video.h>
#include <unistd.h>

#include <opencv2/imgproc.hpp>

#include "svm/svm_model.h"
#include "svm/svm_training.h"
#include "svm/tube_scene.h"
#ifdef SF_HAVE_SYNTH
#include "svm/synth_scenes.h"
#endif

namespace fsys = std::filesystem;

namespace {

std::string tmpPath(const std::string &name) {
  const fsys::path d =
      fsys::temp_directory_path() / ("sf-svmdetect-test-" + std::to_string(getpid()));
  fsys::create_directories(d);
  return (d / name).string();
}

struct Env : ::testing::Environment {
  void SetUp() override { gst_init(nullptr, nullptr); }
};
const auto *env = ::testing::AddGlobalTestEnvironment(new Env);

// A buffer laid out as GStreamer lays out @format (rows padded to 4 bytes).
GstBuffer *bufferFrom(const cv::Mat &img, GstVideoFormat format = GST_VIDEO_FORMAT_BGR) {
  GstVideoInfo info;
  gst_video_info_set_format(&info, format, img.cols, img.rows);
  const int stride = GST_VIDEO_INFO_PLANE_STRIDE(&info, 0);
  GstBuffer *b = gst_buffer_new_allocate(nullptr, GST_VIDEO_INFO_SIZE(&info), nullptr);
  GstMapInfo map;
  gst_buffer_map(b, &map, GST_MAP_WRITE);
  std::memset(map.data, 0, map.size);
  for (int y = 0; y < img.rows; ++y)
    std::memcpy(map.data + size_t(y) * stride, img.ptr(y), img.cols * img.channels());
  gst_buffer_unmap(b, &map);
  GST_BUFFER_PTS(b) = 0;
  return b;
}

std::string capsFor(const char *format, int w, int h) {
  return std::string("video/x-raw,format=") + format + ",width=" + std::to_string(w) +
         ",height=" + std::to_string(h) + ",framerate=25/1";
}

sf::TubeScene scene(unsigned seed, int w, int h, bool arm = true) {
  sf::TubeSceneParams p;
  p.width = w, p.height = h, p.seed = seed, p.style = int(seed % 5), p.arm = arm;
  return sf::renderTubeScene(p);
}

// A model file trained on tube scenes like the ones these tests render (the shipped default
// model is trained on the project renderer's scenes, a different look).
const std::string &tubeModelPath() {
  static const std::string path = [] {
    std::vector<sf::LabelledImage> imgs;
    for (unsigned k = 0; k < 10; ++k) {
      auto s = scene(300 + k, 960, 540);
      imgs.push_back({"t", s.image, s.mask});
    }
    sf::PatchSampling ps;
    ps.max_per_class = 1500;
    ps.candidates_per_image = 600;
    auto samples = sf::samplePatches(imgs, {}, ps);
    sf::SvmTrainingConfig tc;
    tc.c_grid = {0.1};
    tc.gamma_grid = {1.0 / sf::kPatchFeatureCount};
    tc.folds = 2;
    const std::string p = tmpPath("tube-model.yml");
    sf::saveSvmModel(sf::trainSvmModel(samples, {}, tc, nullptr), p);
    return p;
  }();
  return path;
}

// Runs one buffer through svmdetect with @props (gst_util_set_object_arg strings).
GstBuffer *runOne(const cv::Mat &img, const char *format,
                  std::vector<std::pair<const char *, std::string>> props,
                  GstBuffer *in = nullptr) {
  GstHarness *h = gst_harness_new("svmdetect");
  g_object_set(h->element, "model", tubeModelPath().c_str(), NULL);
  for (auto &p : props)
    gst_util_set_object_arg(G_OBJECT(h->element), p.first, p.second.c_str());
  gst_harness_set_src_caps_str(h, capsFor(format, img.cols, img.rows).c_str());
  GstBuffer *out =
      gst_harness_push_and_pull(h, in ? in : bufferFrom(img, gst_video_format_from_string(format)));
  gst_harness_teardown(h);
  return out;
}

// Plays a pipeline to the end and returns the first error message ("" if none).
std::string pipelineError(const std::string &desc, std::string *warning = nullptr) {
  GError *err = nullptr;
  GstElement *p = gst_parse_launch(desc.c_str(), &err);
  EXPECT_TRUE(p) << (err ? err->message : "");
  if (!p)
    return "parse error";
  gst_element_set_state(p, GST_STATE_PLAYING);
  GstBus *bus = gst_element_get_bus(p);
  std::string msg;
  for (;;) {
    GstMessage *m = gst_bus_timed_pop_filtered(
        bus, 30 * GST_SECOND,
        (GstMessageType)(GST_MESSAGE_ERROR | GST_MESSAGE_EOS | GST_MESSAGE_WARNING));
    if (!m) {
      msg = "timeout";
      break;
    }
    if (GST_MESSAGE_TYPE(m) == GST_MESSAGE_WARNING) {
      GError *e = nullptr;
      gst_message_parse_warning(m, &e, nullptr);
      if (warning)
        *warning += e->message;
      g_error_free(e);
      gst_message_unref(m);
      continue;
    }
    if (GST_MESSAGE_TYPE(m) == GST_MESSAGE_ERROR) {
      GError *e = nullptr;
      gst_message_parse_error(m, &e, nullptr);
      msg = e->message;
      g_error_free(e);
    }
    gst_message_unref(m);
    break;
  }
  gst_object_unref(bus);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(p);
  return msg;
}

} // namespace

TEST(SvmDetect, DetectsArmWithDistanceAndLeavesFrameUntouched) {
  auto s = scene(3001, 960, 540);
  const std::string calib = tmpPath("cam.yml");
  sf::saveCameraModel(s.camera, calib);
  GstBuffer *in = bufferFrom(s.image);
  gst_buffer_ref(in);
  GstBuffer *out = runOne(s.image, "BGR", {{"calibration", calib}}, in);
  ASSERT_TRUE(out);
  // Untouched pixels.
  GstMapInfo mi, mo;
  gst_buffer_map(in, &mi, GST_MAP_READ);
  gst_buffer_map(out, &mo, GST_MAP_READ);
  ASSERT_EQ(mi.size, mo.size);
  EXPECT_EQ(std::memcmp(mi.data, mo.data, mi.size), 0);
  gst_buffer_unmap(in, &mi);
  gst_buffer_unmap(out, &mo);
  gst_buffer_unref(in);

  GstSfDetectionMeta *meta = gst_buffer_get_sf_detection_meta(out);
  ASSERT_TRUE(meta);
  ASSERT_EQ(gst_sf_detection_meta_get_n_arms(meta), 1u);
  const GstSfArm *arm = gst_sf_detection_meta_get_arm(meta, 0);
  EXPECT_EQ(arm->patch_width, 25);
  EXPECT_EQ(arm->grid_cols, 38u);
  EXPECT_EQ(arm->grid_rows, 21u);
  EXPECT_EQ(arm->n_points, 24u);
  ASSERT_TRUE(arm->has_3d);
  EXPECT_TRUE(meta->camera.valid);
  EXPECT_EQ(arm->plausibility, -1); // no rings in the meta
  double ztrue = 0;
  for (auto &b : s.backbone)
    ztrue += b.z;
  ztrue /= s.backbone.size();
  // The visible part's depth vs the whole backbone's mean depth: a loose check; the exact
  // accuracy is measured by the unit tests and the benchmark.
  EXPECT_NEAR(arm->distance_mm, ztrue, 0.15 * ztrue);
  // Scores agree with the truth mask on most patches.
  int ok = 0;
  for (guint r = 0; r < arm->grid_rows; ++r)
    for (guint c = 0; c < arm->grid_cols; ++c) {
      const cv::Rect rc(int(arm->origin_x + c * arm->stride_x),
                        int(arm->origin_y + r * arm->stride_y), 25, 25);
      const bool truth = cv::countNonZero(s.mask(rc)) * 2 > rc.area();
      ok += (arm->scores[r * arm->grid_cols + c] > 0) == truth;
    }
  EXPECT_GE(ok, int(0.97 * arm->grid_cols * arm->grid_rows));
  gpointer state = nullptr;
  GstMeta *m;
  int rois = 0;
  while ((m = gst_buffer_iterate_meta_filtered(out, &state,
                                               GST_VIDEO_REGION_OF_INTEREST_META_API_TYPE))) {
    auto *roi = (GstVideoRegionOfInterestMeta *)m;
    rois += roi->roi_type == g_quark_from_string("arm");
  }
  EXPECT_EQ(rois, 1);
  gst_buffer_unref(out);
}

#ifdef SF_HAVE_SYNTH
// The shipped default model (no model property) on a frame of the project renderer.
TEST(SvmDetect, DefaultModelOnRendererScene) {
  auto s = sf::renderSynthScene(95001, 1920, 1080, sf::SynthVariation::kTraining);
  GstHarness *h = gst_harness_new("svmdetect");
  g_object_set(h->element, "arm-diameter", s.diameter_mm, NULL);
  gst_harness_set_src_caps_str(h, capsFor("BGR", s.image.cols, s.image.rows).c_str());
  GstBuffer *out = gst_harness_push_and_pull(h, bufferFrom(s.image));
  gchar *info = nullptr;
  g_object_get(h->element, "model-info", &info, NULL);
  EXPECT_NE(std::string(info).find("default-model.yml"), std::string::npos) << info;
  EXPECT_NE(std::string(info).find("collapsed"), std::string::npos) << info;
  g_free(info);
  gst_harness_teardown(h);
  GstSfDetectionMeta *meta = gst_buffer_get_sf_detection_meta(out);
  ASSERT_TRUE(meta);
  ASSERT_EQ(gst_sf_detection_meta_get_n_arms(meta), 1u);
  const GstSfArm *arm = gst_sf_detection_meta_get_arm(meta, 0);
  int ok = 0;
  for (guint r = 0; r < arm->grid_rows; ++r)
    for (guint c = 0; c < arm->grid_cols; ++c) {
      const cv::Rect rc(int(arm->origin_x + c * arm->stride_x),
                        int(arm->origin_y + r * arm->stride_y), 25, 25);
      const bool truth = cv::countNonZero(s.mask(rc)) * 2 > rc.area();
      ok += (arm->scores[r * arm->grid_cols + c] > 0) == truth;
    }
  // Loose: one frame; the benchmark measures the accuracy over many.
  EXPECT_GE(ok, int(0.9 * arm->grid_cols * arm->grid_rows));
  EXPECT_GT(arm->n_points, 0u);
  gst_buffer_unref(out);
}
#endif

TEST(SvmDetect, FormatsAgreeAndOddWidth) {
  auto s = scene(3002, 321, 240);
  cv::Mat rgbx;
  cv::cvtColor(s.image, rgbx, cv::COLOR_BGR2RGBA);
  GstBuffer *a = runOne(s.image, "BGR", {});
  GstBuffer *b = runOne(rgbx, "RGBx", {});
  GstSfDetectionMeta *ma = gst_buffer_get_sf_detection_meta(a);
  GstSfDetectionMeta *mb = gst_buffer_get_sf_detection_meta(b);
  ASSERT_TRUE(ma && mb);
  ASSERT_EQ(gst_sf_detection_meta_get_n_arms(ma), 1u);
  ASSERT_EQ(gst_sf_detection_meta_get_n_arms(mb), 1u);
  const GstSfArm *x = gst_sf_detection_meta_get_arm(ma, 0),
                 *y = gst_sf_detection_meta_get_arm(mb, 0);
  ASSERT_EQ(x->grid_cols, 12u);
  for (guint i = 0; i < x->grid_cols * x->grid_rows; ++i)
    ASSERT_FLOAT_EQ(x->scores[i], y->scores[i]);
  EXPECT_FALSE(x->has_3d); // no calibration, no camera in the meta
  gst_buffer_unref(a);
  gst_buffer_unref(b);
}

TEST(SvmDetect, CameraFromUpstreamMetaAndRingPlausibility) {
  auto s = scene(3003, 960, 540);
  GstBuffer *in = bufferFrom(s.image);
  GstSfDetectionMeta *meta = gst_buffer_add_sf_detection_meta(in, 960, 540);
  GstSfCameraModel cam = {};
  cam.valid = TRUE, cam.width = 960, cam.height = 540;
  cam.fx = s.camera.fx, cam.fy = s.camera.fy, cam.cx = s.camera.cx, cam.cy = s.camera.cy;
  gst_sf_detection_meta_set_camera(meta, &cam);
  // A ring as ringdetect would report it, at the true position of a backbone point in view.
  GstSfRing ring;
  gst_sf_ring_init(&ring);
  size_t k = s.backbone.size() / 2;
  const cv::Point2d c = s.camera.project(s.backbone[k]);
  ring.n_edges = 1;
  ring.edges[0] = {c.x, c.y, 30, 10, 0};
  ring.has_pose = TRUE;
  ring.center[0] = s.backbone[k].x, ring.center[1] = s.backbone[k].y;
  ring.center[2] = s.backbone[k].z;
  gst_sf_detection_meta_add_ring(meta, &ring);
  GstBuffer *out = runOne(s.image, "BGR", {}, in);
  meta = gst_buffer_get_sf_detection_meta(out);
  ASSERT_EQ(gst_sf_detection_meta_get_n_arms(meta), 1u);
  const GstSfArm *arm = gst_sf_detection_meta_get_arm(meta, 0);
  EXPECT_TRUE(arm->has_3d);
  EXPECT_GT(arm->plausibility, 0.5);
  EXPECT_EQ(gst_sf_detection_meta_get_n_rings(meta), 1u);
  gst_buffer_unref(out);

  // The same ring far off the arm: implausible.
  in = bufferFrom(s.image);
  meta = gst_buffer_add_sf_detection_meta(in, 960, 540);
  gst_sf_detection_meta_set_camera(meta, &cam);
  ring.edges[0].cx = c.x < 480 ? 900 : 60;
  ring.edges[0].cy = c.y < 270 ? 500 : 40;
  gst_sf_detection_meta_add_ring(meta, &ring);
  out = runOne(s.image, "BGR", {}, in);
  arm = gst_sf_detection_meta_get_arm(gst_buffer_get_sf_detection_meta(out), 0);
  EXPECT_LT(arm->plausibility, 0.2);
  gst_buffer_unref(out);
}

TEST(SvmDetect, NoArmGivesNoEntry) {
  auto s = scene(3004, 640, 360, false);
  GstBuffer *out = runOne(s.image, "BGR", {});
  GstSfDetectionMeta *meta = gst_buffer_get_sf_detection_meta(out);
  EXPECT_TRUE(!meta || gst_sf_detection_meta_get_n_arms(meta) == 0);
  gst_buffer_unref(out);
}

TEST(SvmDetect, AllArmFrameGivesRegionWithoutCentreLine) {
  sf::TubeSceneParams q;
  q.width = 640, q.height = 360, q.seed = 6, q.rings = false, q.diameter_mm = 11.0;
  for (double x = -60; x <= 60; x += 1)
    q.backbone.push_back({x, 0, 6.0});
  auto s = sf::renderTubeScene(q);
  GstBuffer *out = runOne(s.image, "BGR", {});
  GstSfDetectionMeta *meta = gst_buffer_get_sf_detection_meta(out);
  ASSERT_TRUE(meta);
  ASSERT_EQ(gst_sf_detection_meta_get_n_arms(meta), 1u);
  const GstSfArm *arm = gst_sf_detection_meta_get_arm(meta, 0);
  EXPECT_EQ(arm->n_points, 0u);
  EXPECT_FALSE(arm->has_3d);
  int pos = 0;
  for (guint i = 0; i < arm->grid_cols * arm->grid_rows; ++i)
    pos += arm->scores[i] > 0;
  EXPECT_GT(pos, int(0.9 * arm->grid_cols * arm->grid_rows));
  gst_buffer_unref(out);
}

TEST(SvmDetect, TinyFramesWarnAndGiveNoArm) {
  std::string warning;
  const std::string err = pipelineError(
      "videotestsrc num-buffers=3 ! video/x-raw,format=BGR,width=20,height=20 ! svmdetect ! "
      "fakesink",
      &warning);
  EXPECT_EQ(err, "");
  EXPECT_NE(warning.find("smaller than one 25 px patch"), std::string::npos) << warning;
  cv::Mat one(1, 1, CV_8UC3, cv::Scalar(1, 2, 3));
  GstBuffer *out = runOne(one, "BGR", {});
  GstSfDetectionMeta *meta = gst_buffer_get_sf_detection_meta(out);
  EXPECT_TRUE(!meta || gst_sf_detection_meta_get_n_arms(meta) == 0);
  gst_buffer_unref(out);
}

TEST(SvmDetect, BadModelsAreElementErrors) {
  const std::string src =
      "videotestsrc num-buffers=2 ! video/x-raw,format=BGR,width=64,height=64 ! ";
  std::string e = pipelineError(src + "svmdetect model=/nonexistent/model.yml ! fakesink");
  EXPECT_NE(e.find("cannot open"), std::string::npos) << e;

  std::ifstream in(sf::defaultSvmModelPath());
  std::string text((std::istreambuf_iterator<char>(in)), {});
  const std::string trunc = tmpPath("trunc.yml");
  std::ofstream(trunc) << text.substr(0, text.size() / 3);
  e = pipelineError(src + "svmdetect model=" + trunc + " ! fakesink");
  EXPECT_NE(e.find("Cannot use the SVM model"), std::string::npos) << e;

  const std::string other = tmpPath("other-version.yml");
  std::string t = text;
  t.replace(t.find("feature_version: 1"), 18, "feature_version: 9");
  std::ofstream(other) << t;
  e = pipelineError(src + "svmdetect model=" + other + " ! fakesink");
  EXPECT_NE(e.find("feature version 9"), std::string::npos) << e;

  e = pipelineError(src + "svmdetect patch-size=30 ! fakesink");
  EXPECT_NE(e.find("trained for 25 px patches"), std::string::npos) << e;

  e = pipelineError(src + "svmdetect ! fakesink");
  EXPECT_EQ(e, "");
}

TEST(SvmDetect, PipelineOverManyFrames) {
  // videotestsrc's moving ball pattern: no arm in it, but the element must run cleanly at an
  // odd size through videoconvert.
  const std::string e =
      pipelineError("videotestsrc pattern=ball num-buffers=10 ! video/x-raw,width=333,height=201 ! "
                    "videoconvert ! svmdetect n-points=10 smoothing=0 ! fakesink");
  EXPECT_EQ(e, "");
}

// The whole chain on the project's renderer: ringdetect's rings feed the arm's plausibility.
TEST(SvmDetect, PipelineWithRingdetectGivesPlausibility) {
  GstElement *f = gst_element_factory_make("armsynthsrc", nullptr);
  GstElement *r = gst_element_factory_make("ringdetect", nullptr);
  if (!f || !r) {
    if (f)
      gst_object_unref(f);
    if (r)
      gst_object_unref(r);
    GTEST_SKIP() << "armsynthsrc or ringdetect not built";
  }
  gst_object_unref(f);
  gst_object_unref(r);
  GError *err = nullptr;
  GstElement *p = gst_parse_launch(
      "armsynthsrc num-buffers=3 ! videoconvert ! video/x-raw,format=BGR ! ringdetect ! "
      "svmdetect ! fakesink name=sink signal-handoffs=true",
      &err);
  ASSERT_TRUE(p) << (err ? err->message : "");
  struct Seen {
    int arms = 0, plausible = 0;
  } seen;
  GstElement *sink = gst_bin_get_by_name(GST_BIN(p), "sink");
  g_signal_connect(sink, "handoff",
                   G_CALLBACK(+[](GstElement *, GstBuffer *b, GstPad *, gpointer d) {
                     auto *s = static_cast<Seen *>(d);
                     GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(b);
                     if (!m || gst_sf_detection_meta_get_n_arms(m) == 0)
                       return;
                     ++s->arms;
                     const GstSfArm *a = gst_sf_detection_meta_get_arm(m, 0);
                     if (gst_sf_detection_meta_get_n_rings(m) > 0 && a->plausibility > 0.5)
                       ++s->plausible;
                   }),
                   &seen);
  gst_object_unref(sink);
  gst_element_set_state(p, GST_STATE_PLAYING);
  GstBus *bus = gst_element_get_bus(p);
  GstMessage *m = gst_bus_timed_pop_filtered(bus, 60 * GST_SECOND,
                                             (GstMessageType)(GST_MESSAGE_ERROR | GST_MESSAGE_EOS));
  ASSERT_TRUE(m);
  EXPECT_EQ(GST_MESSAGE_TYPE(m), GST_MESSAGE_EOS);
  gst_message_unref(m);
  gst_object_unref(bus);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(p);
  EXPECT_EQ(seen.arms, 3);
  EXPECT_GE(seen.plausible, 2);
}
