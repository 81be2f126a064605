/* gst-stiffflop detection meta: registration, copy and video-transform handling. */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include "sf-meta-private.h"

#include <cmath>
#include <cstring>

/* ---- ellipse and point mapping shared with the truth meta ---- */

void sf_map_point(const SfPixelMap *map, gdouble *x, gdouble *y) {
  *x = *x * map->sx + map->dx;
  *y = *y * map->sy + map->dy;
}

void sf_map_ellipse(const SfPixelMap *map, GstSfEllipse *e) {
  sf_map_point(map, &e->cx, &e->cy);
  if (map->sx == map->sy) {
    e->a *= map->sx;
    e->b *= map->sx;
    return;
  }
  /* Anisotropic scale: the image of an ellipse is an ellipse; map its shape matrix
   * M = R diag(a^2, b^2) R^T by S M S and take the eigen decomposition again. */
  const double t = e->angle * G_PI / 180.0, c = std::cos(t), s = std::sin(t);
  const double a2 = e->a * e->a, b2 = e->b * e->b;
  double m00 = a2 * c * c + b2 * s * s, m01 = (a2 - b2) * c * s, m11 = a2 * s * s + b2 * c * c;
  m00 *= map->sx * map->sx;
  m01 *= map->sx * map->sy;
  m11 *= map->sy * map->sy;
  const double tr = m00 + m11, det = m00 * m11 - m01 * m01;
  const double disc = std::sqrt(std::max(0.0, tr * tr / 4 - det));
  const double l1 = tr / 2 + disc, l2 = std::max(0.0, tr / 2 - disc);
  e->a = std::sqrt(l1);
  e->b = std::sqrt(l2);
  e->angle = 0.5 * std::atan2(2 * m01, m00 - m11) * 180.0 / G_PI;
}

void sf_map_camera(const SfPixelMap *map, GstSfCameraModel *cam, gint out_w, gint out_h) {
  if (!cam->valid)
    return;
  /* Intrinsics use OpenCV's centre-of-pixel convention: u_cv = u_edge - 0.5. */
  cam->fx *= map->sx;
  cam->fy *= map->sy;
  cam->cx = (cam->cx + 0.5) * map->sx + map->dx - 0.5;
  cam->cy = (cam->cy + 0.5) * map->sy + map->dy - 0.5;
  cam->width = out_w;
  cam->height = out_h;
}

gboolean sf_pixel_map_from_transform(GQuark type, gpointer data, SfPixelMap *map, gint *out_w,
                                     gint *out_h) {
  if (GST_VIDEO_META_TRANSFORM_IS_SCALE(type)) {
    GstVideoMetaTransform *trans = (GstVideoMetaTransform *)data;
    const gint iw = GST_VIDEO_INFO_WIDTH(trans->in_info);
    const gint ih = GST_VIDEO_INFO_HEIGHT(trans->in_info);
    const gint ow = GST_VIDEO_INFO_WIDTH(trans->out_info);
    const gint oh = GST_VIDEO_INFO_HEIGHT(trans->out_info);
    if (iw <= 0 || ih <= 0)
      return FALSE;
    map->sx = (gdouble)ow / iw;
    map->sy = (gdouble)oh / ih;
    map->dx = map->dy = 0.0;
    *out_w = ow;
    *out_h = oh;
    return TRUE;
  }
  return FALSE;
}

/* ---- the detection meta ---- */

static void arm_clear(GstSfArm *arm) {
  g_free(arm->scores);
  g_free(arm->centerline);
  g_free(arm->diameter_px);
  g_free(arm->centerline_3d);
  g_free(arm->centerline_target);
  arm->scores = NULL;
  arm->centerline = arm->diameter_px = arm->centerline_3d = arm->centerline_target = NULL;
}

