/* gst-stiffflop
 *
 * SECTION:element-despecular
 * @title: despecular
 *
 * Removes specular highlights (the white reflections of the endoscope light on wet tissue and
 * on the arm) from video, in place, so that colour masks and classifiers downstream see the
 * diffuse colour. Three methods (the method property, changeable while playing; the change
 * takes effect on the next frame):
 *
 * - `intensity-ratio` (default): the intensity-ratio model of Shen & Zheng 2013 with the
 *   project's clustering (k-means over a histogram of pseudo-chromaticities) and a smoothed
 *   specular layer; the most accurate of the three.
 * - `shen-cai`: the modified specular-free image of Shen & Cai 2009 with the published offset
 *   rule and correction factor k (clamped to [0.5, 1.2] for video).
 * - `miyazaki`: Miyazaki's colour space (one axis along the white illuminant): the intensity
 *   axis is filtered there, hue and saturation are kept.
 *
 * All three assume a white (white-balanced) illuminant. Image-wide statistics come from the
 * previous frame, so each frame is one pass over the pixels; the first frame after start, a
 * caps change or a method change gets exact statistics from itself.
 *
 * Large bright achromatic regions (white instruments, a light arm sleeve) look like highlights
 * to every method; with protect-white (default) they are left untouched.
 *
 * Highlight cores clipped at the sensor's white level carry no colour and come out grey; with
 * inpaint=true they are filled with the diffuse colour around them.
 *
 * With RGBA or BGRA the alpha channel carries the highlight mask (255 where at least
 * mask-threshold levels were removed or a core was filled, 0 elsewhere) unless alpha-mask is
 * false. The highlight-fraction property gives the masked fraction of the last frame.
 *
 * Interlaced video is processed frame by frame like progressive video (the 1-3 pixel
 * neighbourhoods of the filters then mix the two fields); deinterlace first for best results.
 *
 * ## Example launch lines
 * |[
 * gst-launch-1.0 filesrc location=endo.mp4 ! decodebin ! videoconvert ! despecular ! videoconvert !
 * autovideosink gst-launch-1.0 armsynthsrc ! videoconvert ! video/x-raw,format=BGRA ! despecular
 * inpaint=true ! videoconvert ! autovideosink
 * ]|
 */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <gst/gst.h>
#include <gst/video/gstvideofilter.h>
#include <gst/video/video.h>

#include <exception>
#include <string>

#include "common/sf-element-util.h"
#include "specular/despecular.h"

GST_DEBUG_CATEGORY_STATIC(gst_despecular_debug);
#define GST_CAT_DEFAULT gst_despecular_debug

#define GST_TYPE_DESPECULAR (gst_despecular_get_type())
G_DECLARE_FINAL_TYPE(GstDespecular, gst_despecular, GST, DESPECULAR, GstVideoFilter)

typedef enum {
  GST_DESPECULAR_METHOD_SHEN_CAI,
  GST_DESPECULAR_METHOD_MIYAZAKI,
  GST_DESPECULAR_METHOD_INTENSITY_RATIO,
} GstDespecularMethod;

#define GST_TYPE_DESPECULAR_METHOD (gst_despecular_method_get_type())
static GType gst_despecular_method_get_type(void) {
  static GType type = 0;
  static const GEnumValue values[] = {
      {GST_DESPECULAR_METHOD_SHEN_CAI,
       "Shen & Cai 2009 modified specular-free image (offset rule + correction factor)",
       "shen-cai"},
      {GST_DESPECULAR_METHOD_MIYAZAKI,
       "Miyazaki colour space: filter the illuminant axis, keep hue and saturation", "miyazaki"},
      {GST_DESPECULAR_METHOD_INTENSITY_RATIO,
       "Intensity ratio (Shen & Zheng 2013) with k-means clustering and a smoothed "
       "specular layer: the most accurate",
       "intensity-ratio"},
      {0, NULL, NULL}};
  if (g_once_init_enter(&type)) {
    GType t = g_enum_register_static("GstDespecularMethod", values);
    g_once_init_leave(&type, t);
  }
  return type;
}

