/* gst-stiffflop
 *
 * SECTION:element-ringdetect
 * @title: ringdetect
 *
 * Finds the green ring markers of the STIFF-FLOP arm and measures each as a 3-D circle: a
 * green mask (HSV-style thresholds evaluated directly on RGB/BGR(x) or on UYVY/YUY2/I420/NV12
 * as capture cards deliver them), contours filtered by documented rules, each band split into
 * its two edges, a RANSAC ellipse fit per edge (samples of a fraction of the arc, Sampson
 * scoring), sub-pixel edge points along the colour gradient and an orthogonal-distance
 * refinement, undistortion of the points with the calibration, the closed-form circle pose of
 * each edge ellipse (both solutions), the choice between them by the band's two edges, the
 * previous frame and the neighbouring rings, and ring numbers along the arm (0 = base) kept over
 * frames. The ring centre is the true 3-D centre (its projection is free of the perspective
 * bias of the ellipse centre).
 *
 * Frames pass through untouched. Each ring is written as a #GstSfRing entry of the buffer's
 * #GstSfDetectionMeta (both edge ellipses in edge-based pixels, undistorted when the
 * calibration has distortion; residual, inlier ratio, arc fraction, confidence, pose and the
 * alternative pose) and as one #GstVideoRegionOfInterestMeta of type "ring-marker".
 * Every ring with a pose also carries the covariance of its centre (@has_covariance,
 * @center_cov: mm^2, camera frame, upper triangle xx xy xz yy yz zz), so that an observer can
 * weigh it: from the joint band fit (the centre block of s^2 (J^T W J + prior)^-1, s the
 * robust residual scale, times the residuals' autocorrelation factor, plus a per-edge offset
 * term, times a calibration factor measured on the benchmark), else propagated from the edge
 * ellipses through the closed-form pose; where the two ambiguity branches are not clearly
 * separated it is widened by half the outer product of their centres' difference (see
 * docs/ringdetect.md, "Centre uncertainty").
 * Without calibration the element works in pixels only: the meta's camera is marked
 * invalid and no ring has a pose. A calibration made for another image size is an error.
 *
 * ## Example launch lines
 * |[
 * gst-launch-1.0 armsynthsrc num-buffers=100 ! ringdetect calibration=cam.yaml ! metajson
 * location=rings.jsonl ! fakesink gst-launch-1.0 decklinkvideosrc ! deinterlace ! ringdetect
 * calibration=endo.yaml ring-diameter=14 band-width=3 ! fakesink
 * ]|
 */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include <gst/base/gstbasetransform.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>

#include <opencv2/imgcodecs.hpp>

#include "common/sf-element-util.h"
#include "ring/ring_detector.h"

GST_DEBUG_CATEGORY_STATIC(gst_ring_detect_debug);
#define GST_CAT_DEFAULT gst_ring_detect_debug

#define GST_TYPE_RING_DETECT (gst_ring_detect_get_type())
G_DECLARE_FINAL_TYPE(GstRingDetect, gst_ring_detect, GST, RING_DETECT, GstBaseTransform)

#define GST_TYPE_RING_DETECT_BASE_SIDE (gst_ring_detect_base_side_get_type())

enum {
  PROP_0,
  PROP_CALIBRATION_FILE,
  PROP_RING_DIAMETER,
  PROP_BAND_WIDTH,
  PROP_HUE_MIN,
  PROP_HUE_MAX,
  PROP_SAT_MIN,
  PROP_VAL_MIN,
  PROP_DARK_MARGIN,
  PROP_EDGE_LUMA_WEIGHT,
  PROP_MIN_SIZE,
  PROP_MAX_SIZE,
  PROP_RANSAC_ITERATIONS,
  PROP_SAMPLE_FRACTION,
  PROP_MAX_RESIDUAL,
  PROP_EXPECTED_RINGS,
  PROP_MIN_EDGES,
  PROP_BASE_SIDE,
  PROP_TRACK_EDGES,
  PROP_CHROMA_FROM_LUMA,
  PROP_OUTLINE_WEIGHT,
  PROP_DEBUG_MASK_LOCATION,
};

