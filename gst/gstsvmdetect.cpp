/* gst-stiffflop
 *
 * SECTION:element-svmdetect
 * @title: svmdetect
 *
 * Finds the STIFF-FLOP arm in the frame with a trainable patch classifier: the frame is cut
 * into patches (25x25 px by default), each patch is described by 30 colour (CIE Lab) and
 * texture (gradient, LBP) features and classified arm/background by a support vector machine
 * (by default a degree-3 polynomial kernel, evaluated exactly through its collapse into one
 * cubic polynomial). The arm region is then made spatially consistent (score smoothing, largest
 * connected region, a region with ring bands preferred); an instrument shaft that touches or
 * crosses the arm is split off as a branch without ring bands, and where it lies over the arm
 * the arm is bridged under it. Its centre line is traced, the diameter is measured
 * perpendicular to it on the image edges, and with a camera calibration the distance follows
 * from the known real diameter, giving the 3-D centre line in the camera frame.
 *
 * Results go into the gst-stiffflop detection meta (one #GstSfArm entry with the per-patch
 * scores, centre line, diameters, 3-D centre line and distance) and a
 * #GstVideoRegionOfInterestMeta of type "arm". When ring markers from an upstream ringdetect
 * are in the meta, the arm's plausibility (rings on the centre line, distances agree) is
 * recorded in #GstSfArm.plausibility. Frames pass through untouched.
 *
 * Train your own model with sf-svm-train (see docs/svmdetect.md); without the model property
 * the default model shipped with gst-stiffflop is used.
 *
 * ## Example launch lines
 * |[
 * gst-launch-1.0 filesrc location=endo.mp4 ! decodebin ! videoconvert ! \
 *     svmdetect calibration=endoscope.yml ! metajson location=arm.jsonl ! fakesink
 * gst-launch-1.0 armsynthsrc num-buffers=100 ! videoconvert ! svmdetect model=my-scene.yml ! \
 *     metajson ! fakesink
 * ]|
 */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <exception>
#include <memory>
#include <string>
#include <vector>

#include <gst/base/gstbasetransform.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>

#include "common/sf-element-util.h"
#include "svm/arm_detector.h"

GST_DEBUG_CATEGORY_STATIC(gst_svm_detect_debug);
#define GST_CAT_DEFAULT gst_svm_detect_debug

#define GST_TYPE_SVM_DETECT (gst_svm_detect_get_type())
G_DECLARE_FINAL_TYPE(GstSvmDetect, gst_svm_detect, GST, SVM_DETECT, GstBaseTransform)

#define DEFAULT_MODEL NULL
#define DEFAULT_PATCH_SIZE 25
#define DEFAULT_STRIDE 0
#define DEFAULT_CALIBRATION NULL
#define DEFAULT_ARM_DIAMETER 14.0
#define DEFAULT_N_POINTS 24
#define DEFAULT_SMOOTHING 0.8
#define DEFAULT_MIN_REGION 4
#define DEFAULT_REFINE_EDGES TRUE

enum {
  PROP_0,
  PROP_MODEL,
  PROP_PATCH_SIZE,
  PROP_STRIDE,
  PROP_CALIBRATION,
  PROP_ARM_DIAMETER,
  PROP_N_POINTS,
  PROP_SMOOTHING,
  PROP_MIN_REGION,
  PROP_REFINE_EDGES,
  PROP_MODEL_INFO,
};

struct SvmDetectImpl {
  std::unique_ptr<sf::ArmDetector> detector;
  sf::ArmDetection detection;
  sf::CameraModel camera; // from the calibration property (invalid without)
  std::vector<sf::RingObservation> rings;
  std::vector<double> centerline, centerline_3d;
  std::string model_info;
};

struct _GstSvmDetect {
  GstBaseTransform parent;

  /* properties (object lock) */
  gchar *model;
  gint patch_size;
  gint stride;
  gchar *calibration;
  gdouble arm_diameter;
  guint n_points;
  gdouble smoothing;
  guint min_region;
  gboolean refine_edges;

  /* streaming state */
  GstVideoInfo info;
  sf::PixelLayout layout;
  SvmDetectImpl *impl;
};

G_DEFINE_TYPE_WITH_CODE(GstSvmDetect, gst_svm_detect, GST_TYPE_BASE_TRANSFORM,
                        GST_DEBUG_CATEGORY_INIT(gst_svm_detect_debug, "svmdetect", 0,
                                                "stiffflop SVM arm detection"));
GST_ELEMENT_REGISTER_DEFINE(svmdetect, "svmdetect", GST_RANK_NONE, GST_TYPE_SVM_DETECT);

