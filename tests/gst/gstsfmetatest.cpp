/* sfmetatest (test-only): attaches a known detection meta to every video buffer, with geometry
 * given as fractions of the frame size, so tests can check how the numbers travel through
 * videoscale, videocrop and metajson. */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <gst/base/gstbasetransform.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>

#define GST_TYPE_SF_META_TEST (gst_sf_meta_test_get_type())
G_DECLARE_FINAL_TYPE(GstSfMetaTest, gst_sf_meta_test, GST, SF_META_TEST, GstBaseTransform)

struct _GstSfMetaTest {
  GstBaseTransform parent;
  GstVideoInfo info;
  gboolean with_truth;
};

enum { PROP_0, PROP_WITH_TRUTH };

G_DEFINE_TYPE(GstSfMetaTest, gst_sf_meta_test, GST_TYPE_BASE_TRANSFORM);
GST_ELEMENT_REGISTER_DEFINE(sfmetatest, "sfmetatest", GST_RANK_NONE, GST_TYPE_SF_META_TEST);

static GstStaticPadTemplate sink_t =
    GST_STATIC_PAD_TEMPLATE("sink", GST_PAD_SINK, GST_PAD_ALWAYS, GST_STATIC_CAPS("video/x-raw"));
static GstStaticPadTemplate src_t =
    GST_STATIC_PAD_TEMPLATE("src", GST_PAD_SRC, GST_PAD_ALWAYS, GST_STATIC_CAPS("video/x-raw"));

static gboolean set_caps(GstBaseTransform *trans, GstCaps *incaps, GstCaps *) {
  return gst_video_info_from_caps(&GST_SF_META_TEST(trans)->info, incaps);
}

static GstFlowReturn transform_ip(GstBaseTransform *trans, GstBuffer *buf) {
  GstSfMetaTest *self = GST_SF_META_TEST(trans);
  const gint w = GST_VIDEO_INFO_WIDTH(&self->info), h = GST_VIDEO_INFO_HEIGHT(&self->info);
  GstSfDetectionMeta *m = gst_buffer_add_sf_detection_meta(buf, w, h);
  GstSfCameraModel cam = {};
  cam.valid = TRUE;
  cam.width = w;
  cam.height = h;
  cam.fx = cam.fy = w;
  cam.cx = 0.5 * w - 0.5;
  cam.cy = 0.5 * h - 0.5;
  gst_sf_detection_meta_set_camera(m, &cam);

  GstSfRing r;
  gst_sf_ring_init(&r);
  r.index = 0;
  r.n_edges = 2;
  r.edges[0] = {0.25 * w, 0.5 * h, 0.125 * w, 0.0625 * w, 30.0};
  r.edges[1] = {0.25 * w + 2, 0.5 * h, 0.125 * w, 0.0625 * w, 30.0};
  r.fit_residual_px = 0.1;
  r.inlier_ratio = 0.95;
  r.arc_fraction = 0.8;
  r.confidence = 0.9;
  r.has_pose = TRUE;
  r.center[2] = 60.0;
  r.normal[2] = -1.0;
  r.alt_center[2] = 60.0;
  r.alt_normal[1] = 1.0;
  GstSfRing *stored = gst_sf_detection_meta_add_ring(m, &r);
  gst_sf_buffer_add_ring_roi(buf, stored);

  double cl[10], d[5], c3[15];
  for (int i = 0; i < 5; ++i) {
    cl[2 * i] = (0.1 + 0.2 * i) * w;
    cl[2 * i + 1] = (0.1 + 0.2 * i) * h;
    d[i] = 0.05 * w;
    c3[3 * i] = i;
    c3[3 * i + 1] = 0;
    c3[3 * i + 2] = 50 + i;
  }
  float scores[4] = {1.f, -1.f, 0.5f, -0.25f};
  GstSfArm arm = {};
  arm.patch_width = arm.patch_height = arm.stride_x = arm.stride_y = 0.5 * w;
  arm.grid_cols = 2;
  arm.grid_rows = 2;
  arm.scores = scores;
  arm.n_points = 5;
  arm.centerline = cl;
  arm.diameter_px = d;
  arm.has_3d = TRUE;
  arm.centerline_3d = c3;
  arm.distance_mm = 52;
  arm.confidence = 0.8;
  arm.plausibility = -1;
  gst_sf_buffer_add_arm_roi(buf, gst_sf_detection_meta_add_arm(m, &arm));

  if (self->with_truth) {
    GstSfTruthMeta *t = gst_buffer_add_sf_truth_meta(buf, w, h);
    t->arm_in_view = TRUE;
    t->arm_diameter_mm = 14;
    double bb[6] = {0, 0, 50, 0, 0, 60}, bpx[4] = {0.5 * w, 0.5 * h, 0.5 * w, 0.25 * h};
    gst_sf_truth_meta_set_backbone(t, 2, bb, bpx);
    GstSfTruthRing tr = {};
    tr.index = 0;
    tr.edges[0] = r.edges[0];
    tr.edges[1] = r.edges[1];
    tr.projected_center[0] = 0.25 * w;
    tr.projected_center[1] = 0.5 * h;
    tr.center[2] = 60;
    tr.normal[2] = -1;
    tr.visible_fraction = 1;
    tr.in_view = TRUE;
    gst_sf_truth_meta_add_ring(t, &tr);
  }
  return GST_FLOW_OK;
}

static void set_property(GObject *o, guint id, const GValue *v, GParamSpec *p) {
  if (id == PROP_WITH_TRUTH)
    GST_SF_META_TEST(o)->with_truth = g_value_get_boolean(v);
  else
    G_OBJECT_WARN_INVALID_PROPERTY_ID(o, id, p);
}

static void get_property(GObject *o, guint id, GValue *v, GParamSpec *p) {
  if (id == PROP_WITH_TRUTH)
    g_value_set_boolean(v, GST_SF_META_TEST(o)->with_truth);
  else
    G_OBJECT_WARN_INVALID_PROPERTY_ID(o, id, p);
}

static void gst_sf_meta_test_class_init(GstSfMetaTestClass *klass) {
  GObjectClass *oc = G_OBJECT_CLASS(klass);
  oc->set_property = set_property;
  oc->get_property = get_property;
  g_object_class_install_property(
      oc, PROP_WITH_TRUTH,
      g_param_spec_boolean("with-truth", "With truth", "Also attach a ground-truth meta", FALSE,
                           (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS)));
  GstElementClass *ec = GST_ELEMENT_CLASS(klass);
  gst_element_class_set_static_metadata(ec, "Test metadata", "Filter/Metadata",
                                        "Attaches known stiffflop metadata (test only)",
                                        "gst-stiffflop developers");
  gst_element_class_add_static_pad_template(ec, &sink_t);
  gst_element_class_add_static_pad_template(ec, &src_t);
  GstBaseTransformClass *tc = GST_BASE_TRANSFORM_CLASS(klass);
  tc->set_caps = set_caps;
  tc->transform_ip = transform_ip;
}

static void gst_sf_meta_test_init(GstSfMetaTest *self) {
  gst_base_transform_set_in_place(GST_BASE_TRANSFORM(self), TRUE);
}

static gboolean plugin_init(GstPlugin *plugin) {
  return GST_ELEMENT_REGISTER(sfmetatest, plugin);
}

GST_PLUGIN_DEFINE(GST_VERSION_MAJOR, GST_VERSION_MINOR, stiffflop_test,
                  "Test-only helpers for gst-stiffflop", plugin_init, VERSION, GST_LICENSE,
                  GST_PACKAGE_NAME, GST_PACKAGE_ORIGIN)