#define DEFAULT_METHOD GST_DESPECULAR_METHOD_INTENSITY_RATIO
#define DEFAULT_INPAINT FALSE
#define DEFAULT_CLIP_LEVEL 250
#define DEFAULT_INPAINT_MARGIN 2
#define DEFAULT_MASK_THRESHOLD 8
#define DEFAULT_ALPHA_MASK TRUE
#define DEFAULT_NU 0.5
#define DEFAULT_CLUSTERS 6
#define DEFAULT_SMOOTH 1.2
#define DEFAULT_RADIUS 3
#define DEFAULT_TOLERANCE 0.1
#define DEFAULT_PROTECT_WHITE TRUE

enum {
  PROP_0,
  PROP_METHOD,
  PROP_INPAINT,
  PROP_CLIP_LEVEL,
  PROP_INPAINT_MARGIN,
  PROP_MASK_THRESHOLD,
  PROP_ALPHA_MASK,
  PROP_NU,
  PROP_CLUSTERS,
  PROP_SMOOTH,
  PROP_RADIUS,
  PROP_TOLERANCE,
  PROP_PROTECT_WHITE,
  PROP_HIGHLIGHT_FRACTION,
};

struct Settings {
  GstDespecularMethod method;
  gboolean inpaint;
  gint clip_level;
  gint inpaint_margin;
  gint mask_threshold;
  gboolean alpha_mask;
  gdouble nu;
  gint clusters;
  gdouble smooth;
  gint radius;
  gdouble tolerance;
  gboolean protect_white;
};

struct _GstDespecular {
  GstVideoFilter parent;

  Settings settings;          /* object lock */
  gdouble highlight_fraction; /* object lock */

  sf::specular::Despecular *impl; /* streaming thread only */
};

G_DEFINE_TYPE_WITH_CODE(GstDespecular, gst_despecular, GST_TYPE_VIDEO_FILTER,
                        GST_DEBUG_CATEGORY_INIT(gst_despecular_debug, "despecular", 0,
                                                "stiffflop specular highlight removal"));
GST_ELEMENT_REGISTER_DEFINE(despecular, "despecular", GST_RANK_NONE, GST_TYPE_DESPECULAR);

/* Colour in the first three bytes of each pixel: the kernels' layout. */
#define DESPECULAR_CAPS GST_VIDEO_CAPS_MAKE("{ RGB, BGR, RGBx, BGRx, RGBA, BGRA }")

static GstStaticPadTemplate sink_template =
    GST_STATIC_PAD_TEMPLATE("sink", GST_PAD_SINK, GST_PAD_ALWAYS, GST_STATIC_CAPS(DESPECULAR_CAPS));
static GstStaticPadTemplate src_template =
    GST_STATIC_PAD_TEMPLATE("src", GST_PAD_SRC, GST_PAD_ALWAYS, GST_STATIC_CAPS(DESPECULAR_CAPS));

