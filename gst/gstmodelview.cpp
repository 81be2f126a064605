/* gst-stiffflop
 *
 * SECTION:element-modelview
 * @title: modelview
 *
 * Renders an rviz-like 3-D view of the arm base frame (`sf_base`) as its own video stream, one
 * output frame per input frame: the base axes on a floor grid, the registered ring positions
 * (circles of the arm's diameter) and the backbone through them, the arm's registered centre
 * line, the endoscope camera frustum (from the registration transform) and, when a control
 * model source is configured, the commanded arm as a tube through the connector positions,
 * coloured by the deviation state (red in alarm).
 *
 * The input is the analysed video (its pixels are not used, only its metadata), usually a
 * branch of a `tee` after `framexform`. The output size and format come from the downstream
 * caps (by default the input size); the frame rate is the input's.
 *
 * ## Example launch line
 * |[
 * gst-launch-1.0 armsynthsrc ! ringdetect calibration=cam.yaml ! framexform config=tree.json ! \
 *     modelview azimuth=60 ! video/x-raw,width=640,height=480 ! videoconvert ! autovideosink
 * ]|
 */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <gst/base/gstbasetransform.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>

#include "common/sf-deviation-props.h"
#include "common/sf-element-util.h"
#include "overlay/scene_view.h"

GST_DEBUG_CATEGORY_STATIC(gst_model_view_debug);
#define GST_CAT_DEFAULT gst_model_view_debug

#define GST_TYPE_MODEL_VIEW (gst_model_view_get_type())
G_DECLARE_FINAL_TYPE(GstModelView, gst_model_view, GST, MODEL_VIEW, GstBaseTransform)

struct _GstModelView {
  GstBaseTransform parent;
  /* properties (object lock) */
  sf::SceneViewpoint viewpoint;
  gdouble arm_diameter_mm;
  sf::DeviationProps *deviation; /* C++ object: allocated in _init */
  /* streaming */
  GstVideoInfo out_info;
  sf::SceneContent *scene;
  sf::DeviationMonitor *monitor;
  sf::DeviationOutcome *outcome;
};

enum {
  PROP_0,
  PROP_AZIMUTH,
  PROP_ELEVATION,
  PROP_DISTANCE,
  PROP_TARGET_X,
  PROP_TARGET_Y,
  PROP_TARGET_Z,
  PROP_FOV,
  PROP_ARM_DIAMETER,
  PROP_DEVIATION_FIRST,
};

#define DEFAULT_AZIMUTH 45.0
#define DEFAULT_ELEVATION 25.0
#define DEFAULT_DISTANCE 300.0
#define DEFAULT_TARGET_X 0.0
#define DEFAULT_TARGET_Y 0.0
#define DEFAULT_TARGET_Z 60.0
#define DEFAULT_FOV 45.0
#define DEFAULT_ARM_DIAMETER 14.0

G_DEFINE_TYPE_WITH_CODE(GstModelView, gst_model_view, GST_TYPE_BASE_TRANSFORM,
                        GST_DEBUG_CATEGORY_INIT(gst_model_view_debug, "modelview", 0,
                                                "stiffflop 3-D model view"));
GST_ELEMENT_REGISTER_DEFINE(modelview, "modelview", GST_RANK_NONE, GST_TYPE_MODEL_VIEW);

#define VIEW_FORMATS "{ BGRx, RGBx, BGR, RGB, BGRA, RGBA }"

static GstStaticPadTemplate sink_template =
    GST_STATIC_PAD_TEMPLATE("sink", GST_PAD_SINK, GST_PAD_ALWAYS, GST_STATIC_CAPS("video/x-raw"));
static GstStaticPadTemplate src_template = GST_STATIC_PAD_TEMPLATE(
    "src", GST_PAD_SRC, GST_PAD_ALWAYS, GST_STATIC_CAPS(GST_VIDEO_CAPS_MAKE(VIEW_FORMATS)));

