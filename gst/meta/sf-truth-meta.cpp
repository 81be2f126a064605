/* gst-stiffflop ground-truth meta. */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include "sf-meta-private.h"

#include <cmath>
#include <cstring>

static gboolean sf_truth_meta_init(GstMeta *meta, gpointer, GstBuffer *) {
  GstSfTruthMeta *m = (GstSfTruthMeta *)meta;
  /* Zero everything past the GstMeta header, then set the non-zero defaults. */
  memset(((guint8 *)m) + sizeof(GstMeta), 0, sizeof(*m) - sizeof(GstMeta));
  m->rings = g_array_new(FALSE, TRUE, sizeof(GstSfTruthRing));
  m->connectors = g_array_new(FALSE, TRUE, sizeof(GstSfTruthConnector));
  m->exposure = 1.0;
  for (int i = 0; i < 4; ++i)
    m->camera_pose[i * 5] = 1.0;
  return TRUE;
}

static void sf_truth_meta_free(GstMeta *meta, GstBuffer *) {
  GstSfTruthMeta *m = (GstSfTruthMeta *)meta;
  g_free(m->backbone);
  g_free(m->backbone_px);
  g_array_free(m->rings, TRUE);
  g_array_free(m->connectors, TRUE);
  gst_clear_buffer(&m->mask);
  gst_clear_buffer(&m->diffuse);
}

static void copy_into(GstSfTruthMeta *d, const GstSfTruthMeta *s, gboolean with_images) {
  d->frame_number = s->frame_number;
  d->camera = s->camera;
  d->width = s->width;
  d->height = s->height;
  d->arm_in_view = s->arm_in_view;
  d->arm_diameter_mm = s->arm_diameter_mm;
  gst_sf_truth_meta_set_backbone(d, s->n_backbone, s->backbone, s->backbone_px);
  g_array_set_size(d->rings, 0);
  g_array_append_vals(d->rings, s->rings->data, s->rings->len);
  g_array_set_size(d->connectors, 0);
  g_array_append_vals(d->connectors, s->connectors->data, s->connectors->len);
  memcpy(d->camera_pose, s->camera_pose, sizeof(d->camera_pose));
  d->exposure = s->exposure;
  d->exposure_long = s->exposure_long;
  d->perturbation_mm = s->perturbation_mm;
  d->arm_pixel_count = s->arm_pixel_count;
  gst_sf_truth_meta_set_mask(d, with_images ? s->mask : NULL);
  gst_sf_truth_meta_set_diffuse(d, with_images ? s->diffuse : NULL);
}

static gboolean sf_truth_meta_transform(GstBuffer *dest, GstMeta *meta, GstBuffer *, GQuark type,
                                        gpointer data) {
  const GstSfTruthMeta *src = (const GstSfTruthMeta *)meta;
  if (GST_META_TRANSFORM_IS_COPY(type)) {
    GstMetaTransformCopy *copy = (GstMetaTransformCopy *)data;
    if (copy->region)
      return FALSE;
    GstSfTruthMeta *dst = gst_buffer_get_sf_truth_meta(dest);
    if (!dst)
      dst = gst_buffer_add_sf_truth_meta(dest, src->width, src->height);
    copy_into(dst, src, TRUE);
    return TRUE;
  }
  SfPixelMap map;
  gint ow = 0, oh = 0;
  if (sf_pixel_map_from_transform(type, data, &map, &ow, &oh)) {
    GstSfTruthMeta *dst = gst_buffer_add_sf_truth_meta(dest, ow, oh);
    copy_into(dst, src, FALSE); /* mask and diffuse no longer match the frame */
    for (guint i = 0; i < dst->n_backbone && dst->backbone_px; ++i)
      sf_map_point(&map, &dst->backbone_px[2 * i], &dst->backbone_px[2 * i + 1]);
    for (guint i = 0; i < dst->rings->len; ++i) {
      GstSfTruthRing *r = &g_array_index(dst->rings, GstSfTruthRing, i);
      for (int k = 0; k < GST_SF_MAX_EDGES; ++k)
        sf_map_ellipse(&map, &r->edges[k]);
      sf_map_point(&map, &r->projected_center[0], &r->projected_center[1]);
    }
    sf_map_camera(&map, &dst->camera, ow, oh);
    dst->arm_pixel_count = (guint64)std::llround(dst->arm_pixel_count * map.sx * map.sy);
    return TRUE;
  }
  return FALSE;
}

GType gst_sf_truth_meta_api_get_type(void) {
  static GType type = 0;
  static const gchar *tags[] = {GST_META_TAG_VIDEO_STR, GST_META_TAG_VIDEO_SIZE_STR,
                                GST_META_TAG_VIDEO_ORIENTATION_STR, NULL};
  if (g_once_init_enter(&type)) {
    GType t = gst_meta_api_type_register("GstSfTruthMetaAPI", tags);
    g_once_init_leave(&type, t);
  }
  return type;
}

const GstMetaInfo *gst_sf_truth_meta_get_info(void) {
  static const GstMetaInfo *info = NULL;
  if (g_once_init_enter((GstMetaInfo **)&info)) {
    const GstMetaInfo *mi =
        gst_meta_register(GST_SF_TRUTH_META_API_TYPE, "GstSfTruthMeta", sizeof(GstSfTruthMeta),
                          sf_truth_meta_init, sf_truth_meta_free, sf_truth_meta_transform);
    g_once_init_leave((GstMetaInfo **)&info, (GstMetaInfo *)mi);
  }
  return info;
}

GstSfTruthMeta *gst_buffer_get_sf_truth_meta(GstBuffer *buffer) {
  return (GstSfTruthMeta *)gst_buffer_get_meta(buffer, GST_SF_TRUTH_META_API_TYPE);
}

GstSfTruthMeta *gst_buffer_add_sf_truth_meta(GstBuffer *buffer, gint width, gint height) {
  g_return_val_if_fail(GST_IS_BUFFER(buffer), NULL);
  GstSfTruthMeta *m = (GstSfTruthMeta *)gst_buffer_add_meta(buffer, GST_SF_TRUTH_META_INFO, NULL);
  if (m) {
    m->width = width;
    m->height = height;
  }
  return m;
}

void gst_sf_truth_meta_set_backbone(GstSfTruthMeta *meta, guint n, const gdouble *points_3d,
                                    const gdouble *points_px) {
  if (meta->backbone == points_3d && meta->backbone_px == points_px)
    return;
  g_free(meta->backbone);
  g_free(meta->backbone_px);
  meta->n_backbone = n;
  meta->backbone =
      (n && points_3d) ? (gdouble *)g_memdup2(points_3d, 3 * n * sizeof(gdouble)) : NULL;
  meta->backbone_px =
      (n && points_px) ? (gdouble *)g_memdup2(points_px, 2 * n * sizeof(gdouble)) : NULL;
}

void gst_sf_truth_meta_add_ring(GstSfTruthMeta *meta, const GstSfTruthRing *ring) {
  g_array_append_val(meta->rings, *ring);
}

void gst_sf_truth_meta_add_connector(GstSfTruthMeta *meta, const GstSfTruthConnector *c) {
  g_array_append_val(meta->connectors, *c);
}

void gst_sf_truth_meta_set_mask(GstSfTruthMeta *meta, GstBuffer *mask) {
  gst_buffer_replace(&meta->mask, mask);
}

void gst_sf_truth_meta_set_diffuse(GstSfTruthMeta *meta, GstBuffer *diffuse) {
  gst_buffer_replace(&meta->diffuse, diffuse);
}