static void arm_deep_copy(GstSfArm *dst, const GstSfArm *src) {
  *dst = *src;
  const gsize n_scores = (gsize)src->grid_cols * src->grid_rows;
  dst->scores = src->scores ? (gfloat *)g_memdup2(src->scores, n_scores * sizeof(gfloat)) : NULL;
  dst->centerline = src->centerline
                        ? (gdouble *)g_memdup2(src->centerline, 2 * src->n_points * sizeof(gdouble))
                        : NULL;
  dst->diameter_px = src->diameter_px
                         ? (gdouble *)g_memdup2(src->diameter_px, src->n_points * sizeof(gdouble))
                         : NULL;
  dst->centerline_3d =
      src->centerline_3d
          ? (gdouble *)g_memdup2(src->centerline_3d, 3 * src->n_points * sizeof(gdouble))
          : NULL;
  dst->centerline_target =
      src->centerline_target
          ? (gdouble *)g_memdup2(src->centerline_target, 3 * src->n_points * sizeof(gdouble))
          : NULL;
}

static void arm_array_clear_func(gpointer data) {
  arm_clear((GstSfArm *)data);
}

static gboolean sf_detection_meta_init(GstMeta *meta, gpointer, GstBuffer *) {
  GstSfDetectionMeta *m = (GstSfDetectionMeta *)meta;
  m->version = GST_SF_META_VERSION;
  m->frame = g_strdup("camera");
  memset(&m->camera, 0, sizeof(m->camera));
  m->width = m->height = 0;
  m->rings = g_array_new(FALSE, TRUE, sizeof(GstSfRing));
  m->arms = g_array_new(FALSE, TRUE, sizeof(GstSfArm));
  g_array_set_clear_func(m->arms, arm_array_clear_func);
  memset(&m->registration, 0, sizeof(m->registration));
  m->registration.status = GST_SF_REGISTRATION_NONE;
  m->registration.stamp = GST_CLOCK_TIME_NONE;
  m->registration.age = -1;
  for (int i = 0; i < 4; ++i)
    m->registration.transform[i * 5] = 1.0;
  memset(m->_sf_reserved, 0, sizeof(m->_sf_reserved));
  return TRUE;
}

static void sf_detection_meta_free(GstMeta *meta, GstBuffer *) {
  GstSfDetectionMeta *m = (GstSfDetectionMeta *)meta;
  g_free(m->frame);
  g_array_free(m->rings, TRUE);
  g_array_free(m->arms, TRUE);
  g_free(m->registration.reason);
  g_free(m->registration.target_frame);
}

static void sf_detection_meta_copy_into(GstSfDetectionMeta *dst, const GstSfDetectionMeta *src) {
  dst->version = src->version;
  gst_sf_detection_meta_set_frame(dst, src->frame);
  dst->camera = src->camera;
  dst->width = src->width;
  dst->height = src->height;
  g_array_set_size(dst->rings, 0);
  g_array_append_vals(dst->rings, src->rings->data, src->rings->len);
  g_array_set_size(dst->arms, 0);
  for (guint i = 0; i < src->arms->len; ++i)
    gst_sf_detection_meta_add_arm(dst, &g_array_index(src->arms, GstSfArm, i));
  const GstSfRegistration *r = &src->registration;
  gst_sf_detection_meta_set_registration(dst, r->status, r->reason, r->target_frame, r->transform,
                                         r->stamp, r->age);
}

static void sf_detection_meta_map_pixels(GstSfDetectionMeta *m, const SfPixelMap *map, gint out_w,
                                         gint out_h) {
  const double lin = std::sqrt(map->sx * map->sy);
  for (guint i = 0; i < m->rings->len; ++i) {
    GstSfRing *r = &g_array_index(m->rings, GstSfRing, i);
    for (guint k = 0; k < r->n_edges && k < GST_SF_MAX_EDGES; ++k)
      sf_map_ellipse(map, &r->edges[k]);
    r->fit_residual_px *= lin;
  }
  for (guint i = 0; i < m->arms->len; ++i) {
    GstSfArm *a = &g_array_index(m->arms, GstSfArm, i);
    a->patch_width *= map->sx;
    a->patch_height *= map->sy;
    a->stride_x *= map->sx;
    a->stride_y *= map->sy;
    sf_map_point(map, &a->origin_x, &a->origin_y);
    for (guint k = 0; k < a->n_points; ++k) {
      if (a->centerline)
        sf_map_point(map, &a->centerline[2 * k], &a->centerline[2 * k + 1]);
      /* Exact for isotropic scaling; the geometric mean otherwise (documented). */
      if (a->diameter_px)
        a->diameter_px[k] *= lin;
    }
  }
  sf_map_camera(map, &m->camera, out_w, out_h);
  m->width = out_w;
  m->height = out_h;
}

