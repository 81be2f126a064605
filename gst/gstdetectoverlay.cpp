/* gst-stiffflop
 *
 * SECTION:element-detectoverlay
 * @title: detectoverlay
 *
 * Draws the stiffflop detection metadata onto the video, in place and anti-aliased: the arm
 * region outline (patch grid of svmdetect), its centre line (red) with diameters perpendicular to
 * it (violet) and the distance label, the ring markers' edge ellipses with centres and indices,
 * their pose axes, the backbone through the rings, the registration (tracker) status and, when
 * a control-model source is set (#GstDetectOverlay:control, the same properties and evaluation
 * as deviationsink), the warning level bar with the deviation status.
 * Each layer is switched by the #GstDetectOverlay:layers flags.
 *
 * Works on RGB, BGR, RGBx, BGRx, RGBA and BGRA. For YUV streams (UYVY from a DeckLink card,
 * I420 from a decoder), convert around it: `videoconvert ! detectoverlay ! videoconvert`.
 *
 * ## Example launch line
 * |[
 * gst-launch-1.0 armsynthsrc ! ringdetect ! videoconvert ! detectoverlay ! videoconvert !
 * autovideosink
 * ]|
 */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <gst/video/gstvideofilter.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>

#include "common/sf-deviation-props.h"
#include "common/sf-element-util.h"
#include "overlay/overlay_drawer.h"

GST_DEBUG_CATEGORY_STATIC(gst_detect_overlay_debug);
#define GST_CAT_DEFAULT gst_detect_overlay_debug

#define GST_TYPE_DETECT_OVERLAY (gst_detect_overlay_get_type())
G_DECLARE_FINAL_TYPE(GstDetectOverlay, gst_detect_overlay, GST, DETECT_OVERLAY, GstVideoFilter)

#define GST_TYPE_DETECT_OVERLAY_LAYERS (gst_detect_overlay_layers_get_type())

static GType gst_detect_overlay_layers_get_type(void) {
  static GType type = 0;
  static const GFlagsValue values[] = {
      {sf::overlay::ARM_OUTLINE, "Outline of the arm region (patch grid)", "arm"},
      {sf::overlay::CENTERLINE, "Centre line of the arm (red)", "centerline"},
      {sf::overlay::DIAMETERS, "Diameters perpendicular to the centre line (violet)", "diameters"},
      {sf::overlay::DISTANCE, "Distance of the arm from the camera", "distance"},
      {sf::overlay::RINGS, "Ring edge ellipses, centres and indices", "rings"},
      {sf::overlay::RING_AXES, "Pose axes of the rings (needs a calibration)", "axes"},
      {sf::overlay::BACKBONE, "Backbone curve through the rings", "backbone"},
      {sf::overlay::WARNING, "Warning level bar and deviation status", "warning"},
      {sf::overlay::STATUS, "Tracker / registration status", "status"},
      {0, NULL, NULL},
  };
  if (g_once_init_enter(&type)) {
    GType t = g_flags_register_static("GstDetectOverlayLayers", values);
    g_once_init_leave(&type, t);
  }
  return type;
}

struct _GstDetectOverlay {
  GstVideoFilter parent;
  /* properties (object lock) */
  guint layers;
  gint line_width;
  gdouble font_scale;
  sf::DeviationProps *deviation; /* C++ object: allocated in _init */
  /* streaming: reused per frame */
  sf::OverlayFrame *scratch;
  sf::DeviationMonitor *monitor;
  sf::DeviationOutcome *outcome;
};

enum { PROP_0, PROP_LAYERS, PROP_LINE_WIDTH, PROP_FONT_SCALE, PROP_DEVIATION_FIRST };

#define DEFAULT_LAYERS sf::overlay::ALL
#define DEFAULT_LINE_WIDTH 0
#define DEFAULT_FONT_SCALE 0.0

G_DEFINE_TYPE_WITH_CODE(GstDetectOverlay, gst_detect_overlay, GST_TYPE_VIDEO_FILTER,
                        GST_DEBUG_CATEGORY_INIT(gst_detect_overlay_debug, "detectoverlay", 0,
                                                "stiffflop detection overlay"));
GST_ELEMENT_REGISTER_DEFINE(detectoverlay, "detectoverlay", GST_RANK_NONE, GST_TYPE_DETECT_OVERLAY);

#define OVERLAY_FORMATS "{ RGB, BGR, RGBx, BGRx, RGBA, BGRA }"

static GstStaticPadTemplate sink_template = GST_STATIC_PAD_TEMPLATE(
    "sink", GST_PAD_SINK, GST_PAD_ALWAYS, GST_STATIC_CAPS(GST_VIDEO_CAPS_MAKE(OVERLAY_FORMATS)));