#define DEFAULT_RING_DIAMETER 14.0 /* the STIFF-FLOP arm: bands are painted on its 14 mm tube */
#define DEFAULT_BAND_WIDTH 3.0
#define DEFAULT_HUE_MIN 75.0
#define DEFAULT_HUE_MAX 165.0
#define DEFAULT_SAT_MIN 0.30
#define DEFAULT_VAL_MIN 15.0
#define DEFAULT_DARK_MARGIN 4.0      /* 2.8 sigma of the 2x2 mean's G - R at 2 DN sensor noise */
#define DEFAULT_EDGE_LUMA_WEIGHT 2.0 /* edge image: greenness + 2 x darkness */
#define DEFAULT_MIN_SIZE 16.0
#define DEFAULT_MAX_SIZE 1800.0
#define DEFAULT_RANSAC_ITERATIONS 64
#define DEFAULT_SAMPLE_FRACTION 0.10
#define DEFAULT_MAX_RESIDUAL 0.6
#define DEFAULT_EXPECTED_RINGS 3
#define DEFAULT_MIN_EDGES 2
#define DEFAULT_BASE_SIDE sf::ring::BaseSide::Auto
#define DEFAULT_TRACK_EDGES TRUE
#define DEFAULT_CHROMA_FROM_LUMA TRUE
#define DEFAULT_OUTLINE_WEIGHT 0.0

struct RingDetectImpl {
  sf::ring::RingDetector detector;
  std::vector<sf::ring::RingDetection> rings;
  sf::CameraModel cam;
  bool have_cam = false;
  guint64 frame = 0;
};

struct _GstRingDetect {
  GstBaseTransform parent;

  /* properties (object lock) */
  gchar *calibration_file;
  gdouble ring_diameter, band_width;
  gdouble hue_min, hue_max, sat_min, val_min, dark_margin, edge_luma_weight;
  gdouble min_size, max_size;
  gint ransac_iterations;
  gdouble sample_fraction, max_residual;
  gint expected_rings, min_edges;
  gint base_side;
  gboolean track_edges;
  gboolean chroma_from_luma;
  gdouble outline_weight;
  gchar *debug_mask_location;

  /* streaming state */
  GstVideoInfo info;
  gboolean chroma_h_cosited, chroma_v_cosited; /* the caps' chroma-site */
  RingDetectImpl *impl;
};

G_DEFINE_TYPE_WITH_CODE(GstRingDetect, gst_ring_detect, GST_TYPE_BASE_TRANSFORM,
                        GST_DEBUG_CATEGORY_INIT(gst_ring_detect_debug, "ringdetect", 0,
                                                "stiffflop green ring marker detection"));
GST_ELEMENT_REGISTER_DEFINE(ringdetect, "ringdetect", GST_RANK_NONE, GST_TYPE_RING_DETECT);

#define RING_CAPS                                                                                  \
  GST_VIDEO_CAPS_MAKE("{ RGB, BGR, RGBx, BGRx, xRGB, xBGR, RGBA, BGRA, ARGB, "                     \
                      "ABGR, UYVY, YUY2, I420, NV12 }")

static GstStaticPadTemplate sink_template =
    GST_STATIC_PAD_TEMPLATE("sink", GST_PAD_SINK, GST_PAD_ALWAYS, GST_STATIC_CAPS(RING_CAPS));
static GstStaticPadTemplate src_template =
    GST_STATIC_PAD_TEMPLATE("src", GST_PAD_SRC, GST_PAD_ALWAYS, GST_STATIC_CAPS(RING_CAPS));

static GType gst_ring_detect_base_side_get_type(void) {
  static GType type = 0;
  static const GEnumValue values[] = {
      {(gint)sf::ring::BaseSide::Auto,
       "The end of the ring chain beyond whose ring the arm's tube is seen to continue "
       "(its mount; needs a calibration), else the end that points at the nearer image "
       "border (the arm enters the image at its base)",
       "auto"},
      {(gint)sf::ring::BaseSide::Left, "The leftmost end of the chain", "left"},
      {(gint)sf::ring::BaseSide::Right, "The rightmost end of the chain", "right"},
      {(gint)sf::ring::BaseSide::Top, "The topmost end of the chain", "top"},
      {(gint)sf::ring::BaseSide::Bottom, "The bottom end of the chain", "bottom"},
      {(gint)sf::ring::BaseSide::Near, "The end nearest to the camera", "near"},
      {(gint)sf::ring::BaseSide::Far, "The end farthest from the camera", "far"},
      {0, NULL, NULL},
  };
  if (g_once_init_enter(&type)) {
    GType t = g_enum_register_static("GstRingDetectBaseSide", values);
    g_once_init_leave(&type, t);
  }
  return type;
}