static gboolean sf_detection_meta_transform(GstBuffer *dest, GstMeta *meta, GstBuffer *,
                                            GQuark type, gpointer data) {
  const GstSfDetectionMeta *src = (const GstSfDetectionMeta *)meta;

  if (GST_META_TRANSFORM_IS_COPY(type)) {
    GstMetaTransformCopy *copy = (GstMetaTransformCopy *)data;
    if (copy->region)
      return FALSE; /* a sub-region copy has no defined pixel mapping */
    GstSfDetectionMeta *dst = gst_buffer_get_sf_detection_meta(dest);
    if (!dst)
      dst = gst_buffer_add_sf_detection_meta(dest, src->width, src->height);
    if (!dst)
      return FALSE;
    sf_detection_meta_copy_into(dst, src);
    return TRUE;
  }

  SfPixelMap map;
  gint ow = 0, oh = 0;
  if (sf_pixel_map_from_transform(type, data, &map, &ow, &oh)) {
    GstSfDetectionMeta *dst = gst_buffer_add_sf_detection_meta(dest, ow, oh);
    if (!dst)
      return FALSE;
    sf_detection_meta_copy_into(dst, src);
    sf_detection_meta_map_pixels(dst, &map, ow, oh);
    return TRUE;
  }
  /* Unknown transform (flip, rotate, ...): drop rather than carry wrong pixel numbers. */
  return FALSE;
}

GType gst_sf_detection_meta_api_get_type(void) {
  static GType type = 0;
  static const gchar *tags[] = {GST_META_TAG_VIDEO_STR, GST_META_TAG_VIDEO_SIZE_STR,
                                GST_META_TAG_VIDEO_ORIENTATION_STR, NULL};
  if (g_once_init_enter(&type)) {
    GType t = gst_meta_api_type_register("GstSfDetectionMetaAPI", tags);
    g_once_init_leave(&type, t);
  }
  return type;
}

const GstMetaInfo *gst_sf_detection_meta_get_info(void) {
  static const GstMetaInfo *info = NULL;
  if (g_once_init_enter((GstMetaInfo **)&info)) {
    const GstMetaInfo *mi = gst_meta_register(GST_SF_DETECTION_META_API_TYPE, "GstSfDetectionMeta",
                                              sizeof(GstSfDetectionMeta), sf_detection_meta_init,
                                              sf_detection_meta_free, sf_detection_meta_transform);
    g_once_init_leave((GstMetaInfo **)&info, (GstMetaInfo *)mi);
  }
  return info;
}

GstSfDetectionMeta *gst_buffer_get_sf_detection_meta(GstBuffer *buffer) {
  return (GstSfDetectionMeta *)gst_buffer_get_meta(buffer, GST_SF_DETECTION_META_API_TYPE);
}

GstSfDetectionMeta *gst_buffer_add_sf_detection_meta(GstBuffer *buffer, gint width, gint height) {
  g_return_val_if_fail(GST_IS_BUFFER(buffer), NULL);
  GstSfDetectionMeta *m =
      (GstSfDetectionMeta *)gst_buffer_add_meta(buffer, GST_SF_DETECTION_META_INFO, NULL);
  if (m) {
    m->width = width;
    m->height = height;
  }
  return m;
}

GstSfDetectionMeta *gst_buffer_get_or_add_sf_detection_meta(GstBuffer *buffer, gint width,
                                                            gint height) {
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(buffer);
  return m ? m : gst_buffer_add_sf_detection_meta(buffer, width, height);
}

void gst_sf_ring_init(GstSfRing *ring) {
  memset(ring, 0, sizeof(*ring));
  ring->index = -1;
  ring->confidence = 0.0;
}