static GstStaticPadTemplate src_template = GST_STATIC_PAD_TEMPLATE(
    "src", GST_PAD_SRC, GST_PAD_ALWAYS, GST_STATIC_CAPS(GST_VIDEO_CAPS_MAKE(OVERLAY_FORMATS)));

static void gst_detect_overlay_set_property(GObject *object, guint prop_id, const GValue *value,
                                            GParamSpec *pspec) {
  GstDetectOverlay *self = GST_DETECT_OVERLAY(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_LAYERS:
    self->layers = g_value_get_flags(value);
    break;
  case PROP_LINE_WIDTH:
    self->line_width = g_value_get_int(value);
    break;
  case PROP_FONT_SCALE:
    self->font_scale = g_value_get_double(value);
    break;
  default:
    if (prop_id < PROP_DEVIATION_FIRST ||
        !sf::setDeviationProperty(*self->deviation, prop_id - PROP_DEVIATION_FIRST, value))
      G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void gst_detect_overlay_get_property(GObject *object, guint prop_id, GValue *value,
                                            GParamSpec *pspec) {
  GstDetectOverlay *self = GST_DETECT_OVERLAY(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_LAYERS:
    g_value_set_flags(value, self->layers);
    break;
  case PROP_LINE_WIDTH:
    g_value_set_int(value, self->line_width);
    break;
  case PROP_FONT_SCALE:
    g_value_set_double(value, self->font_scale);
    break;
  default:
    if (prop_id < PROP_DEVIATION_FIRST ||
        !sf::getDeviationProperty(*self->deviation, prop_id - PROP_DEVIATION_FIRST, value))
      G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

/* Copies the meta into the drawer's plain structs, reusing their storage frame to frame. */
static void fill_frame(sf::OverlayFrame &f, const GstSfDetectionMeta *m) {
  f.rings.resize(m->rings->len);
  for (guint i = 0; i < m->rings->len; ++i) {
    const GstSfRing *r = &g_array_index(m->rings, GstSfRing, i);
    sf::OverlayRing &o = f.rings[i];
    o.index = r->index;
    o.edges.resize(MIN(r->n_edges, (guint)GST_SF_MAX_EDGES));
    for (size_t k = 0; k < o.edges.size(); ++k)
      o.edges[k] = {r->edges[k].cx, r->edges[k].cy, r->edges[k].a, r->edges[k].b,
                    r->edges[k].angle};
    o.has_pose = r->has_pose;
    o.center = cv::Vec3d(r->center[0], r->center[1], r->center[2]);
    o.normal = cv::Vec3d(r->normal[0], r->normal[1], r->normal[2]);
    o.confidence = r->confidence;
  }
  f.arms.resize(m->arms->len);
  for (guint i = 0; i < m->arms->len; ++i) {
    const GstSfArm *a = &g_array_index(m->arms, GstSfArm, i);
    sf::OverlayArm &o = f.arms[i];
    o.origin_x = a->origin_x;
    o.origin_y = a->origin_y;
    o.stride_x = a->stride_x;
    o.stride_y = a->stride_y;
    o.patch_w = a->patch_width;
    o.patch_h = a->patch_height;
    o.cols = (int)a->grid_cols;
    o.rows = (int)a->grid_rows;
    if (a->scores)
      o.scores.assign(a->scores, a->scores + (size_t)a->grid_cols * a->grid_rows);
    else
      o.scores.clear();
    o.centerline.resize(a->centerline ? a->n_points : 0);
    for (size_t k = 0; k < o.centerline.size(); ++k)
      o.centerline[k] = cv::Point2d(a->centerline[2 * k], a->centerline[2 * k + 1]);
    if (a->diameter_px)
      o.diameter_px.assign(a->diameter_px, a->diameter_px + a->n_points);
    else
      o.diameter_px.clear();
    o.has_distance = a->has_3d && std::isfinite(a->distance_mm);
    o.distance_mm = a->distance_mm;
  }
  f.camera = sf::fromMeta(m->camera);
  f.status.registration = gst_sf_registration_status_to_string(m->registration.status);
  f.status.reason = m->registration.reason ? m->registration.reason : "";
  f.status.deviation = sf::DeviationState::None;
}

static gboolean gst_detect_overlay_start(GstBaseTransform *trans) {
  GstDetectOverlay *self = GST_DETECT_OVERLAY(trans);
  return sf::startDeviationMonitor(GST_ELEMENT(self), *self->deviation, *self->monitor);
}

static gboolean gst_detect_overlay_stop(GstBaseTransform *trans) {
  GST_DETECT_OVERLAY(trans)->monitor->stop();
  return TRUE;
}

static GstFlowReturn gst_detect_overlay_transform_frame_ip(GstVideoFilter *filter,
                                                           GstVideoFrame *frame) {
  GstDetectOverlay *self = GST_DETECT_OVERLAY(filter);
  GST_OBJECT_LOCK(self);
  const guint layers = self->layers;
  sf::OverlayStyle style;
  style.line_width = self->line_width;
  style.font_scale = self->font_scale;
  const sf::DeviationParams dparams = self->deviation->params();
  GST_OBJECT_UNLOCK(self);

  const GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(frame->buffer);
  const bool with_deviation = self->monitor->hasSource();
  if ((!m && !with_deviation) || layers == 0)
    return GST_FLOW_OK;
  const GstVideoFormat fmt = GST_VIDEO_FRAME_FORMAT(frame);
  style.rgb_order =
      fmt == GST_VIDEO_FORMAT_RGB || fmt == GST_VIDEO_FORMAT_RGBx || fmt == GST_VIDEO_FORMAT_RGBA;
  try {
    sf::OverlayFrame &f = *self->scratch;
    if (m) {
      fill_frame(f, m);
    } else {
      f.rings.clear();
      f.arms.clear();
      f.camera = sf::CameraModel();
      f.status = sf::OverlayStatus();
    }
    if (with_deviation) {
      /* The same evaluation as deviationsink, so the bar shows what the sink reports. */
      self->monitor->evaluate(m, dparams, self->outcome);
      f.status.deviation = sf::toDeviationState(self->outcome->decision.status);
      f.status.level = self->outcome->decision.level;
      f.status.deviation_reason = self->outcome->reason;
    }
    cv::Mat img = sf::frameMat(frame);
    sf::drawOverlay(img, f, layers, style);
  } catch (const std::exception &e) {
    GST_ELEMENT_ERROR(self, LIBRARY, FAILED, ("Drawing the overlay failed."), ("%s", e.what()));
    return GST_FLOW_ERROR;
  }
  return GST_FLOW_OK;
}

static void gst_detect_overlay_finalize(GObject *object) {
  GstDetectOverlay *self = GST_DETECT_OVERLAY(object);
  delete self->scratch;
  delete self->monitor;
  delete self->deviation;
  delete self->outcome;
  G_OBJECT_CLASS(gst_detect_overlay_parent_class)->finalize(object);
}

static void gst_detect_overlay_class_init(GstDetectOverlayClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstVideoFilterClass *filter_class = GST_VIDEO_FILTER_CLASS(klass);

  gobject_class->set_property = gst_detect_overlay_set_property;
  gobject_class->get_property = gst_detect_overlay_get_property;
  gobject_class->finalize = gst_detect_overlay_finalize;

  g_object_class_install_property(
      gobject_class, PROP_LAYERS,
      g_param_spec_flags(
          "layers", "Layers", "Which parts of the metadata to draw", GST_TYPE_DETECT_OVERLAY_LAYERS,
          DEFAULT_LAYERS,
          (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING)));
  g_object_class_install_property(
      gobject_class, PROP_LINE_WIDTH,
      g_param_spec_int(
          "line-width", "Line width",
          "Line width in pixels (0 = from the frame height: 1 px per 540 lines)", 0, 32,
          DEFAULT_LINE_WIDTH,
          (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING)));
  g_object_class_install_property(
      gobject_class, PROP_FONT_SCALE,
      g_param_spec_double(
          "font-scale", "Font scale", "Scale of the label font (0 = from the frame height)", 0.0,
          10.0, DEFAULT_FONT_SCALE,
          (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING)));

  gst_element_class_set_static_metadata(
      element_class, "Detection overlay", "Filter/Effect/Video",
      "Draws the stiffflop detections (arm outline, centre line, diameters, distance, ring "
      "ellipses and axes, backbone, warning level, tracker status) onto the video",
      "gst-stiffflop developers");
  gst_element_class_add_static_pad_template(element_class, &sink_template);
  gst_element_class_add_static_pad_template(element_class, &src_template);
  sf::installDeviationProperties(gobject_class, PROP_DEVIATION_FIRST);

  filter_class->transform_frame_ip = GST_DEBUG_FUNCPTR(gst_detect_overlay_transform_frame_ip);
  GST_BASE_TRANSFORM_CLASS(klass)->start = GST_DEBUG_FUNCPTR(gst_detect_overlay_start);
  GST_BASE_TRANSFORM_CLASS(klass)->stop = GST_DEBUG_FUNCPTR(gst_detect_overlay_stop);
  gst_type_mark_as_plugin_api(GST_TYPE_DETECT_OVERLAY_LAYERS, (GstPluginAPIFlags)0);
}

static void gst_detect_overlay_init(GstDetectOverlay *self) {
  self->layers = DEFAULT_LAYERS;
  self->line_width = DEFAULT_LINE_WIDTH;
  self->font_scale = DEFAULT_FONT_SCALE;
  self->scratch = new sf::OverlayFrame();
  self->deviation = new sf::DeviationProps();
  self->monitor = new sf::DeviationMonitor();
  self->outcome = new sf::DeviationOutcome();
}