static void gst_model_view_set_property(GObject *object, guint prop_id, const GValue *value,
                                        GParamSpec *pspec) {
  GstModelView *self = GST_MODEL_VIEW(object);
  GST_OBJECT_LOCK(self);
  sf::SceneViewpoint &vp = self->viewpoint;
  switch (prop_id) {
  case PROP_AZIMUTH:
    vp.azimuth_deg = g_value_get_double(value);
    break;
  case PROP_ELEVATION:
    vp.elevation_deg = g_value_get_double(value);
    break;
  case PROP_DISTANCE:
    vp.distance_mm = g_value_get_double(value);
    break;
  case PROP_TARGET_X:
    vp.target[0] = g_value_get_double(value);
    break;
  case PROP_TARGET_Y:
    vp.target[1] = g_value_get_double(value);
    break;
  case PROP_TARGET_Z:
    vp.target[2] = g_value_get_double(value);
    break;
  case PROP_FOV:
    vp.fov_deg = g_value_get_double(value);
    break;
  case PROP_ARM_DIAMETER:
    self->arm_diameter_mm = g_value_get_double(value);
    break;
  default:
    if (prop_id < PROP_DEVIATION_FIRST ||
        !sf::setDeviationProperty(*self->deviation, prop_id - PROP_DEVIATION_FIRST, value))
      G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void gst_model_view_get_property(GObject *object, guint prop_id, GValue *value,
                                        GParamSpec *pspec) {
  GstModelView *self = GST_MODEL_VIEW(object);
  GST_OBJECT_LOCK(self);
  const sf::SceneViewpoint &vp = self->viewpoint;
  switch (prop_id) {
  case PROP_AZIMUTH:
    g_value_set_double(value, vp.azimuth_deg);
    break;
  case PROP_ELEVATION:
    g_value_set_double(value, vp.elevation_deg);
    break;
  case PROP_DISTANCE:
    g_value_set_double(value, vp.distance_mm);
    break;
  case PROP_TARGET_X:
    g_value_set_double(value, vp.target[0]);
    break;
  case PROP_TARGET_Y:
    g_value_set_double(value, vp.target[1]);
    break;
  case PROP_TARGET_Z:
    g_value_set_double(value, vp.target[2]);
    break;
  case PROP_FOV:
    g_value_set_double(value, vp.fov_deg);
    break;
  case PROP_ARM_DIAMETER:
    g_value_set_double(value, self->arm_diameter_mm);
    break;
  default:
    if (prop_id < PROP_DEVIATION_FIRST ||
        !sf::getDeviationProperty(*self->deviation, prop_id - PROP_DEVIATION_FIRST, value))
      G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

/* The output is a different picture: any size and view format, the input's frame rate. */
static GstCaps *gst_model_view_transform_caps(GstBaseTransform *trans, GstPadDirection direction,
                                              GstCaps *caps, GstCaps *filter) {
  GstCaps *res = gst_caps_new_empty();
  for (guint i = 0; i < gst_caps_get_size(caps); ++i) {
    const GstStructure *in = gst_caps_get_structure(caps, i);
    GstStructure *s;
    if (direction == GST_PAD_SINK) {
      GstCaps *tmpl = gst_pad_get_pad_template_caps(GST_BASE_TRANSFORM_SRC_PAD(trans));
      s = gst_structure_copy(gst_caps_get_structure(tmpl, 0));
      gst_caps_unref(tmpl);
    } else {
      s = gst_structure_new_empty("video/x-raw");
    }
    const GValue *fr = gst_structure_get_value(in, "framerate");
    if (fr)
      gst_structure_set_value(s, "framerate", fr);
    res = gst_caps_merge_structure(res, s);
  }
  if (filter) {
    GstCaps *tmp = gst_caps_intersect_full(filter, res, GST_CAPS_INTERSECT_FIRST);
    gst_caps_unref(res);
    res = tmp;
  }
  GST_DEBUG_OBJECT(trans, "%s %" GST_PTR_FORMAT " -> %" GST_PTR_FORMAT,
                   direction == GST_PAD_SINK ? "sink" : "src", caps, res);
  return res;
}

static GstCaps *gst_model_view_fixate_caps(GstBaseTransform *, GstPadDirection direction,
                                           GstCaps *caps, GstCaps *othercaps) {
  othercaps = gst_caps_truncate(gst_caps_make_writable(othercaps));
  if (direction == GST_PAD_SINK) {
    /* Default to the input's size, so the view composes side by side with the video. */
    GstStructure *out = gst_caps_get_structure(othercaps, 0);
    const GstStructure *in = gst_caps_get_structure(caps, 0);
    gint w = 640, h = 480;
    gst_structure_get_int(in, "width", &w);
    gst_structure_get_int(in, "height", &h);
    gst_structure_fixate_field_nearest_int(out, "width", w);
    gst_structure_fixate_field_nearest_int(out, "height", h);
  }
  return gst_caps_fixate(othercaps);
}

static gboolean gst_model_view_set_caps(GstBaseTransform *trans, GstCaps *, GstCaps *outcaps) {
  GstModelView *self = GST_MODEL_VIEW(trans);
  return gst_video_info_from_caps(&self->out_info, outcaps);
}

static gboolean gst_model_view_get_unit_size(GstBaseTransform *, GstCaps *caps, gsize *size) {
  GstVideoInfo info;
  if (!gst_video_info_from_caps(&info, caps))
    return FALSE;
  *size = GST_VIDEO_INFO_SIZE(&info);
  return TRUE;
}

static void fill_scene(sf::SceneContent &s, const GstSfDetectionMeta *m) {
  s.rings.clear();
  s.arm_centerline.clear();
  s.has_camera = FALSE;
  s.state = sf::DeviationState::None;
  if (!m)
    return;
  for (guint i = 0; i < m->rings->len; ++i) {
    const GstSfRing *r = &g_array_index(m->rings, GstSfRing, i);
    if (!r->registered)
      continue;
    sf::SceneRing q;
    q.index = r->index;
    q.center = cv::Vec3d(r->center_target[0], r->center_target[1], r->center_target[2]);
    q.normal = cv::Vec3d(r->normal_target[0], r->normal_target[1], r->normal_target[2]);
    s.rings.push_back(q);
  }
  for (guint i = 0; i < m->arms->len && s.arm_centerline.empty(); ++i) {
    const GstSfArm *a = &g_array_index(m->arms, GstSfArm, i);
    if (!a->registered || !a->centerline_target)
      continue;
    for (guint k = 0; k < a->n_points; ++k)
      s.arm_centerline.emplace_back(a->centerline_target[3 * k], a->centerline_target[3 * k + 1],
                                    a->centerline_target[3 * k + 2]);
  }
  if (m->registration.status == GST_SF_REGISTRATION_OK) {
    s.has_camera = TRUE;
    for (int k = 0; k < 16; ++k)
      s.camera_to_base.val[k] = m->registration.transform[k];
    s.camera = sf::fromMeta(m->camera);
  }
}

static GstFlowReturn gst_model_view_transform(GstBaseTransform *trans, GstBuffer *inbuf,
                                              GstBuffer *outbuf) {
  GstModelView *self = GST_MODEL_VIEW(trans);
  GST_OBJECT_LOCK(self);
  const sf::SceneViewpoint vp = self->viewpoint;
  const double diameter = self->arm_diameter_mm;
  const sf::DeviationParams dparams = self->deviation->params();
  GST_OBJECT_UNLOCK(self);

  GstVideoFrame out;
  if (!gst_video_frame_map(&out, &self->out_info, outbuf, GST_MAP_WRITE)) {
    GST_ELEMENT_ERROR(self, STREAM, FAILED, ("Could not map the output frame."), (NULL));
    return GST_FLOW_ERROR;
  }
  const GstVideoFormat fmt = GST_VIDEO_FRAME_FORMAT(&out);
  const bool rgb =
      fmt == GST_VIDEO_FORMAT_RGB || fmt == GST_VIDEO_FORMAT_RGBx || fmt == GST_VIDEO_FORMAT_RGBA;
  GstFlowReturn ret = GST_FLOW_OK;
  try {
    sf::SceneContent &s = *self->scene;
    s.arm_diameter_mm = diameter;
    const GstSfDetectionMeta *meta = gst_buffer_get_sf_detection_meta(inbuf);
    fill_scene(s, meta);
    s.commanded.clear();
    if (self->monitor->hasSource()) {
      /* The same evaluation as deviationsink: the model turns red when the sink alarms. */
      self->monitor->evaluate(meta, dparams, self->outcome);
      s.state = sf::toDeviationState(self->outcome->decision.status);
      s.level = self->outcome->decision.level;
      for (const auto &c : self->outcome->commanded)
        s.commanded.emplace_back(c.second.x(), c.second.y(), c.second.z());
    }
    cv::Mat img = sf::frameMat(&out);
    sf::SceneView::render(img, rgb, vp, s);
  } catch (const std::exception &e) {
    GST_ELEMENT_ERROR(self, LIBRARY, FAILED, ("Rendering the model view failed."),
                      ("%s", e.what()));
    ret = GST_FLOW_ERROR;
  }
  gst_video_frame_unmap(&out);
  return ret;
}

/* Lets a GstController animate the viewpoint (e.g. a turning view) frame by frame. */
static void gst_model_view_before_transform(GstBaseTransform *trans, GstBuffer *buf) {
  const GstClockTime st =
      gst_segment_to_stream_time(&trans->segment, GST_FORMAT_TIME, GST_BUFFER_PTS(buf));
  if (GST_CLOCK_TIME_IS_VALID(st))
    gst_object_sync_values(GST_OBJECT(trans), st);
}

static gboolean gst_model_view_start(GstBaseTransform *trans) {
  GstModelView *self = GST_MODEL_VIEW(trans);
  return sf::startDeviationMonitor(GST_ELEMENT(self), *self->deviation, *self->monitor);
}

static gboolean gst_model_view_stop(GstBaseTransform *trans) {
  GST_MODEL_VIEW(trans)->monitor->stop();
  return TRUE;
}

static void gst_model_view_finalize(GObject *object) {
  GstModelView *self = GST_MODEL_VIEW(object);
  delete self->scene;
  delete self->monitor;
  delete self->deviation;
  delete self->outcome;
  G_OBJECT_CLASS(gst_model_view_parent_class)->finalize(object);
}

static void install_double(GObjectClass *klass, guint id, const char *name, const char *nick,
                           const char *blurb, double min, double max, double def) {
  g_object_class_install_property(
      klass, id,
      g_param_spec_double(name, nick, blurb, min, max, def,
                          (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS |
                                        GST_PARAM_CONTROLLABLE | GST_PARAM_MUTABLE_PLAYING)));
}

static void gst_model_view_class_init(GstModelViewClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);

  gobject_class->set_property = gst_model_view_set_property;
  gobject_class->get_property = gst_model_view_get_property;
  gobject_class->finalize = gst_model_view_finalize;

  install_double(gobject_class, PROP_AZIMUTH, "azimuth", "Azimuth",
                 "Viewing direction around the arm base's z axis, from +x towards +y (degrees)",
                 -360.0, 360.0, DEFAULT_AZIMUTH);
  install_double(gobject_class, PROP_ELEVATION, "elevation", "Elevation",
                 "Viewing elevation above the arm base's xy plane (degrees)", -89.0, 89.0,
                 DEFAULT_ELEVATION);
  install_double(gobject_class, PROP_DISTANCE, "distance", "Distance",
                 "Distance of the viewer from the look-at point (mm)", 10.0, 10000.0,
                 DEFAULT_DISTANCE);
  install_double(gobject_class, PROP_TARGET_X, "target-x", "Target x",
                 "Look-at point, x in the arm base frame (mm)", -10000.0, 10000.0,
                 DEFAULT_TARGET_X);
  install_double(gobject_class, PROP_TARGET_Y, "target-y", "Target y",
                 "Look-at point, y in the arm base frame (mm)", -10000.0, 10000.0,
                 DEFAULT_TARGET_Y);
  install_double(gobject_class, PROP_TARGET_Z, "target-z", "Target z",
                 "Look-at point, z in the arm base frame (mm)", -10000.0, 10000.0,
                 DEFAULT_TARGET_Z);
  install_double(gobject_class, PROP_FOV, "fov", "Field of view",
                 "Horizontal field of view of the virtual camera (degrees)", 5.0, 150.0,
                 DEFAULT_FOV);
  install_double(gobject_class, PROP_ARM_DIAMETER, "arm-diameter", "Arm diameter",
                 "Diameter of the arm and its rings as drawn (mm)", 1.0, 100.0,
                 DEFAULT_ARM_DIAMETER);

  gst_element_class_set_static_metadata(
      element_class, "Arm model 3-D view", "Filter/Converter/Video",
      "Renders a 3-D view of the arm base frame with the detected rings and backbone, the "
      "registered camera and the commanded arm, coloured by the deviation state",
      "gst-stiffflop developers");
  gst_element_class_add_static_pad_template(element_class, &sink_template);
  gst_element_class_add_static_pad_template(element_class, &src_template);

  trans_class->transform_caps = GST_DEBUG_FUNCPTR(gst_model_view_transform_caps);
  trans_class->fixate_caps = GST_DEBUG_FUNCPTR(gst_model_view_fixate_caps);
  trans_class->set_caps = GST_DEBUG_FUNCPTR(gst_model_view_set_caps);
  trans_class->get_unit_size = GST_DEBUG_FUNCPTR(gst_model_view_get_unit_size);
  trans_class->transform = GST_DEBUG_FUNCPTR(gst_model_view_transform);
  sf::installDeviationProperties(gobject_class, PROP_DEVIATION_FIRST);

  trans_class->before_transform = GST_DEBUG_FUNCPTR(gst_model_view_before_transform);
  trans_class->start = GST_DEBUG_FUNCPTR(gst_model_view_start);
  trans_class->stop = GST_DEBUG_FUNCPTR(gst_model_view_stop);
  trans_class->passthrough_on_same_caps = FALSE;
}

static void gst_model_view_init(GstModelView *self) {
  self->viewpoint.azimuth_deg = DEFAULT_AZIMUTH;
  self->viewpoint.elevation_deg = DEFAULT_ELEVATION;
  self->viewpoint.distance_mm = DEFAULT_DISTANCE;
  self->viewpoint.target = cv::Vec3d(DEFAULT_TARGET_X, DEFAULT_TARGET_Y, DEFAULT_TARGET_Z);
  self->viewpoint.fov_deg = DEFAULT_FOV;
  self->arm_diameter_mm = DEFAULT_ARM_DIAMETER;
  self->scene = new sf::SceneContent();
  self->deviation = new sf::DeviationProps();
  self->monitor = new sf::DeviationMonitor();
  self->outcome = new sf::DeviationOutcome();
}