GstSfRing *gst_sf_detection_meta_add_ring(GstSfDetectionMeta *meta, const GstSfRing *ring) {
  g_return_val_if_fail(meta && ring, NULL);
  g_array_append_val(meta->rings, *ring);
  return &g_array_index(meta->rings, GstSfRing, meta->rings->len - 1);
}

guint gst_sf_detection_meta_get_n_rings(const GstSfDetectionMeta *meta) {
  return meta ? meta->rings->len : 0;
}

GstSfRing *gst_sf_detection_meta_get_ring(const GstSfDetectionMeta *meta, guint i) {
  g_return_val_if_fail(meta && i < meta->rings->len, NULL);
  return &g_array_index(meta->rings, GstSfRing, i);
}

void gst_sf_detection_meta_clear_rings(GstSfDetectionMeta *meta) {
  g_array_set_size(meta->rings, 0);
}

GstSfArm *gst_sf_detection_meta_add_arm(GstSfDetectionMeta *meta, const GstSfArm *arm) {
  g_return_val_if_fail(meta && arm, NULL);
  GstSfArm copy;
  arm_deep_copy(&copy, arm);
  g_array_append_val(meta->arms, copy);
  return &g_array_index(meta->arms, GstSfArm, meta->arms->len - 1);
}

guint gst_sf_detection_meta_get_n_arms(const GstSfDetectionMeta *meta) {
  return meta ? meta->arms->len : 0;
}

GstSfArm *gst_sf_detection_meta_get_arm(const GstSfDetectionMeta *meta, guint i) {
  g_return_val_if_fail(meta && i < meta->arms->len, NULL);
  return &g_array_index(meta->arms, GstSfArm, i);
}

gdouble *gst_sf_arm_alloc_centerline_target(GstSfArm *arm) {
  g_free(arm->centerline_target);
  arm->centerline_target = arm->n_points ? g_new0(gdouble, 3 * arm->n_points) : NULL;
  return arm->centerline_target;
}

void gst_sf_detection_meta_set_camera(GstSfDetectionMeta *meta, const GstSfCameraModel *camera) {
  meta->camera = *camera;
}

void gst_sf_detection_meta_set_frame(GstSfDetectionMeta *meta, const gchar *frame) {
  if (meta->frame == frame)
    return;
  g_free(meta->frame);
  meta->frame = g_strdup(frame ? frame : "camera");
}

void gst_sf_detection_meta_set_registration(GstSfDetectionMeta *meta,
                                            GstSfRegistrationStatus status, const gchar *reason,
                                            const gchar *target_frame, const gdouble transform[16],
                                            GstClockTime stamp, gint64 age) {
  GstSfRegistration *r = &meta->registration;
  r->status = status;
  if (r->reason != reason) {
    gchar *old = r->reason;
    r->reason = g_strdup(reason);
    g_free(old);
  }
  if (r->target_frame != target_frame) {
    gchar *old = r->target_frame;
    r->target_frame = g_strdup(target_frame);
    g_free(old);
  }
  if (transform && transform != r->transform)
    memcpy(r->transform, transform, sizeof(r->transform));
  r->stamp = stamp;
  r->age = age;
}

static const char *const status_names[] = {
    "none", "ok", "no-tracker-data", "stale", "out-of-volume", "gap", "future", "no-pose", "error"};

const gchar *gst_sf_registration_status_to_string(GstSfRegistrationStatus status) {
  if ((guint)status < G_N_ELEMENTS(status_names))
    return status_names[status];
  return "error";
}

gboolean gst_sf_registration_status_from_string(const gchar *str, GstSfRegistrationStatus *status) {
  for (guint i = 0; str && i < G_N_ELEMENTS(status_names); ++i)
    if (g_str_equal(str, status_names[i])) {
      *status = (GstSfRegistrationStatus)i;
      return TRUE;
    }
  return FALSE;
}

/* ---- ROI metas for generic consumers ---- */

static void ellipse_bbox(const GstSfEllipse *e, double *x0, double *y0, double *x1, double *y1) {
  const double t = e->angle * G_PI / 180.0, c = std::cos(t), s = std::sin(t);
  const double hw = std::sqrt(e->a * e->a * c * c + e->b * e->b * s * s);
  const double hh = std::sqrt(e->a * e->a * s * s + e->b * e->b * c * c);
  *x0 = e->cx - hw;
  *x1 = e->cx + hw;
  *y0 = e->cy - hh;
  *y1 = e->cy + hh;
}