#define SVM_CAPS GST_VIDEO_CAPS_MAKE("{ BGR, RGB, BGRx, RGBx, BGRA, RGBA }")

static GstStaticPadTemplate sink_template =
    GST_STATIC_PAD_TEMPLATE("sink", GST_PAD_SINK, GST_PAD_ALWAYS, GST_STATIC_CAPS(SVM_CAPS));
static GstStaticPadTemplate src_template =
    GST_STATIC_PAD_TEMPLATE("src", GST_PAD_SRC, GST_PAD_ALWAYS, GST_STATIC_CAPS(SVM_CAPS));

static void gst_svm_detect_set_property(GObject *object, guint prop_id, const GValue *value,
                                        GParamSpec *pspec) {
  GstSvmDetect *self = GST_SVM_DETECT(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_MODEL:
    g_free(self->model);
    self->model = g_value_dup_string(value);
    break;
  case PROP_PATCH_SIZE:
    self->patch_size = g_value_get_int(value);
    break;
  case PROP_STRIDE:
    self->stride = g_value_get_int(value);
    break;
  case PROP_CALIBRATION:
    g_free(self->calibration);
    self->calibration = g_value_dup_string(value);
    break;
  case PROP_ARM_DIAMETER:
    self->arm_diameter = g_value_get_double(value);
    break;
  case PROP_N_POINTS:
    self->n_points = g_value_get_uint(value);
    break;
  case PROP_SMOOTHING:
    self->smoothing = g_value_get_double(value);
    break;
  case PROP_MIN_REGION:
    self->min_region = g_value_get_uint(value);
    break;
  case PROP_REFINE_EDGES:
    self->refine_edges = g_value_get_boolean(value);
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void gst_svm_detect_get_property(GObject *object, guint prop_id, GValue *value,
                                        GParamSpec *pspec) {
  GstSvmDetect *self = GST_SVM_DETECT(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_MODEL:
    g_value_set_string(value, self->model);
    break;
  case PROP_PATCH_SIZE:
    g_value_set_int(value, self->patch_size);
    break;
  case PROP_STRIDE:
    g_value_set_int(value, self->stride);
    break;
  case PROP_CALIBRATION:
    g_value_set_string(value, self->calibration);
    break;
  case PROP_ARM_DIAMETER:
    g_value_set_double(value, self->arm_diameter);
    break;
  case PROP_N_POINTS:
    g_value_set_uint(value, self->n_points);
    break;
  case PROP_SMOOTHING:
    g_value_set_double(value, self->smoothing);
    break;
  case PROP_MIN_REGION:
    g_value_set_uint(value, self->min_region);
    break;
  case PROP_REFINE_EDGES:
    g_value_set_boolean(value, self->refine_edges);
    break;
  case PROP_MODEL_INFO:
    g_value_set_string(value, self->impl->model_info.c_str());
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static gboolean gst_svm_detect_start(GstBaseTransform *trans) {
  GstSvmDetect *self = GST_SVM_DETECT(trans);
  GST_OBJECT_LOCK(self);
  std::string path = self->model ? self->model : "";
  const gint patch_size = self->patch_size;
  const gint stride = self->stride;
  GST_OBJECT_UNLOCK(self);

  if (path.empty()) {
    path = sf::defaultSvmModelPath();
    if (path.empty()) {
      GST_ELEMENT_ERROR(self, RESOURCE, NOT_FOUND,
                        ("No SVM model given and the default model is not installed."),
                        ("set the model property to a file written by sf-svm-train"));
      return FALSE;
    }
  }
  std::unique_ptr<sf::ArmDetector> det;
  try {
    sf::SvmModel model = sf::loadSvmModel(path);
    if (model.features.patch_size != patch_size) {
      GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS,
                        ("The SVM model \"%s\" was trained for %d px patches but patch-size is %d.",
                         path.c_str(), model.features.patch_size, patch_size),
                        ("set patch-size=%d or retrain the model with --patch-size %d",
                         model.features.patch_size, patch_size));
      return FALSE;
    }
    det = std::make_unique<sf::ArmDetector>(std::move(model), stride);
  } catch (const std::exception &e) {
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("Cannot use the SVM model: %s", e.what()), (NULL));
    return FALSE;
  }
  std::string info =
      path + ": " + det->model().describe() +
      (det->classifier().collapsed() ? " (evaluated as one collapsed polynomial)"
                                     : " (evaluated with cv::ml::SVM::predict: slow)");
  GST_INFO_OBJECT(self, "model %s", info.c_str());
  if (!det->classifier().collapsed())
    GST_ELEMENT_WARNING(self, RESOURCE, SETTINGS,
                        ("The SVM model's kernel cannot be collapsed; every patch goes through "
                         "cv::ml::SVM::predict, which is too slow for real time at 1080p."),
                        ("%s", info.c_str()));
  GST_OBJECT_LOCK(self);
  self->impl->detector = std::move(det);
  self->impl->model_info = info;
  GST_OBJECT_UNLOCK(self);
  return TRUE;
}

static gboolean gst_svm_detect_stop(GstBaseTransform *trans) {
  GstSvmDetect *self = GST_SVM_DETECT(trans);
  GST_OBJECT_LOCK(self);
  self->impl->detector.reset();
  GST_OBJECT_UNLOCK(self);
  return TRUE;
}

static gboolean gst_svm_detect_set_caps(GstBaseTransform *trans, GstCaps *incaps,
                                        GstCaps * /*outcaps*/) {
  GstSvmDetect *self = GST_SVM_DETECT(trans);
  GstVideoInfo info;
  if (!gst_video_info_from_caps(&info, incaps))
    return FALSE;
  switch (GST_VIDEO_INFO_FORMAT(&info)) {
  case GST_VIDEO_FORMAT_BGR:
    self->layout = {3, 2, 1, 0};
    break;
  case GST_VIDEO_FORMAT_RGB:
    self->layout = {3, 0, 1, 2};
    break;
  case GST_VIDEO_FORMAT_BGRx:
  case GST_VIDEO_FORMAT_BGRA:
    self->layout = {4, 2, 1, 0};
    break;
  case GST_VIDEO_FORMAT_RGBx:
  case GST_VIDEO_FORMAT_RGBA:
    self->layout = {4, 0, 1, 2};
    break;
  default:
    return FALSE;
  }
  self->info = info;
  GST_OBJECT_LOCK(self);
  gchar *calib = g_strdup(self->calibration);
  const gint patch = self->patch_size;
  GST_OBJECT_UNLOCK(self);
  sf::CameraModel cam;
  if (calib && *calib) {
    std::string err;
    if (!sf::loadCalibrationForCaps(calib, &info, &cam, &err)) {
      GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("Cannot use the calibration: %s", err.c_str()),
                        (NULL));
      g_free(calib);
      return FALSE;
    }
  }
  g_free(calib);
  if (GST_VIDEO_INFO_WIDTH(&info) < patch || GST_VIDEO_INFO_HEIGHT(&info) < patch)
    GST_ELEMENT_WARNING(
        self, STREAM, FORMAT,
        ("The %dx%d frames are smaller than one %d px patch: no arm will be detected.",
         GST_VIDEO_INFO_WIDTH(&info), GST_VIDEO_INFO_HEIGHT(&info), patch),
        (NULL));
  GST_OBJECT_LOCK(self);
  self->impl->camera = cam;
  GST_OBJECT_UNLOCK(self);
  return TRUE;
}

static void fill_rings(GstSfDetectionMeta *meta, std::vector<sf::RingObservation> &rings) {
  rings.clear();
  const guint n = gst_sf_detection_meta_get_n_rings(meta);
  for (guint i = 0; i < n; ++i) {
    const GstSfRing *r = gst_sf_detection_meta_get_ring(meta, i);
    if (r->n_edges == 0)
      continue;
    sf::RingObservation o;
    double cx = 0, cy = 0;
    for (guint k = 0; k < r->n_edges && k < GST_SF_MAX_EDGES; ++k)
      cx += r->edges[k].cx, cy += r->edges[k].cy;
    o.center_px = cv::Point2d(cx / r->n_edges, cy / r->n_edges);
    o.has_depth = r->has_pose;
    o.depth_mm = r->center[2];
    rings.push_back(o);
  }
}

static GstFlowReturn gst_svm_detect_transform_ip(GstBaseTransform *trans, GstBuffer *buf) {
  GstSvmDetect *self = GST_SVM_DETECT(trans);
  SvmDetectImpl *impl = self->impl;

  GST_OBJECT_LOCK(self);
  sf::ArmGeometryConfig cfg;
  cfg.diameter_mm = self->arm_diameter;
  cfg.n_points = (int)self->n_points;
  cfg.smoothing = self->smoothing;
  cfg.min_region_patches = (int)self->min_region;
  cfg.refine_edges = self->refine_edges;
  sf::CameraModel cam = impl->camera;
  const bool have_detector = impl->detector != nullptr;
  GST_OBJECT_UNLOCK(self);
  if (!have_detector)
    return GST_FLOW_FLUSHING;

  GstSfDetectionMeta *meta = gst_buffer_get_sf_detection_meta(buf);
  /* Without a calibration of our own, use the intrinsics an upstream element recorded. */
  if (!cam.valid && meta && meta->camera.valid)
    cam = sf::fromMeta(meta->camera);

  GstVideoFrame frame;
  if (!gst_video_frame_map(&frame, &self->info, buf, GST_MAP_READ)) {
    GST_ELEMENT_ERROR(self, STREAM, FAILED, ("Could not map the video frame."), (NULL));
    return GST_FLOW_ERROR;
  }
  sf::ArmDetection &det = impl->detection;
  try {
    cv::Mat img = sf::frameMat(&frame);
    impl->detector->detect(img, self->layout, cam, cfg, det);
  } catch (const std::exception &e) {
    gst_video_frame_unmap(&frame);
    GST_ELEMENT_ERROR(self, STREAM, FAILED, ("Arm detection failed: %s", e.what()), (NULL));
    return GST_FLOW_ERROR;
  }
  gst_video_frame_unmap(&frame);
  GST_LOG_OBJECT(self, "features %.2f ms, classification %.2f ms, geometry %.2f ms",
                 det.ms_features, det.ms_classify, det.ms_geometry);

  const sf::ArmGeometry &g = det.geometry;
  if (!g.found)
    return GST_FLOW_OK;

  meta = gst_buffer_get_or_add_sf_detection_meta(buf, GST_VIDEO_INFO_WIDTH(&self->info),
                                                 GST_VIDEO_INFO_HEIGHT(&self->info));
  if (cam.valid && !meta->camera.valid) {
    GstSfCameraModel c;
    sf::toMeta(cam, &c);
    gst_sf_detection_meta_set_camera(meta, &c);
  }
  GstSfArm arm;
  memset(&arm, 0, sizeof arm);
  arm.patch_width = arm.patch_height = det.grid.patch_size;
  arm.stride_x = arm.stride_y = det.grid.stride;
  arm.origin_x = det.grid.origin_x;
  arm.origin_y = det.grid.origin_y;
  arm.grid_cols = det.grid.cols;
  arm.grid_rows = det.grid.rows;
  arm.scores = det.scores.data();
  const guint n = g.centerline.size();
  impl->centerline.resize(2 * n);
  for (guint i = 0; i < n; ++i) {
    impl->centerline[2 * i] = g.centerline[i].x;
    impl->centerline[2 * i + 1] = g.centerline[i].y;
  }
  arm.n_points = n;
  arm.centerline = n ? impl->centerline.data() : NULL;
  arm.diameter_px = n ? const_cast<double *>(g.diameter_px.data()) : NULL;
  arm.has_3d = g.has_3d;
  if (g.has_3d) {
    impl->centerline_3d.resize(3 * n);
    for (guint i = 0; i < n; ++i) {
      impl->centerline_3d[3 * i] = g.centerline_3d[i].x;
      impl->centerline_3d[3 * i + 1] = g.centerline_3d[i].y;
      impl->centerline_3d[3 * i + 2] = g.centerline_3d[i].z;
    }
    arm.centerline_3d = impl->centerline_3d.data();
    arm.distance_mm = g.distance_mm;
  }
  arm.confidence = g.confidence;
  fill_rings(meta, impl->rings);
  arm.plausibility = sf::armRingPlausibility(g, impl->rings);
  GstSfArm *stored = gst_sf_detection_meta_add_arm(meta, &arm);
  gst_sf_buffer_add_arm_roi(buf, stored);
  return GST_FLOW_OK;
}

static void gst_svm_detect_finalize(GObject *object) {
  GstSvmDetect *self = GST_SVM_DETECT(object);
  g_free(self->model);
  g_free(self->calibration);
  delete self->impl;
  G_OBJECT_CLASS(gst_svm_detect_parent_class)->finalize(object);
}

static void gst_svm_detect_class_init(GstSvmDetectClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);

  gobject_class->set_property = gst_svm_detect_set_property;
  gobject_class->get_property = gst_svm_detect_get_property;
  gobject_class->finalize = gst_svm_detect_finalize;

  const GParamFlags rw = (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS);
  const GParamFlags live = (GParamFlags)(rw | GST_PARAM_MUTABLE_PLAYING);
  g_object_class_install_property(
      gobject_class, PROP_MODEL,
      g_param_spec_string(
          "model", "Model",
          "SVM model file written by sf-svm-train (OpenCV SVM plus feature configuration). "
          "NULL uses the default model shipped with gst-stiffflop. Read when the element starts.",
          DEFAULT_MODEL, rw));
  g_object_class_install_property(
      gobject_class, PROP_PATCH_SIZE,
      g_param_spec_int(
          "patch-size", "Patch size",
          "Side of the square patches in pixels. Must equal the patch size the model was "
          "trained for (checked at start).",
          8, 256, DEFAULT_PATCH_SIZE, rw));
  g_object_class_install_property(
      gobject_class, PROP_STRIDE,
      g_param_spec_int(
          "stride", "Stride",
          "Distance between patch origins in pixels; 0 uses the patch size (no overlap). "
          "Smaller strides give a finer score grid at a higher cost. Read at start.",
          0, 1024, DEFAULT_STRIDE, rw));
  g_object_class_install_property(
      gobject_class, PROP_CALIBRATION,
      g_param_spec_string(
          "calibration", "Calibration",
          "Camera calibration file (OpenCV YAML/XML or ROS camera_info) for the distance and "
          "the 3-D centre line. Without it the intrinsics recorded in the detection meta by an "
          "upstream element are used, if any; otherwise only pixel results are given.",
          DEFAULT_CALIBRATION, rw));
  g_object_class_install_property(
      gobject_class, PROP_ARM_DIAMETER,
      g_param_spec_double(
          "arm-diameter", "Arm diameter",
          "Real diameter of the arm in millimetres, from which the distance is computed.", 0.1,
          1000.0, DEFAULT_ARM_DIAMETER, live));
  g_object_class_install_property(
      gobject_class, PROP_N_POINTS,
      g_param_spec_uint("n-points", "Centre-line points",
                        "Number of centre-line samples at which the diameter is measured.", 2, 500,
                        DEFAULT_N_POINTS, live));
  g_object_class_install_property(
      gobject_class, PROP_SMOOTHING,
      g_param_spec_double(
          "smoothing", "Score smoothing",
          "Gaussian sigma, in patches, of the smoothing of the patch scores before the arm "
          "region is taken (0 = none).",
          0.0, 5.0, DEFAULT_SMOOTHING, live));
  g_object_class_install_property(
      gobject_class, PROP_MIN_REGION,
      g_param_spec_uint("min-region", "Minimum region",
                        "Smallest arm region, in patches, that is reported as an arm.", 1, 100000,
                        DEFAULT_MIN_REGION, live));
  g_object_class_install_property(
      gobject_class, PROP_REFINE_EDGES,
      g_param_spec_boolean(
          "refine-edges", "Refine edges",
          "Refine the arm's edges below patch resolution on the image's colour edges along "
          "each perpendicular (improves diameter and distance).",
          DEFAULT_REFINE_EDGES, live));
  g_object_class_install_property(
      gobject_class, PROP_MODEL_INFO,
      g_param_spec_string(
          "model-info", "Model information",
          "Description of the loaded model (file, kernel, parameters, support vectors); empty "
          "before the element starts.",
          "", (GParamFlags)(G_PARAM_READABLE | G_PARAM_STATIC_STRINGS)));

  gst_element_class_set_static_metadata(
      element_class, "STIFF-FLOP arm detector (SVM)", "Filter/Analyzer/Video",
      "Detects the STIFF-FLOP arm with a trainable patch SVM and measures its centre line, "
      "diameter and distance",
      "gst-stiffflop developers");
  gst_element_class_add_static_pad_template(element_class, &sink_template);
  gst_element_class_add_static_pad_template(element_class, &src_template);

  trans_class->start = GST_DEBUG_FUNCPTR(gst_svm_detect_start);
  trans_class->stop = GST_DEBUG_FUNCPTR(gst_svm_detect_stop);
  trans_class->set_caps = GST_DEBUG_FUNCPTR(gst_svm_detect_set_caps);
  trans_class->transform_ip = GST_DEBUG_FUNCPTR(gst_svm_detect_transform_ip);
  trans_class->passthrough_on_same_caps = FALSE;
}

static void gst_svm_detect_init(GstSvmDetect *self) {
  self->model = g_strdup(DEFAULT_MODEL);
  self->patch_size = DEFAULT_PATCH_SIZE;
  self->stride = DEFAULT_STRIDE;
  self->calibration = g_strdup(DEFAULT_CALIBRATION);
  self->arm_diameter = DEFAULT_ARM_DIAMETER;
  self->n_points = DEFAULT_N_POINTS;
  self->smoothing = DEFAULT_SMOOTHING;
  self->min_region = DEFAULT_MIN_REGION;
  self->refine_edges = DEFAULT_REFINE_EDGES;
  self->impl = new SvmDetectImpl();
  gst_video_info_init(&self->info);
  gst_base_transform_set_in_place(GST_BASE_TRANSFORM(self), TRUE);
  gst_base_transform_set_passthrough(GST_BASE_TRANSFORM(self), FALSE);
}