static sf::ring::PixelLayout layout_for(GstVideoFormat f, gboolean *ok) {
  *ok = TRUE;
  switch (f) {
  case GST_VIDEO_FORMAT_RGB:
    return sf::ring::PixelLayout::RGB;
  case GST_VIDEO_FORMAT_BGR:
    return sf::ring::PixelLayout::BGR;
  case GST_VIDEO_FORMAT_RGBx:
  case GST_VIDEO_FORMAT_RGBA:
    return sf::ring::PixelLayout::RGBx;
  case GST_VIDEO_FORMAT_BGRx:
  case GST_VIDEO_FORMAT_BGRA:
    return sf::ring::PixelLayout::BGRx;
  case GST_VIDEO_FORMAT_xRGB:
  case GST_VIDEO_FORMAT_ARGB:
    return sf::ring::PixelLayout::xRGB;
  case GST_VIDEO_FORMAT_xBGR:
  case GST_VIDEO_FORMAT_ABGR:
    return sf::ring::PixelLayout::xBGR;
  case GST_VIDEO_FORMAT_UYVY:
    return sf::ring::PixelLayout::UYVY;
  case GST_VIDEO_FORMAT_YUY2:
    return sf::ring::PixelLayout::YUY2;
  case GST_VIDEO_FORMAT_I420:
    return sf::ring::PixelLayout::I420;
  case GST_VIDEO_FORMAT_NV12:
    return sf::ring::PixelLayout::NV12;
  default:
    *ok = FALSE;
    return sf::ring::PixelLayout::RGB;
  }
}