static GstVideoRegionOfInterestMeta *add_roi(GstBuffer *buffer, const char *type, double x0,
                                             double y0, double x1, double y1) {
  x0 = std::max(0.0, std::floor(x0));
  y0 = std::max(0.0, std::floor(y0));
  x1 = std::max(x0, std::ceil(x1));
  y1 = std::max(y0, std::ceil(y1));
  return gst_buffer_add_video_region_of_interest_meta(buffer, type, (guint)x0, (guint)y0,
                                                      (guint)(x1 - x0), (guint)(y1 - y0));
}

GstVideoRegionOfInterestMeta *gst_sf_buffer_add_ring_roi(GstBuffer *buffer, const GstSfRing *ring) {
  g_return_val_if_fail(buffer && ring, NULL);
  if (ring->n_edges == 0)
    return NULL;
  double x0 = G_MAXDOUBLE, y0 = G_MAXDOUBLE, x1 = -G_MAXDOUBLE, y1 = -G_MAXDOUBLE;
  for (guint k = 0; k < ring->n_edges && k < GST_SF_MAX_EDGES; ++k) {
    double a, b, c, d;
    ellipse_bbox(&ring->edges[k], &a, &b, &c, &d);
    x0 = std::min(x0, a);
    y0 = std::min(y0, b);
    x1 = std::max(x1, c);
    y1 = std::max(y1, d);
  }
  GstVideoRegionOfInterestMeta *roi = add_roi(buffer, "ring-marker", x0, y0, x1, y1);
  GstStructure *s = gst_structure_new(
      "ring-marker", "index", G_TYPE_INT, ring->index, "confidence", G_TYPE_DOUBLE,
      ring->confidence, "center-x", G_TYPE_DOUBLE, ring->edges[0].cx, "center-y", G_TYPE_DOUBLE,
      ring->edges[0].cy, "fit-residual-px", G_TYPE_DOUBLE, ring->fit_residual_px, "has-pose",
      G_TYPE_BOOLEAN, ring->has_pose, NULL);
  if (ring->has_pose)
    gst_structure_set(s, "x-mm", G_TYPE_DOUBLE, ring->center[0], "y-mm", G_TYPE_DOUBLE,
                      ring->center[1], "z-mm", G_TYPE_DOUBLE, ring->center[2], NULL);
  gst_video_region_of_interest_meta_add_param(roi, s);
  return roi;
}

GstVideoRegionOfInterestMeta *gst_sf_buffer_add_arm_roi(GstBuffer *buffer, const GstSfArm *arm) {
  g_return_val_if_fail(buffer && arm, NULL);
  double x0 = G_MAXDOUBLE, y0 = G_MAXDOUBLE, x1 = -G_MAXDOUBLE, y1 = -G_MAXDOUBLE;
  for (guint k = 0; k < arm->n_points && arm->centerline; ++k) {
    const double r = arm->diameter_px ? 0.5 * arm->diameter_px[k] : 0.0;
    x0 = std::min(x0, arm->centerline[2 * k] - r);
    x1 = std::max(x1, arm->centerline[2 * k] + r);
    y0 = std::min(y0, arm->centerline[2 * k + 1] - r);
    y1 = std::max(y1, arm->centerline[2 * k + 1] + r);
  }
  if (x0 > x1)
    return NULL;
  GstVideoRegionOfInterestMeta *roi = add_roi(buffer, "arm", x0, y0, x1, y1);
  GstStructure *s =
      gst_structure_new("arm", "confidence", G_TYPE_DOUBLE, arm->confidence, "n-points",
                        G_TYPE_UINT, arm->n_points, "has-3d", G_TYPE_BOOLEAN, arm->has_3d, NULL);
  if (arm->has_3d)
    gst_structure_set(s, "distance-mm", G_TYPE_DOUBLE, arm->distance_mm, NULL);
  gst_video_region_of_interest_meta_add_param(roi, s);
  return roi;
}