static void gst_despecular_set_property(GObject *object, guint prop_id, const GValue *value,
                                        GParamSpec *pspec) {
  GstDespecular *self = GST_DESPECULAR(object);
  GST_OBJECT_LOCK(self);
  Settings &s = self->settings;
  switch (prop_id) {
  case PROP_METHOD:
    s.method = (GstDespecularMethod)g_value_get_enum(value);
    break;
  case PROP_INPAINT:
    s.inpaint = g_value_get_boolean(value);
    break;
  case PROP_CLIP_LEVEL:
    s.clip_level = g_value_get_int(value);
    break;
  case PROP_INPAINT_MARGIN:
    s.inpaint_margin = g_value_get_int(value);
    break;
  case PROP_MASK_THRESHOLD:
    s.mask_threshold = g_value_get_int(value);
    break;
  case PROP_ALPHA_MASK:
    s.alpha_mask = g_value_get_boolean(value);
    break;
  case PROP_NU:
    s.nu = g_value_get_double(value);
    break;
  case PROP_CLUSTERS:
    s.clusters = g_value_get_int(value);
    break;
  case PROP_SMOOTH:
    s.smooth = g_value_get_double(value);
    break;
  case PROP_RADIUS:
    s.radius = g_value_get_int(value);
    break;
  case PROP_TOLERANCE:
    s.tolerance = g_value_get_double(value);
    break;
  case PROP_PROTECT_WHITE:
    s.protect_white = g_value_get_boolean(value);
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void gst_despecular_get_property(GObject *object, guint prop_id, GValue *value,
                                        GParamSpec *pspec) {
  GstDespecular *self = GST_DESPECULAR(object);
  GST_OBJECT_LOCK(self);
  const Settings &s = self->settings;
  switch (prop_id) {
  case PROP_METHOD:
    g_value_set_enum(value, s.method);
    break;
  case PROP_INPAINT:
    g_value_set_boolean(value, s.inpaint);
    break;
  case PROP_CLIP_LEVEL:
    g_value_set_int(value, s.clip_level);
    break;
  case PROP_INPAINT_MARGIN:
    g_value_set_int(value, s.inpaint_margin);
    break;
  case PROP_MASK_THRESHOLD:
    g_value_set_int(value, s.mask_threshold);
    break;
  case PROP_ALPHA_MASK:
    g_value_set_boolean(value, s.alpha_mask);
    break;
  case PROP_NU:
    g_value_set_double(value, s.nu);
    break;
  case PROP_CLUSTERS:
    g_value_set_int(value, s.clusters);
    break;
  case PROP_SMOOTH:
    g_value_set_double(value, s.smooth);
    break;
  case PROP_RADIUS:
    g_value_set_int(value, s.radius);
    break;
  case PROP_TOLERANCE:
    g_value_set_double(value, s.tolerance);
    break;
  case PROP_PROTECT_WHITE:
    g_value_set_boolean(value, s.protect_white);
    break;
  case PROP_HIGHLIGHT_FRACTION:
    g_value_set_double(value, self->highlight_fraction);
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static gboolean gst_despecular_start(GstBaseTransform *trans) {
  GstDespecular *self = GST_DESPECULAR(trans);
  self->impl->reset();
  GST_OBJECT_LOCK(self);
  self->highlight_fraction = 0;
  GST_OBJECT_UNLOCK(self);
  return TRUE;
}

static gboolean gst_despecular_set_info(GstVideoFilter *filter, GstCaps *, GstVideoInfo *in_info,
                                        GstCaps *, GstVideoInfo *) {
  GstDespecular *self = GST_DESPECULAR(filter);
  GST_DEBUG_OBJECT(self, "negotiated %s %dx%d",
                   gst_video_format_to_string(GST_VIDEO_INFO_FORMAT(in_info)),
                   GST_VIDEO_INFO_WIDTH(in_info), GST_VIDEO_INFO_HEIGHT(in_info));
  /* New stream geometry: statistics of the old one do not apply. */
  self->impl->reset();
  return TRUE;
}

static gboolean gst_despecular_sink_event(GstBaseTransform *trans, GstEvent *event) {
  GstDespecular *self = GST_DESPECULAR(trans);
  /* After a flush (seek) the next frame is unrelated to the previous one. */
  if (GST_EVENT_TYPE(event) == GST_EVENT_FLUSH_STOP)
    self->impl->reset();
  return GST_BASE_TRANSFORM_CLASS(gst_despecular_parent_class)->sink_event(trans, event);
}

static GstFlowReturn gst_despecular_transform_frame_ip(GstVideoFilter *filter,
                                                       GstVideoFrame *frame) {
  GstDespecular *self = GST_DESPECULAR(filter);
  GST_OBJECT_LOCK(self);
  const Settings s = self->settings;
  GST_OBJECT_UNLOCK(self);

  sf::specular::Despecular::Params p;
  switch (s.method) {
  case GST_DESPECULAR_METHOD_SHEN_CAI:
    p.method = sf::specular::Method::ShenCai;
    break;
  case GST_DESPECULAR_METHOD_MIYAZAKI:
    p.method = sf::specular::Method::Miyazaki;
    break;
  default:
    p.method = sf::specular::Method::IntensityRatio;
    break;
  }
  p.inpaint = s.inpaint;
  p.mask_threshold = s.mask_threshold;
  p.protect_white = s.protect_white;

  const GstVideoFormat fmt = GST_VIDEO_FRAME_FORMAT(frame);
  const int alpha =
      (s.alpha_mask && (fmt == GST_VIDEO_FORMAT_RGBA || fmt == GST_VIDEO_FORMAT_BGRA)) ? 3 : -1;
  std::string err;
  double fraction = 0;
  try {
    auto &impl = *self->impl;
    impl.setParams(p);
    sf::specular::ShenCai::Params sc = impl.shenCai().params();
    sc.nu = s.nu;
    impl.shenCai().setParams(sc);
    sf::specular::IntensityRatio::Params ir = impl.intensityRatio().params();
    ir.clusters = s.clusters;
    ir.smooth_sigma = s.smooth;
    impl.intensityRatio().setParams(ir);
    sf::specular::Miyazaki::Params mp = impl.miyazaki().params();
    mp.radius = s.radius;
    mp.tolerance = s.tolerance;
    impl.miyazaki().setParams(mp);
    sf::specular::CoreInpaint::Params ip;
    ip.clip_level = s.clip_level;
    ip.margin = s.inpaint_margin;
    impl.inpainter().setParams(ip);

    cv::Mat img = sf::frameMat(frame);
    if (img.empty())
      err = "unsupported video format";
    else
      fraction = impl.process(img, alpha).highlight_fraction;
  } catch (const cv::Exception &e) {
    err = e.what();
  } catch (const std::exception &e) {
    err = e.what();
  }
  if (!err.empty()) {
    GST_ELEMENT_ERROR(self, STREAM, FAILED, ("Specular highlight removal failed."),
                      ("%s", err.c_str()));
    return GST_FLOW_ERROR;
  }
  GST_OBJECT_LOCK(self);
  self->highlight_fraction = fraction;
  GST_OBJECT_UNLOCK(self);
  return GST_FLOW_OK;
}

static void gst_despecular_finalize(GObject *object) {
  GstDespecular *self = GST_DESPECULAR(object);
  delete self->impl;
  self->impl = NULL;
  G_OBJECT_CLASS(gst_despecular_parent_class)->finalize(object);
}

static void gst_despecular_class_init(GstDespecularClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);
  GstVideoFilterClass *filter_class = GST_VIDEO_FILTER_CLASS(klass);

  gobject_class->set_property = gst_despecular_set_property;
  gobject_class->get_property = gst_despecular_get_property;
  gobject_class->finalize = gst_despecular_finalize;

  const GParamFlags live =
      (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING);
  g_object_class_install_property(
      gobject_class, PROP_METHOD,
      g_param_spec_enum(
          "method", "Method",
          "Highlight removal method; a change while playing takes effect on the next frame",
          GST_TYPE_DESPECULAR_METHOD, DEFAULT_METHOD, live));
  g_object_class_install_property(
      gobject_class, PROP_INPAINT,
      g_param_spec_boolean(
          "inpaint", "Inpaint clipped cores",
          "Fill highlight cores clipped at the white level (no colour left) with the diffuse "
          "colour around them instead of leaving them grey",
          DEFAULT_INPAINT, live));
  g_object_class_install_property(
      gobject_class, PROP_CLIP_LEVEL,
      g_param_spec_int(
          "clip-level", "Clip level",
          "A pixel whose smallest colour channel is at or above this 8-bit level is a clipped "
          "core (used with inpaint)",
          1, 255, DEFAULT_CLIP_LEVEL, live));
  g_object_class_install_property(
      gobject_class, PROP_INPAINT_MARGIN,
      g_param_spec_int(
          "inpaint-margin", "Inpaint margin",
          "Clipped cores are grown by this many pixels before they are filled (pixels)", 0, 16,
          DEFAULT_INPAINT_MARGIN, live));
  g_object_class_install_property(
      gobject_class, PROP_MASK_THRESHOLD,
      g_param_spec_int(
          "mask-threshold", "Mask threshold",
          "A pixel counts as highlight (alpha mask, highlight-fraction) when at least this many "
          "8-bit levels were removed from it",
          1, 255, DEFAULT_MASK_THRESHOLD, live));
  g_object_class_install_property(
      gobject_class, PROP_ALPHA_MASK,
      g_param_spec_boolean(
          "alpha-mask", "Alpha mask",
          "With RGBA or BGRA, write the highlight mask into the alpha channel (255 = highlight "
          "removed or core filled, 0 = untouched); false leaves alpha as it came",
          DEFAULT_ALPHA_MASK, live));
  g_object_class_install_property(
      gobject_class, PROP_NU,
      g_param_spec_double(
          "nu", "Shen-Cai nu",
          "shen-cai offset rule T = mean + nu * std of min(R,G,B) over the image (published: 0.5)",
          0.0, 5.0, DEFAULT_NU, live));
  g_object_class_install_property(
      gobject_class, PROP_CLUSTERS,
      g_param_spec_int(
          "clusters", "Clusters",
          "intensity-ratio: number of pseudo-chromaticity groups, each with its own diffuse "
          "intensity ratio",
          1, 16, DEFAULT_CLUSTERS, live));
  g_object_class_install_property(
      gobject_class, PROP_SMOOTH,
      g_param_spec_double(
          "smooth", "Smoothing",
          "intensity-ratio: Gaussian sigma of the specular-layer smoothing (pixels, 0 = off)", 0.0,
          5.0, DEFAULT_SMOOTH, live));
  g_object_class_install_property(
      gobject_class, PROP_RADIUS,
      g_param_spec_int(
          "radius", "Miyazaki radius",
          "miyazaki: half-size of the window of the diffuse-ratio minimum filter (pixels)", 1, 15,
          DEFAULT_RADIUS, live));
  g_object_class_install_property(
      gobject_class, PROP_TOLERANCE,
      g_param_spec_double(
          "tolerance", "Miyazaki tolerance",
          "miyazaki: pixels whose intensity/saturation ratio is within this fraction above the "
          "window minimum are left alone (absorbs sensor noise; 0 = the plain minimum filter)",
          0.0, 1.0, DEFAULT_TOLERANCE, live));
  g_object_class_install_property(
      gobject_class, PROP_PROTECT_WHITE,
      g_param_spec_boolean("protect-white", "Protect white objects",
                           "Leave white objects untouched (a white instrument, the arm's light "
                           "sleeve with its shaded side, across its green rings): achromatic "
                           "regions grown from bright seeds covering at least 0.2 % of the frame; "
                           "every method would otherwise explain them as specular light and turn "
                           "them grey",
                           DEFAULT_PROTECT_WHITE, live));
  g_object_class_install_property(
      gobject_class, PROP_HIGHLIGHT_FRACTION,
      g_param_spec_double("highlight-fraction", "Highlight fraction",
                          "Fraction of the last frame's pixels in the highlight mask (0..1)", 0.0,
                          1.0, 0.0, (GParamFlags)(G_PARAM_READABLE | G_PARAM_STATIC_STRINGS)));

  gst_element_class_set_static_metadata(
      element_class, "Specular highlight removal", "Filter/Effect/Video",
      "Removes specular highlights from endoscopic video in place (Shen & Cai, Miyazaki, "
      "intensity ratio), optionally fills clipped cores and writes a highlight mask to alpha",
      "gst-stiffflop developers");
  gst_element_class_add_static_pad_template(element_class, &sink_template);
  gst_element_class_add_static_pad_template(element_class, &src_template);

  trans_class->start = GST_DEBUG_FUNCPTR(gst_despecular_start);
  trans_class->sink_event = GST_DEBUG_FUNCPTR(gst_despecular_sink_event);
  filter_class->set_info = GST_DEBUG_FUNCPTR(gst_despecular_set_info);
  filter_class->transform_frame_ip = GST_DEBUG_FUNCPTR(gst_despecular_transform_frame_ip);

  gst_type_mark_as_plugin_api(GST_TYPE_DESPECULAR_METHOD, (GstPluginAPIFlags)0);
}

static void gst_despecular_init(GstDespecular *self) {
  self->settings = Settings{
      DEFAULT_METHOD,         DEFAULT_INPAINT,    DEFAULT_CLIP_LEVEL, DEFAULT_INPAINT_MARGIN,
      DEFAULT_MASK_THRESHOLD, DEFAULT_ALPHA_MASK, DEFAULT_NU,         DEFAULT_CLUSTERS,
      DEFAULT_SMOOTH,         DEFAULT_RADIUS,     DEFAULT_TOLERANCE,  DEFAULT_PROTECT_WHITE};
  self->highlight_fraction = 0;
  self->impl = new sf::specular::Despecular();
}