static void gst_ring_detect_set_property(GObject *object, guint prop_id, const GValue *value,
                                         GParamSpec *pspec) {
  GstRingDetect *self = GST_RING_DETECT(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_CALIBRATION_FILE:
    g_free(self->calibration_file);
    self->calibration_file = g_value_dup_string(value);
    break;
  case PROP_RING_DIAMETER:
    self->ring_diameter = g_value_get_double(value);
    break;
  case PROP_BAND_WIDTH:
    self->band_width = g_value_get_double(value);
    break;
  case PROP_HUE_MIN:
    self->hue_min = g_value_get_double(value);
    break;
  case PROP_HUE_MAX:
    self->hue_max = g_value_get_double(value);
    break;
  case PROP_SAT_MIN:
    self->sat_min = g_value_get_double(value);
    break;
  case PROP_VAL_MIN:
    self->val_min = g_value_get_double(value);
    break;
  case PROP_DARK_MARGIN:
    self->dark_margin = g_value_get_double(value);
    break;
  case PROP_EDGE_LUMA_WEIGHT:
    self->edge_luma_weight = g_value_get_double(value);
    break;
  case PROP_MIN_SIZE:
    self->min_size = g_value_get_double(value);
    break;
  case PROP_MAX_SIZE:
    self->max_size = g_value_get_double(value);
    break;
  case PROP_RANSAC_ITERATIONS:
    self->ransac_iterations = g_value_get_int(value);
    break;
  case PROP_SAMPLE_FRACTION:
    self->sample_fraction = g_value_get_double(value);
    break;
  case PROP_MAX_RESIDUAL:
    self->max_residual = g_value_get_double(value);
    break;
  case PROP_EXPECTED_RINGS:
    self->expected_rings = g_value_get_int(value);
    break;
  case PROP_MIN_EDGES:
    self->min_edges = g_value_get_int(value);
    break;
  case PROP_BASE_SIDE:
    self->base_side = g_value_get_enum(value);
    break;
  case PROP_TRACK_EDGES:
    self->track_edges = g_value_get_boolean(value);
    break;
  case PROP_CHROMA_FROM_LUMA:
    self->chroma_from_luma = g_value_get_boolean(value);
    break;
  case PROP_OUTLINE_WEIGHT:
    self->outline_weight = g_value_get_double(value);
    break;
  case PROP_DEBUG_MASK_LOCATION:
    g_free(self->debug_mask_location);
    self->debug_mask_location = g_value_dup_string(value);
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void gst_ring_detect_get_property(GObject *object, guint prop_id, GValue *value,
                                         GParamSpec *pspec) {
  GstRingDetect *self = GST_RING_DETECT(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_CALIBRATION_FILE:
    g_value_set_string(value, self->calibration_file);
    break;
  case PROP_RING_DIAMETER:
    g_value_set_double(value, self->ring_diameter);
    break;
  case PROP_BAND_WIDTH:
    g_value_set_double(value, self->band_width);
    break;
  case PROP_HUE_MIN:
    g_value_set_double(value, self->hue_min);
    break;
  case PROP_HUE_MAX:
    g_value_set_double(value, self->hue_max);
    break;
  case PROP_SAT_MIN:
    g_value_set_double(value, self->sat_min);
    break;
  case PROP_VAL_MIN:
    g_value_set_double(value, self->val_min);
    break;
  case PROP_DARK_MARGIN:
    g_value_set_double(value, self->dark_margin);
    break;
  case PROP_EDGE_LUMA_WEIGHT:
    g_value_set_double(value, self->edge_luma_weight);
    break;
  case PROP_MIN_SIZE:
    g_value_set_double(value, self->min_size);
    break;
  case PROP_MAX_SIZE:
    g_value_set_double(value, self->max_size);
    break;
  case PROP_RANSAC_ITERATIONS:
    g_value_set_int(value, self->ransac_iterations);
    break;
  case PROP_SAMPLE_FRACTION:
    g_value_set_double(value, self->sample_fraction);
    break;
  case PROP_MAX_RESIDUAL:
    g_value_set_double(value, self->max_residual);
    break;
  case PROP_EXPECTED_RINGS:
    g_value_set_int(value, self->expected_rings);
    break;
  case PROP_MIN_EDGES:
    g_value_set_int(value, self->min_edges);
    break;
  case PROP_BASE_SIDE:
    g_value_set_enum(value, self->base_side);
    break;
  case PROP_TRACK_EDGES:
    g_value_set_boolean(value, self->track_edges);
    break;
  case PROP_CHROMA_FROM_LUMA:
    g_value_set_boolean(value, self->chroma_from_luma);
    break;
  case PROP_OUTLINE_WEIGHT:
    g_value_set_double(value, self->outline_weight);
    break;
  case PROP_DEBUG_MASK_LOCATION:
    g_value_set_string(value, self->debug_mask_location);
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static gboolean gst_ring_detect_start(GstBaseTransform *trans) {
  GstRingDetect *self = GST_RING_DETECT(trans);
  delete self->impl;
  self->impl = new RingDetectImpl();
  return TRUE;
}

static gboolean gst_ring_detect_stop(GstBaseTransform *trans) {
  GstRingDetect *self = GST_RING_DETECT(trans);
  delete self->impl;
  self->impl = NULL;
  return TRUE;
}

static gboolean gst_ring_detect_set_caps(GstBaseTransform *trans, GstCaps *incaps,
                                         GstCaps *outcaps) {
  GstRingDetect *self = GST_RING_DETECT(trans);
  (void)outcaps;
  GstVideoInfo info;
  if (!gst_video_info_from_caps(&info, incaps)) {
    GST_ELEMENT_ERROR(self, STREAM, FORMAT, ("Unsupported video caps."),
                      ("caps %" GST_PTR_FORMAT, incaps));
    return FALSE;
  }
  if (GST_VIDEO_INFO_IS_INTERLACED(&info)) {
    GST_ELEMENT_ERROR(
        self, STREAM, FORMAT,
        ("Interlaced video is not supported: put a deinterlace element before ringdetect."),
        (NULL));
    return FALSE;
  }
  GST_OBJECT_LOCK(self);
  gchar *calib = g_strdup(self->calibration_file);
  GST_OBJECT_UNLOCK(self);
  sf::CameraModel cam;
  bool have = false;
  if (calib && *calib) {
    std::string err;
    if (!sf::loadCalibrationForCaps(calib, &info, &cam, &err)) {
      GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS,
                        ("Camera calibration \"%s\" cannot be used: %s.", calib, err.c_str()),
                        (NULL));
      g_free(calib);
      return FALSE;
    }
    have = true;
  } else {
    GST_INFO_OBJECT(self, "no calibration: rings are measured in pixels only (no pose)");
  }
  g_free(calib);
  self->info = info;
  /* Where the subsampled chroma sits. GStreamer 1.22.0's gst_video_info_from_caps replaces the
   * caps' chroma-site with its default when the caps carry no colorimetry (measured: jpeg on
   * 1080p NV12 comes back as mpeg2), so the field is read from the caps themselves. Unknown:
   * MPEG-2, GStreamer's HD default. The DV alternate-line flag is not modelled. */
  {
    const gchar *site_str =
        gst_structure_get_string(gst_caps_get_structure(incaps, 0), "chroma-site");
    GstVideoChromaSite site =
        site_str ? gst_video_chroma_site_from_string(site_str) : GST_VIDEO_INFO_CHROMA_SITE(&info);
    if (site == GST_VIDEO_CHROMA_SITE_UNKNOWN)
      site = GST_VIDEO_CHROMA_SITE_MPEG2;
    self->chroma_h_cosited = (site & GST_VIDEO_CHROMA_SITE_H_COSITED) != 0;
    self->chroma_v_cosited = (site & GST_VIDEO_CHROMA_SITE_V_COSITED) != 0;
    if (GST_VIDEO_INFO_IS_YUV(&info))
      GST_INFO_OBJECT(self, "chroma sited %s horizontally, %s vertically",
                      self->chroma_h_cosited ? "on the even luma sample" : "between luma samples",
                      self->chroma_v_cosited ? "on the even luma row" : "between luma rows");
  }
  if (!self->impl)
    self->impl = new RingDetectImpl();
  self->impl->cam = cam;
  self->impl->have_cam = have;
  self->impl->detector.setCamera(have ? &self->impl->cam : NULL);
  return TRUE;
}

static void fill_ring(const sf::ring::RingDetection &d, GstSfRing *r) {
  gst_sf_ring_init(r);
  r->index = d.index;
  r->track_id = d.track_id;
  r->n_edges = (guint)d.n_edges;
  for (int k = 0; k < d.n_edges && k < GST_SF_MAX_EDGES; ++k) {
    const sf::ring::Ellipse &e = d.edges[k].ellipse;
    r->edges[k].cx = e.cx;
    r->edges[k].cy = e.cy;
    r->edges[k].a = e.a;
    r->edges[k].b = e.b;
    r->edges[k].angle = e.theta * 180.0 / G_PI;
  }
  r->undistorted = d.undistorted;
  r->fit_residual_px = d.residual_px;
  r->inlier_ratio = d.inlier_ratio;
  r->arc_fraction = d.arc_fraction;
  r->confidence = d.confidence;
  r->has_pose = d.has_pose;
  if (d.has_pose) {
    for (int i = 0; i < 3; ++i) {
      r->center[i] = d.center[i];
      r->normal[i] = d.normal[i];
      r->alt_center[i] = d.alt_center[i];
      r->alt_normal[i] = d.alt_normal[i];
    }
    /* Centre covariance (mm^2, camera frame), upper triangle xx xy xz yy yz zz. */
    r->has_covariance = d.has_cov;
    if (d.has_cov) {
      const cv::Matx33d &c = d.center_cov;
      const double tri[6] = {c(0, 0), c(0, 1), c(0, 2), c(1, 1), c(1, 2), c(2, 2)};
      for (int i = 0; i < 6; ++i)
        r->center_cov[i] = tri[i];
    }
  }
}

static GstFlowReturn gst_ring_detect_transform_ip(GstBaseTransform *trans, GstBuffer *buf) {
  GstRingDetect *self = GST_RING_DETECT(trans);
  RingDetectImpl *impl = self->impl;
  if (!impl)
    return GST_FLOW_FLUSHING;

  /* Settings of this frame. */
  sf::ring::RingDetectorParams p = impl->detector.params();
  GST_OBJECT_LOCK(self);
  p.colour.hue_min = self->hue_min;
  p.colour.hue_max = self->hue_max;
  p.colour.sat_min = self->sat_min;
  p.colour.val_min = self->val_min;
  p.colour.dark_margin = self->dark_margin;
  p.edge_luma_weight = self->edge_luma_weight;
  p.rules.min_size = self->min_size;
  p.rules.max_size = MAX(self->max_size, self->min_size);
  p.ransac.iterations = self->ransac_iterations;
  p.ransac.sample_fraction = self->sample_fraction;
  p.max_residual_px = self->max_residual;
  p.ring_diameter_mm = self->ring_diameter;
  p.band_width_mm = self->band_width;
  p.max_rings = self->expected_rings;
  p.min_edges = self->min_edges;
  p.identity.base_side = (sf::ring::BaseSide)self->base_side;
  p.temporal_start = self->track_edges;
  p.outline_weight_px = self->outline_weight;
  const bool chroma_from_luma = self->chroma_from_luma;
  gchar *mask_location = g_strdup(self->debug_mask_location);
  GST_OBJECT_UNLOCK(self);

  GstVideoFrame frame;
  if (!gst_video_frame_map(&frame, &self->info, buf, GST_MAP_READ)) {
    g_free(mask_location);
    GST_ELEMENT_ERROR(self, STREAM, FAILED, ("Could not map the video frame."), (NULL));
    return GST_FLOW_ERROR;
  }
  gboolean ok;
  sf::ring::ImageView view;
  view.layout = layout_for(GST_VIDEO_FRAME_FORMAT(&frame), &ok);
  view.width = GST_VIDEO_FRAME_WIDTH(&frame);
  view.height = GST_VIDEO_FRAME_HEIGHT(&frame);
  for (guint i = 0; i < GST_VIDEO_FRAME_N_PLANES(&frame) && i < 3; ++i) {
    view.plane[i] = (const std::uint8_t *)GST_VIDEO_FRAME_PLANE_DATA(&frame, i);
    view.stride[i] = GST_VIDEO_FRAME_PLANE_STRIDE(&frame, i);
  }
  view.bt709 = GST_VIDEO_INFO_COLORIMETRY(&self->info).matrix == GST_VIDEO_COLOR_MATRIX_BT709;
  /* JPEG / MJPEG decoders (jpegdec, a V4L2 USB camera) give full-range YUV. */
  view.full_range = GST_VIDEO_INFO_COLORIMETRY(&self->info).range == GST_VIDEO_COLOR_RANGE_0_255;
  view.chroma_from_luma = chroma_from_luma;
  view.chroma_h_cosited = self->chroma_h_cosited;
  view.chroma_v_cosited = self->chroma_v_cosited;

  const gint w = view.width, h = view.height;
  try {
    impl->detector.setParams(p);
    // After a seek or lost frames last frame's edges say nothing about this one.
    if (GST_BUFFER_FLAG_IS_SET(buf, GST_BUFFER_FLAG_DISCONT))
      impl->detector.forgetLastFrame();
    impl->detector.detect(view, impl->rings);
    if (mask_location && *mask_location) {
      gchar *path = g_strdup_printf(mask_location, (guint)impl->frame);
      if (!impl->detector.coarseMask().empty())
        cv::imwrite(path, impl->detector.coarseMask());
      g_free(path);
    }
  } catch (const std::exception &e) {
    gst_video_frame_unmap(&frame);
    g_free(mask_location);
    GST_ELEMENT_ERROR(self, LIBRARY, FAILED, ("Ring detection failed: %s.", e.what()), (NULL));
    return GST_FLOW_ERROR;
  }
  gst_video_frame_unmap(&frame);
  g_free(mask_location);
  impl->frame++;

  GstSfDetectionMeta *meta = gst_buffer_get_or_add_sf_detection_meta(buf, w, h);
  GstSfCameraModel cm = {};
  if (impl->have_cam)
    sf::toMeta(impl->cam, &cm);
  else
    cm.valid = FALSE;
  gst_sf_detection_meta_set_camera(meta, &cm);
  gst_sf_detection_meta_set_frame(meta, "camera");
  for (const auto &d : impl->rings) {
    GstSfRing r;
    fill_ring(d, &r);
    gst_sf_detection_meta_add_ring(meta, &r);
    gst_sf_buffer_add_ring_roi(buf, &r);
  }
  GST_LOG_OBJECT(self, "%zu rings (%d candidates, %d edges accepted)", impl->rings.size(),
                 impl->detector.stats().candidates, impl->detector.stats().edges_accepted);
  return GST_FLOW_OK;
}

static void gst_ring_detect_finalize(GObject *object) {
  GstRingDetect *self = GST_RING_DETECT(object);
  g_free(self->calibration_file);
  g_free(self->debug_mask_location);
  delete self->impl;
  self->impl = NULL;
  G_OBJECT_CLASS(gst_ring_detect_parent_class)->finalize(object);
}

#define RW_PLAYING                                                                                 \
  (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING)
#define RW_READY (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_READY)

static void gst_ring_detect_class_init(GstRingDetectClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);

  gobject_class->set_property = gst_ring_detect_set_property;
  gobject_class->get_property = gst_ring_detect_get_property;
  gobject_class->finalize = gst_ring_detect_finalize;

  g_object_class_install_property(
      gobject_class, PROP_CALIBRATION_FILE,
      g_param_spec_string(
          "calibration", "Calibration file",
          "OpenCV (YAML/XML/JSON, as written by cv::FileStorage or cameracalibrate) or ROS "
          "camera_info calibration of the camera; its image size must match the stream. Without "
          "it rings are measured in pixels only, with no 3-D pose",
          NULL, RW_READY));
  g_object_class_install_property(gobject_class, PROP_RING_DIAMETER,
                                  g_param_spec_double("ring-diameter", "Ring diameter",
                                                      "Outer diameter of the ring markers (mm)",
                                                      1.0, 200.0, DEFAULT_RING_DIAMETER,
                                                      RW_PLAYING));
  g_object_class_install_property(gobject_class, PROP_BAND_WIDTH,
                                  g_param_spec_double("band-width", "Band width",
                                                      "Width of the green band along the arm (mm)",
                                                      0.2, 50.0, DEFAULT_BAND_WIDTH, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_HUE_MIN,
      g_param_spec_double(
          "hue-min", "Hue minimum",
          "Lowest hue counted as marker green (degrees; green is 120, the test needs green to be "
          "the largest channel, i.e. 60..180)",
          60.0, 180.0, DEFAULT_HUE_MIN, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_HUE_MAX,
      g_param_spec_double("hue-max", "Hue maximum",
                          "Highest hue counted as marker green (degrees, 60..180)", 60.0, 180.0,
                          DEFAULT_HUE_MAX, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_SAT_MIN,
      g_param_spec_double("sat-min", "Saturation minimum",
                          "Lowest HSV saturation (max-min)/max counted as marker green (0..1)", 0.0,
                          1.0, DEFAULT_SAT_MIN, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_VAL_MIN,
      g_param_spec_double("val-min", "Value minimum",
                          "Lowest HSV value (largest channel) counted as marker green (0..255)",
                          0.0, 255.0, DEFAULT_VAL_MIN, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_DARK_MARGIN,
      g_param_spec_double(
          "dark-margin", "Dark margin",
          "Pixels darker than val-min count as marker green when, averaged over 2x2 pixels, green "
          "exceeds both red and blue by this many DN (about 3 noise sigmas of that mean: 4 at 2 "
          "DN sensor noise); used to re-segment band candidates whose edges failed and to find "
          "bands in shade throughout. 0 turns the dark rule off",
          0.0, 255.0, DEFAULT_DARK_MARGIN, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_EDGE_LUMA_WEIGHT,
      g_param_spec_double(
          "edge-luma-weight", "Edge luma weight",
          "Weight of the darkness 255 - (R+G+B)/3 added to the greenness 2G-R-B in the image "
          "where the band edges are located to sub-pixel precision: bands darker than a light "
          "sleeve give a brightness step as well as a colour step (2: edge points scattered 1.9x "
          "less than on greenness alone on a step of the default arm's colours). 0 locates the "
          "edges on greenness "
          "alone (for bands as bright as the sleeve, or a sleeve with strong highlights). The "
          "colour mask does not use it",
          0.0, 8.0, DEFAULT_EDGE_LUMA_WEIGHT, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_MIN_SIZE,
      g_param_spec_double("min-size", "Minimum size",
                          "Smallest extent of a ring band in the image (px)", 4.0, 10000.0,
                          DEFAULT_MIN_SIZE, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_MAX_SIZE,
      g_param_spec_double("max-size", "Maximum size",
                          "Largest extent of a ring band in the image (px)", 4.0, 10000.0,
                          DEFAULT_MAX_SIZE, RW_PLAYING));
  g_object_class_install_property(gobject_class, PROP_RANSAC_ITERATIONS,
                                  g_param_spec_int("ransac-iterations", "RANSAC iterations",
                                                   "Ellipse hypotheses tried per band edge", 1,
                                                   10000, DEFAULT_RANSAC_ITERATIONS, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_SAMPLE_FRACTION,
      g_param_spec_double(
          "sample-fraction", "Sample fraction",
          "Fraction of an edge's contour points in each RANSAC sample (at least 6 points)", 0.01,
          1.0, DEFAULT_SAMPLE_FRACTION, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_MAX_RESIDUAL,
      g_param_spec_double(
          "max-residual", "Maximum residual",
          "Acceptance limit of an edge fit: RMS orthogonal distance of its sub-pixel edge points "
          "to the ellipse (px)",
          0.01, 20.0, DEFAULT_MAX_RESIDUAL, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_EXPECTED_RINGS,
      g_param_spec_int(
          "expected-rings", "Expected rings",
          "Number of ring markers on the arm (3 on the two-segment arm): at most this many (the "
          "most confident) are reported and numbered 0..N-1 from the base; rings whose place on "
          "the arm the view does not pin down stay unnumbered (-1). 0 = unknown: no limit, and "
          "rings are numbered only when the base end of the arm is seen",
          0, 64, DEFAULT_EXPECTED_RINGS, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_MIN_EDGES,
      g_param_spec_int(
          "min-edges", "Minimum edges",
          "Band edges a ring needs: 2 (both edges, consistent in 3-D: no false rings from lone "
          "green arcs) or 1 (also rings with only one edge visible)",
          1, 2, DEFAULT_MIN_EDGES, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_BASE_SIDE,
      g_param_spec_enum(
          "base-side", "Base side",
          "Which end of the chain of rings is the arm's base (ring 0) when no earlier frame "
          "says so",
          GST_TYPE_RING_DETECT_BASE_SIDE, (gint)DEFAULT_BASE_SIDE, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_TRACK_EDGES,
      g_param_spec_boolean(
          "track-edges", "Track edges",
          "Start the fit of an edge that a ring of the previous frame (with a pose) explains "
          "from that edge, moved onto this frame's contour, instead of a RANSAC search, and "
          "refine it in one sub-pixel pass instead of two: about 20 % less CPU on video. Only "
          "rings whose centre is known to 1 mm (standard deviation) seed the next frame, and not "
          "their thin, edge-on edges (b/a < 0.15); new rings are still searched in every frame, an "
          "edge "
          "the prediction does not fit falls back to the full search, and the prediction is "
          "dropped at a discontinuity. Off: every edge is searched afresh in every frame (see "
          "docs/ringdetect.md)",
          DEFAULT_TRACK_EDGES, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_CHROMA_FROM_LUMA,
      g_param_spec_boolean(
          "chroma-from-luma", "Chroma from luma",
          "I420 and NV12 input, and 4:2:2 whose caps say chroma-site=jpeg, read in place: move "
          "each pixel's chroma along the chroma-luma slope of its nearest chroma samples to its "
          "own luma, which places band edges better (on the benchmark's NV12 arm scenes: 3-D "
          "centre error 0.072-0.076 against 0.084-0.086 mm, half-arc edges 0.27-0.28 against "
          "0.32-0.33 px at 40-80 mm). Off: bilinear chroma. The chroma sits where the caps' "
          "chroma-site says (MPEG-2 when they do not). No effect on RGB, and on co-sited 4:2:2 "
          "(capture cards), whose chroma the luma step places (see docs/ringdetect.md)",
          DEFAULT_CHROMA_FROM_LUMA, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_OUTLINE_WEIGHT,
      g_param_spec_double(
          "outline-weight", "Outline weight (px)",
          "When > 0, each band's pose is refitted with every edge point weighed by (d / this)^2 "
          "(at least 0.05), d its distance in px from the arm's outline, where the band edges are "
          "located worst; 12 follows the points' measured error. On the benchmark's arm scenes "
          "at 12: half-arc edge centres 0.256-0.288 against 0.278-0.315 px, 3-D centre error "
          "0.037-0.038 against 0.042-0.044 mm. 0 (off) is the default because with it the whole "
          "chain's alarm-delay benchmark alarms one frame late on 2 of 6 noise seeds (see "
          "docs/ringdetect.md)",
          0.0, 100.0, DEFAULT_OUTLINE_WEIGHT, RW_PLAYING));
  g_object_class_install_property(
      gobject_class, PROP_DEBUG_MASK_LOCATION,
      g_param_spec_string(
          "debug-mask-location", "Debug mask location",
          "When set, the green mask of every frame (half resolution) is written to this file "
          "name pattern with the frame number, e.g. /tmp/mask-%05d.pgm (slow: for tuning the "
          "colour thresholds)",
          NULL, RW_PLAYING));

  gst_element_class_set_static_metadata(
      element_class, "Green ring marker detector", "Filter/Analyzer/Video",
      "Finds the green ring markers of the STIFF-FLOP arm, fits their edges to sub-pixel "
      "accuracy and attaches each ring's 3-D circle pose as detection metadata",
      "gst-stiffflop developers");
  gst_element_class_add_static_pad_template(element_class, &sink_template);
  gst_element_class_add_static_pad_template(element_class, &src_template);

  trans_class->start = GST_DEBUG_FUNCPTR(gst_ring_detect_start);
  trans_class->stop = GST_DEBUG_FUNCPTR(gst_ring_detect_stop);
  trans_class->set_caps = GST_DEBUG_FUNCPTR(gst_ring_detect_set_caps);
  trans_class->transform_ip = GST_DEBUG_FUNCPTR(gst_ring_detect_transform_ip);
  trans_class->passthrough_on_same_caps = FALSE;

  gst_type_mark_as_plugin_api(GST_TYPE_RING_DETECT_BASE_SIDE, (GstPluginAPIFlags)0);
}

static void gst_ring_detect_init(GstRingDetect *self) {
  self->calibration_file = NULL;
  self->ring_diameter = DEFAULT_RING_DIAMETER;
  self->band_width = DEFAULT_BAND_WIDTH;
  self->hue_min = DEFAULT_HUE_MIN;
  self->hue_max = DEFAULT_HUE_MAX;
  self->sat_min = DEFAULT_SAT_MIN;
  self->val_min = DEFAULT_VAL_MIN;
  self->dark_margin = DEFAULT_DARK_MARGIN;
  self->edge_luma_weight = DEFAULT_EDGE_LUMA_WEIGHT;
  self->min_size = DEFAULT_MIN_SIZE;
  self->max_size = DEFAULT_MAX_SIZE;
  self->ransac_iterations = DEFAULT_RANSAC_ITERATIONS;
  self->sample_fraction = DEFAULT_SAMPLE_FRACTION;
  self->max_residual = DEFAULT_MAX_RESIDUAL;
  self->expected_rings = DEFAULT_EXPECTED_RINGS;
  self->track_edges = DEFAULT_TRACK_EDGES;
  self->chroma_from_luma = DEFAULT_CHROMA_FROM_LUMA;
  self->outline_weight = DEFAULT_OUTLINE_WEIGHT;
  self->chroma_h_cosited = TRUE;
  self->chroma_v_cosited = FALSE;
  self->min_edges = DEFAULT_MIN_EDGES;
  self->base_side = (gint)DEFAULT_BASE_SIDE;
  self->debug_mask_location = NULL;
  self->impl = NULL;
  gst_video_info_init(&self->info);
  gst_base_transform_set_in_place(GST_BASE_TRANSFORM(self), TRUE);
  gst_base_transform_set_passthrough(GST_BASE_TRANSFORM(self), FALSE);
}
