/* JSON form of the gst-stiffflop metas (json-glib). Schema: docs/metadata.md. */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include "sf-meta-private.h"

#include <json-glib/json-glib.h>

#include <cmath>
#include <cstring>

// The quark's name is the error domain users see (GLib.Error.domain): clang-format would put
// spaces into the dashed name, which G_DEFINE_QUARK stringifies.
// clang-format off
G_DEFINE_QUARK(gst-sf-json-error-quark, gst_sf_json_error)
// clang-format on

namespace {

/* ---------------- writing ---------------- */

void add_double(JsonBuilder *b, const char *name, double v) {
  json_builder_set_member_name(b, name);
  if (std::isfinite(v))
    json_builder_add_double_value(b, v);
  else
    json_builder_add_null_value(b); /* JSON has no NaN: null means "not a number" */
}

void add_int(JsonBuilder *b, const char *name, gint64 v) {
  json_builder_set_member_name(b, name);
  json_builder_add_int_value(b, v);
}

void add_bool(JsonBuilder *b, const char *name, gboolean v) {
  json_builder_set_member_name(b, name);
  json_builder_add_boolean_value(b, v);
}

void add_string(JsonBuilder *b, const char *name, const char *v) {
  json_builder_set_member_name(b, name);
  if (v)
    json_builder_add_string_value(b, v);
  else
    json_builder_add_null_value(b);
}

void add_time(JsonBuilder *b, const char *name, GstClockTime t) {
  json_builder_set_member_name(b, name);
  if (GST_CLOCK_TIME_IS_VALID(t))
    json_builder_add_int_value(b, (gint64)t);
  else
    json_builder_add_null_value(b);
}

void add_value(JsonBuilder *b, double v) {
  if (std::isfinite(v))
    json_builder_add_double_value(b, v);
  else
    json_builder_add_null_value(b);
}

void add_vec(JsonBuilder *b, const char *name, const double *v, guint n, gboolean valid = TRUE) {
  json_builder_set_member_name(b, name);
  if (!valid || !v) {
    json_builder_add_null_value(b);
    return;
  }
  json_builder_begin_array(b);
  for (guint i = 0; i < n; ++i)
    add_value(b, v[i]);
  json_builder_end_array(b);
}

/* Points as an array of [x, y(, z)] arrays. */
void add_points(JsonBuilder *b, const char *name, const double *v, guint n, guint dim) {
  json_builder_set_member_name(b, name);
  if (!v) {
    json_builder_add_null_value(b);
    return;
  }
  json_builder_begin_array(b);
  for (guint i = 0; i < n; ++i) {
    json_builder_begin_array(b);
    for (guint k = 0; k < dim; ++k)
      add_value(b, v[i * dim + k]);
    json_builder_end_array(b);
  }
  json_builder_end_array(b);
}

void add_camera(JsonBuilder *b, const GstSfCameraModel *c) {
  json_builder_set_member_name(b, "camera");
  if (!c->valid) {
    json_builder_add_null_value(b);
    return;
  }
  json_builder_begin_object(b);
  add_int(b, "width", c->width);
  add_int(b, "height", c->height);
  add_double(b, "fx", c->fx);
  add_double(b, "fy", c->fy);
  add_double(b, "cx", c->cx);
  add_double(b, "cy", c->cy);
  add_vec(b, "dist", c->dist, 5);
  json_builder_end_object(b);
}

void add_ellipse(JsonBuilder *b, const GstSfEllipse *e) {
  json_builder_begin_object(b);
  add_double(b, "cx", e->cx);
  add_double(b, "cy", e->cy);
  add_double(b, "a", e->a);
  add_double(b, "b", e->b);
  add_double(b, "angle", e->angle);
  json_builder_end_object(b);
}

void build_detections(JsonBuilder *b, const GstSfDetectionMeta *m) {
  json_builder_begin_object(b);
  add_int(b, "version", m->version);
  add_string(b, "frame", m->frame);
  add_int(b, "width", m->width);
  add_int(b, "height", m->height);
  add_camera(b, &m->camera);

  json_builder_set_member_name(b, "rings");
  json_builder_begin_array(b);
  for (guint i = 0; i < m->rings->len; ++i) {
    const GstSfRing *r = &g_array_index(m->rings, GstSfRing, i);
    json_builder_begin_object(b);
    add_int(b, "index", r->index);
    add_int(b, "track_id", r->track_id);
    json_builder_set_member_name(b, "edges");
    json_builder_begin_array(b);
    for (guint k = 0; k < r->n_edges && k < GST_SF_MAX_EDGES; ++k)
      add_ellipse(b, &r->edges[k]);
    json_builder_end_array(b);
    add_bool(b, "undistorted", r->undistorted);
    add_double(b, "fit_residual_px", r->fit_residual_px);
    add_double(b, "inlier_ratio", r->inlier_ratio);
    add_double(b, "arc_fraction", r->arc_fraction);
    add_double(b, "confidence", r->confidence);
    add_vec(b, "center", r->center, 3, r->has_pose);
    add_vec(b, "normal", r->normal, 3, r->has_pose);
    add_vec(b, "alt_center", r->alt_center, 3, r->has_pose);
    add_vec(b, "alt_normal", r->alt_normal, 3, r->has_pose);
    add_vec(b, "center_target", r->center_target, 3, r->registered);
    add_vec(b, "normal_target", r->normal_target, 3, r->registered);
    add_vec(b, "center_cov", r->center_cov, 6, r->has_pose && r->has_covariance);
    add_vec(b, "center_cov_target", r->center_cov_target, 6, r->registered && r->has_covariance);
    json_builder_end_object(b);
  }
  json_builder_end_array(b);

  json_builder_set_member_name(b, "arms");
  json_builder_begin_array(b);
  for (guint i = 0; i < m->arms->len; ++i) {
    const GstSfArm *a = &g_array_index(m->arms, GstSfArm, i);
    json_builder_begin_object(b);
    json_builder_set_member_name(b, "patches");
    json_builder_begin_object(b);
    add_double(b, "width", a->patch_width);
    add_double(b, "height", a->patch_height);
    add_double(b, "stride_x", a->stride_x);
    add_double(b, "stride_y", a->stride_y);
    add_double(b, "origin_x", a->origin_x);
    add_double(b, "origin_y", a->origin_y);
    add_int(b, "cols", a->grid_cols);
    add_int(b, "rows", a->grid_rows);
    json_builder_set_member_name(b, "scores");
    if (a->scores) {
      json_builder_begin_array(b);
      for (guint k = 0; k < a->grid_cols * a->grid_rows; ++k)
        add_value(b, a->scores[k]);
      json_builder_end_array(b);
    } else {
      json_builder_add_null_value(b);
    }
    json_builder_end_object(b);
    add_points(b, "centerline", a->centerline, a->n_points, 2);
    add_vec(b, "diameter_px", a->diameter_px, a->n_points);
    add_points(b, "centerline_3d", a->has_3d ? a->centerline_3d : NULL, a->n_points, 3);
    add_double(b, "distance_mm", a->has_3d ? a->distance_mm : NAN);
    add_double(b, "confidence", a->confidence);
    add_double(b, "plausibility", a->plausibility);
    add_points(b, "centerline_target", a->registered ? a->centerline_target : NULL, a->n_points, 3);
    json_builder_end_object(b);
  }
  json_builder_end_array(b);

  const GstSfRegistration *r = &m->registration;
  json_builder_set_member_name(b, "registration");
  json_builder_begin_object(b);
  add_string(b, "status", gst_sf_registration_status_to_string(r->status));
  add_string(b, "reason", r->reason);
  add_string(b, "target_frame", r->target_frame);
  add_vec(b, "transform", r->transform, 16, r->status == GST_SF_REGISTRATION_OK);
  add_time(b, "stamp", r->stamp);
  json_builder_set_member_name(b, "age_ns");
  if (r->age >= 0)
    json_builder_add_int_value(b, r->age);
  else
    json_builder_add_null_value(b);
  json_builder_end_object(b);
  json_builder_end_object(b);
}

void build_truth(JsonBuilder *b, const GstSfTruthMeta *m) {
  json_builder_begin_object(b);
  add_int(b, "frame_number", (gint64)m->frame_number);
  add_int(b, "width", m->width);
  add_int(b, "height", m->height);
  add_camera(b, &m->camera);
  add_bool(b, "arm_in_view", m->arm_in_view);
  add_double(b, "arm_diameter_mm", m->arm_diameter_mm);
  add_int(b, "arm_pixel_count", (gint64)m->arm_pixel_count);
  add_points(b, "backbone", m->backbone, m->n_backbone, 3);
  add_points(b, "backbone_px", m->backbone_px, m->n_backbone, 2);
  json_builder_set_member_name(b, "rings");
  json_builder_begin_array(b);
  for (guint i = 0; i < m->rings->len; ++i) {
    const GstSfTruthRing *r = &g_array_index(m->rings, GstSfTruthRing, i);
    json_builder_begin_object(b);
    add_int(b, "index", r->index);
    add_vec(b, "center", r->center, 3);
    add_vec(b, "normal", r->normal, 3);
    json_builder_set_member_name(b, "edges");
    json_builder_begin_array(b);
    for (int k = 0; k < GST_SF_MAX_EDGES; ++k)
      add_ellipse(b, &r->edges[k]);
    json_builder_end_array(b);
    add_vec(b, "projected_center", r->projected_center, 2);
    add_double(b, "visible_fraction", r->visible_fraction);
    add_bool(b, "in_view", r->in_view);
    json_builder_end_object(b);
  }
  json_builder_end_array(b);
  json_builder_set_member_name(b, "connectors");
  json_builder_begin_array(b);
  for (guint i = 0; i < m->connectors->len; ++i) {
    const GstSfTruthConnector *c = &g_array_index(m->connectors, GstSfTruthConnector, i);
    json_builder_begin_object(b);
    add_int(b, "index", c->index);
    add_vec(b, "commanded", c->commanded, 3);
    add_vec(b, "actual", c->actual, 3);
    add_vec(b, "commanded_normal", c->commanded_normal, 3);
    add_vec(b, "actual_normal", c->actual_normal, 3);
    json_builder_end_object(b);
  }
  json_builder_end_array(b);
  add_vec(b, "camera_pose", m->camera_pose, 16);
  add_double(b, "exposure", m->exposure);
  add_bool(b, "exposure_long", m->exposure_long);
  add_double(b, "perturbation_mm", m->perturbation_mm);
  add_bool(b, "has_mask", m->mask != NULL);
  add_bool(b, "has_diffuse", m->diffuse != NULL);
  json_builder_end_object(b);
}

gchar *builder_to_string(JsonBuilder *b) {
  JsonNode *root = json_builder_get_root(b);
  JsonGenerator *gen = json_generator_new();
  json_generator_set_root(gen, root);
  gchar *s = json_generator_to_data(gen, NULL);
  g_object_unref(gen);
  json_node_unref(root);
  return s;
}

/* ---------------- reading ---------------- */

struct Reader {
  GError **error;
  bool ok = true;

  bool fail(const char *field, const char *what) {
    if (ok)
      g_set_error(error, GST_SF_JSON_ERROR, GST_SF_JSON_ERROR_INVALID, "field '%s': %s", field,
                  what);
    ok = false;
    return false;
  }

  JsonNode *member(JsonObject *o, const char *name) {
    return o && json_object_has_member(o, name) ? json_object_get_member(o, name) : NULL;
  }

  double num(JsonObject *o, const char *name, double def = NAN) {
    JsonNode *n = member(o, name);
    if (!n || JSON_NODE_HOLDS_NULL(n))
      return def;
    if (!JSON_NODE_HOLDS_VALUE(n) || (json_node_get_value_type(n) != G_TYPE_DOUBLE &&
                                      json_node_get_value_type(n) != G_TYPE_INT64)) {
      fail(name, "expected a number");
      return def;
    }
    return json_node_get_double(n);
  }

  gint64 integer(JsonObject *o, const char *name, gint64 def = 0) {
    JsonNode *n = member(o, name);
    if (!n || JSON_NODE_HOLDS_NULL(n))
      return def;
    if (!JSON_NODE_HOLDS_VALUE(n) || json_node_get_value_type(n) != G_TYPE_INT64) {
      fail(name, "expected an integer");
      return def;
    }
    return json_node_get_int(n);
  }

  gboolean boolean(JsonObject *o, const char *name) {
    JsonNode *n = member(o, name);
    if (!n || JSON_NODE_HOLDS_NULL(n))
      return FALSE;
    if (!JSON_NODE_HOLDS_VALUE(n) || json_node_get_value_type(n) != G_TYPE_BOOLEAN) {
      fail(name, "expected true or false");
      return FALSE;
    }
    return json_node_get_boolean(n);
  }

  const char *string(JsonObject *o, const char *name) {
    JsonNode *n = member(o, name);
    if (!n || JSON_NODE_HOLDS_NULL(n))
      return NULL;
    if (!JSON_NODE_HOLDS_VALUE(n) || json_node_get_value_type(n) != G_TYPE_STRING) {
      fail(name, "expected a string");
      return NULL;
    }
    return json_node_get_string(n);
  }

  JsonObject *object(JsonObject *o, const char *name) {
    JsonNode *n = member(o, name);
    if (!n || JSON_NODE_HOLDS_NULL(n))
      return NULL;
    if (!JSON_NODE_HOLDS_OBJECT(n)) {
      fail(name, "expected an object");
      return NULL;
    }
    return json_node_get_object(n);
  }

  JsonArray *array(JsonObject *o, const char *name) {
    JsonNode *n = member(o, name);
    if (!n || JSON_NODE_HOLDS_NULL(n))
      return NULL;
    if (!JSON_NODE_HOLDS_ARRAY(n)) {
      fail(name, "expected an array");
      return NULL;
    }
    return json_node_get_array(n);
  }

  static double elem(JsonArray *a, guint i) {
    JsonNode *n = json_array_get_element(a, i);
    if (JSON_NODE_HOLDS_VALUE(n) && (json_node_get_value_type(n) == G_TYPE_DOUBLE ||
                                     json_node_get_value_type(n) == G_TYPE_INT64))
      return json_node_get_double(n);
    return NAN;
  }

  /* Fixed-length number array; returns FALSE when absent/null. */
  bool vec(JsonObject *o, const char *name, double *out, guint n) {
    JsonArray *a = array(o, name);
    if (!a)
      return false;
    if (json_array_get_length(a) != n)
      return fail(name, "wrong number of values");
    for (guint i = 0; i < n; ++i)
      out[i] = elem(a, i);
    return true;
  }

  /* Array of [x, y(, z)] points; returns a g_malloc'ed array or NULL, sets *n. */
  double *points(JsonObject *o, const char *name, guint dim, guint *n) {
    JsonArray *a = array(o, name);
    if (!a)
      return NULL;
    *n = json_array_get_length(a);
    double *out = g_new0(double, MAX(1u, *n * dim));
    for (guint i = 0; i < *n; ++i) {
      JsonNode *p = json_array_get_element(a, i);
      if (!JSON_NODE_HOLDS_ARRAY(p) || json_array_get_length(json_node_get_array(p)) != dim) {
        fail(name, "expected an array of points");
        g_free(out);
        return NULL;
      }
      for (guint k = 0; k < dim; ++k)
        out[i * dim + k] = elem(json_node_get_array(p), k);
    }
    return out;
  }

  void camera(JsonObject *o, GstSfCameraModel *c) {
    memset(c, 0, sizeof(*c));
    JsonObject *co = object(o, "camera");
    if (!co)
      return;
    c->valid = TRUE;
    c->width = (gint)integer(co, "width");
    c->height = (gint)integer(co, "height");
    c->fx = num(co, "fx");
    c->fy = num(co, "fy");
    c->cx = num(co, "cx");
    c->cy = num(co, "cy");
    vec(co, "dist", c->dist, 5);
  }

  void ellipse(JsonNode *n, GstSfEllipse *e) {
    if (!JSON_NODE_HOLDS_OBJECT(n)) {
      fail("edges", "expected ellipse objects");
      return;
    }
    JsonObject *o = json_node_get_object(n);
    e->cx = num(o, "cx");
    e->cy = num(o, "cy");
    e->a = num(o, "a");
    e->b = num(o, "b");
    e->angle = num(o, "angle");
  }
};

gboolean parse_detections(Reader &rd, JsonObject *o, GstBuffer *buffer) {
  GstSfDetectionMeta *m = gst_buffer_add_sf_detection_meta(buffer, (gint)rd.integer(o, "width"),
                                                           (gint)rd.integer(o, "height"));
  m->version = (guint)rd.integer(o, "version", GST_SF_META_VERSION);
  gst_sf_detection_meta_set_frame(m, rd.string(o, "frame"));
  rd.camera(o, &m->camera);

  if (JsonArray *rings = rd.array(o, "rings")) {
    for (guint i = 0; i < json_array_get_length(rings) && rd.ok; ++i) {
      JsonNode *rn = json_array_get_element(rings, i);
      if (!JSON_NODE_HOLDS_OBJECT(rn))
        return rd.fail("rings", "expected ring objects");
      JsonObject *ro = json_node_get_object(rn);
      GstSfRing r;
      gst_sf_ring_init(&r);
      r.index = (gint)rd.integer(ro, "index", -1);
      r.track_id = (guint)rd.integer(ro, "track_id");
      if (JsonArray *edges = rd.array(ro, "edges")) {
        r.n_edges = MIN(json_array_get_length(edges), (guint)GST_SF_MAX_EDGES);
        for (guint k = 0; k < r.n_edges; ++k)
          rd.ellipse(json_array_get_element(edges, k), &r.edges[k]);
      }
      r.undistorted = rd.boolean(ro, "undistorted");
      r.fit_residual_px = rd.num(ro, "fit_residual_px");
      r.inlier_ratio = rd.num(ro, "inlier_ratio");
      r.arc_fraction = rd.num(ro, "arc_fraction");
      r.confidence = rd.num(ro, "confidence");
      r.has_pose = rd.vec(ro, "center", r.center, 3);
      rd.vec(ro, "normal", r.normal, 3);
      rd.vec(ro, "alt_center", r.alt_center, 3);
      rd.vec(ro, "alt_normal", r.alt_normal, 3);
      r.registered = rd.vec(ro, "center_target", r.center_target, 3);
      rd.vec(ro, "normal_target", r.normal_target, 3);
      r.has_covariance = rd.vec(ro, "center_cov", r.center_cov, 6);
      rd.vec(ro, "center_cov_target", r.center_cov_target, 6);
      gst_sf_detection_meta_add_ring(m, &r);
    }
  }

  if (JsonArray *arms = rd.array(o, "arms")) {
    for (guint i = 0; i < json_array_get_length(arms) && rd.ok; ++i) {
      JsonNode *an = json_array_get_element(arms, i);
      if (!JSON_NODE_HOLDS_OBJECT(an))
        return rd.fail("arms", "expected arm objects");
      JsonObject *ao = json_node_get_object(an);
      GstSfArm a;
      memset(&a, 0, sizeof(a));
      if (JsonObject *p = rd.object(ao, "patches")) {
        a.patch_width = rd.num(p, "width", 0);
        a.patch_height = rd.num(p, "height", 0);
        a.stride_x = rd.num(p, "stride_x", 0);
        a.stride_y = rd.num(p, "stride_y", 0);
        a.origin_x = rd.num(p, "origin_x", 0);
        a.origin_y = rd.num(p, "origin_y", 0);
        a.grid_cols = (guint)rd.integer(p, "cols");
        a.grid_rows = (guint)rd.integer(p, "rows");
        if (JsonArray *s = rd.array(p, "scores")) {
          if (json_array_get_length(s) != a.grid_cols * a.grid_rows)
            return rd.fail("scores", "length is not cols x rows");
          a.scores = g_new(gfloat, MAX(1u, a.grid_cols * a.grid_rows));
          for (guint k = 0; k < a.grid_cols * a.grid_rows; ++k)
            a.scores[k] = (gfloat)Reader::elem(s, k);
        }
      }
      guint n2 = 0, n3 = 0, nt = 0;
      a.centerline = rd.points(ao, "centerline", 2, &n2);
      a.n_points = n2;
      if (JsonArray *d = rd.array(ao, "diameter_px")) {
        if (json_array_get_length(d) != a.n_points) {
          rd.fail("diameter_px", "length differs from the centre line");
        } else {
          a.diameter_px = g_new(gdouble, MAX(1u, a.n_points));
          for (guint k = 0; k < a.n_points; ++k)
            a.diameter_px[k] = Reader::elem(d, k);
        }
      }
      a.centerline_3d = rd.points(ao, "centerline_3d", 3, &n3);
      a.has_3d = a.centerline_3d != NULL;
      if (a.has_3d && n3 != a.n_points)
        rd.fail("centerline_3d", "length differs from the centre line");
      a.distance_mm = rd.num(ao, "distance_mm");
      a.confidence = rd.num(ao, "confidence");
      a.plausibility = rd.num(ao, "plausibility", -1);
      a.centerline_target = rd.points(ao, "centerline_target", 3, &nt);
      a.registered = a.centerline_target != NULL;
      if (a.registered && nt != a.n_points)
        rd.fail("centerline_target", "length differs from the centre line");
      if (rd.ok)
        gst_sf_detection_meta_add_arm(m, &a);
      g_free(a.scores);
      g_free(a.centerline);
      g_free(a.diameter_px);
      g_free(a.centerline_3d);
      g_free(a.centerline_target);
    }
  }

  if (JsonObject *ro = rd.object(o, "registration")) {
    GstSfRegistrationStatus st = GST_SF_REGISTRATION_NONE;
    const char *sts = rd.string(ro, "status");
    if (sts && !gst_sf_registration_status_from_string(sts, &st))
      return rd.fail("status", "unknown registration status");
    double T[16];
    const bool hasT = rd.vec(ro, "transform", T, 16);
    const gint64 stamp = rd.integer(ro, "stamp", -1);
    gst_sf_detection_meta_set_registration(
        m, st, rd.string(ro, "reason"), rd.string(ro, "target_frame"), hasT ? T : NULL,
        stamp < 0 ? GST_CLOCK_TIME_NONE : (GstClockTime)stamp, rd.integer(ro, "age_ns", -1));
  }
  return rd.ok;
}

gboolean parse_truth(Reader &rd, JsonObject *o, GstBuffer *buffer) {
  GstSfTruthMeta *m = gst_buffer_add_sf_truth_meta(buffer, (gint)rd.integer(o, "width"),
                                                   (gint)rd.integer(o, "height"));
  m->frame_number = (guint64)rd.integer(o, "frame_number");
  rd.camera(o, &m->camera);
  m->arm_in_view = rd.boolean(o, "arm_in_view");
  m->arm_diameter_mm = rd.num(o, "arm_diameter_mm");
  m->arm_pixel_count = (guint64)rd.integer(o, "arm_pixel_count");
  guint n3 = 0, n2 = 0;
  double *bb = rd.points(o, "backbone", 3, &n3);
  double *bpx = rd.points(o, "backbone_px", 2, &n2);
  if (bb && bpx && n2 != n3)
    rd.fail("backbone_px", "length differs from the backbone");
  gst_sf_truth_meta_set_backbone(m, n3, bb, bpx);
  g_free(bb);
  g_free(bpx);
  if (JsonArray *rings = rd.array(o, "rings")) {
    for (guint i = 0; i < json_array_get_length(rings) && rd.ok; ++i) {
      JsonNode *rn = json_array_get_element(rings, i);
      if (!JSON_NODE_HOLDS_OBJECT(rn))
        return rd.fail("rings", "expected ring objects");
      JsonObject *ro = json_node_get_object(rn);
      GstSfTruthRing r;
      memset(&r, 0, sizeof(r));
      r.index = (gint)rd.integer(ro, "index");
      rd.vec(ro, "center", r.center, 3);
      rd.vec(ro, "normal", r.normal, 3);
      if (JsonArray *edges = rd.array(ro, "edges"))
        for (guint k = 0; k < MIN(json_array_get_length(edges), (guint)GST_SF_MAX_EDGES); ++k)
          rd.ellipse(json_array_get_element(edges, k), &r.edges[k]);
      rd.vec(ro, "projected_center", r.projected_center, 2);
      r.visible_fraction = rd.num(ro, "visible_fraction");
      r.in_view = rd.boolean(ro, "in_view");
      gst_sf_truth_meta_add_ring(m, &r);
    }
  }
  if (JsonArray *cs = rd.array(o, "connectors")) {
    for (guint i = 0; i < json_array_get_length(cs) && rd.ok; ++i) {
      JsonNode *cn = json_array_get_element(cs, i);
      if (!JSON_NODE_HOLDS_OBJECT(cn))
        return rd.fail("connectors", "expected connector objects");
      JsonObject *co = json_node_get_object(cn);
      GstSfTruthConnector c;
      memset(&c, 0, sizeof(c));
      c.index = (gint)rd.integer(co, "index");
      rd.vec(co, "commanded", c.commanded, 3);
      rd.vec(co, "actual", c.actual, 3);
      rd.vec(co, "commanded_normal", c.commanded_normal, 3);
      rd.vec(co, "actual_normal", c.actual_normal, 3);
      gst_sf_truth_meta_add_connector(m, &c);
    }
  }
  rd.vec(o, "camera_pose", m->camera_pose, 16);
  m->exposure = rd.num(o, "exposure", 1.0);
  m->exposure_long = rd.boolean(o, "exposure_long");
  m->perturbation_mm = rd.num(o, "perturbation_mm", 0.0);
  return rd.ok;
}

/* Coordinates of a buffer with a GstVideoCropMeta refer to the uncropped frame (an in-place
 * videocrop adds the crop meta instead of copying pixels): shift them into the cropped frame. */
const GstSfDetectionMeta *cropped_detections(GstBuffer *buffer, GstBuffer **tmp) {
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(buffer);
  GstVideoCropMeta *crop = gst_buffer_get_video_crop_meta(buffer);
  *tmp = NULL;
  if (!m || !crop ||
      (crop->x == 0 && crop->y == 0 && (gint)crop->width == m->width &&
       (gint)crop->height == m->height))
    return m;
  *tmp = gst_buffer_new();
  GstMetaTransformCopy copy = {FALSE, 0, (gsize)-1};
  m->meta.info->transform_func(*tmp, (GstMeta *)m, buffer, _gst_meta_transform_copy, &copy);
  GstSfDetectionMeta *c = gst_buffer_get_sf_detection_meta(*tmp);
  if (!c)
    return m;
  SfPixelMap map = {1.0, 1.0, -(gdouble)crop->x, -(gdouble)crop->y};
  for (guint i = 0; i < c->rings->len; ++i) {
    GstSfRing *r = &g_array_index(c->rings, GstSfRing, i);
    for (guint k = 0; k < r->n_edges; ++k)
      sf_map_ellipse(&map, &r->edges[k]);
  }
  for (guint i = 0; i < c->arms->len; ++i) {
    GstSfArm *a = &g_array_index(c->arms, GstSfArm, i);
    sf_map_point(&map, &a->origin_x, &a->origin_y);
    for (guint k = 0; k < a->n_points && a->centerline; ++k)
      sf_map_point(&map, &a->centerline[2 * k], &a->centerline[2 * k + 1]);
  }
  sf_map_camera(&map, &c->camera, (gint)crop->width, (gint)crop->height);
  c->width = (gint)crop->width;
  c->height = (gint)crop->height;
  return c;
}

} // namespace

gchar *gst_sf_detection_meta_to_json(const GstSfDetectionMeta *meta) {
  g_return_val_if_fail(meta != NULL, NULL);
  JsonBuilder *b = json_builder_new();
  build_detections(b, meta);
  gchar *s = builder_to_string(b);
  g_object_unref(b);
  return s;
}

gchar *gst_sf_truth_meta_to_json(const GstSfTruthMeta *meta) {
  g_return_val_if_fail(meta != NULL, NULL);
  JsonBuilder *b = json_builder_new();
  build_truth(b, meta);
  gchar *s = builder_to_string(b);
  g_object_unref(b);
  return s;
}

gchar *gst_sf_buffer_to_json(GstBuffer *buffer, gint64 frame_number, GstClockTime running_time) {
  g_return_val_if_fail(GST_IS_BUFFER(buffer), NULL);
  GstBuffer *tmp = NULL;
  const GstSfDetectionMeta *det = cropped_detections(buffer, &tmp);
  const GstSfTruthMeta *truth = gst_buffer_get_sf_truth_meta(buffer);
  JsonBuilder *b = json_builder_new();
  json_builder_begin_object(b);
  add_int(b, "schema_version", GST_SF_JSON_SCHEMA_VERSION);
  json_builder_set_member_name(b, "frame");
  if (frame_number >= 0)
    json_builder_add_int_value(b, frame_number);
  else
    json_builder_add_null_value(b);
  add_time(b, "pts", GST_BUFFER_PTS(buffer));
  add_time(b, "duration", GST_BUFFER_DURATION(buffer));
  add_time(b, "running_time", running_time);
  json_builder_set_member_name(b, "detections");
  if (det)
    build_detections(b, det);
  else
    json_builder_add_null_value(b);
  if (truth) {
    json_builder_set_member_name(b, "truth");
    build_truth(b, truth);
  }
  json_builder_end_object(b);
  gchar *s = builder_to_string(b);
  g_object_unref(b);
  if (tmp)
    gst_buffer_unref(tmp);
  return s;
}

gboolean gst_sf_buffer_add_meta_from_json(GstBuffer *buffer, const gchar *json, GError **error) {
  g_return_val_if_fail(GST_IS_BUFFER(buffer) && json, FALSE);
  JsonParser *parser = json_parser_new();
  if (!json_parser_load_from_data(parser, json, -1, error)) {
    g_object_unref(parser);
    return FALSE;
  }
  Reader rd{error};
  JsonNode *root = json_parser_get_root(parser);
  if (!root || !JSON_NODE_HOLDS_OBJECT(root)) {
    g_object_unref(parser);
    g_set_error(error, GST_SF_JSON_ERROR, GST_SF_JSON_ERROR_INVALID,
                "a frame must be a JSON object");
    return FALSE;
  }
  JsonObject *o = json_node_get_object(root);
  const gint64 version = rd.integer(o, "schema_version", -1);
  if (rd.ok && version != GST_SF_JSON_SCHEMA_VERSION)
    rd.fail("schema_version", "unsupported schema version");
  if (rd.ok && !json_object_has_member(o, "detections"))
    rd.fail("detections", "missing");
  if (rd.ok) {
    if (JsonObject *d = rd.object(o, "detections"))
      parse_detections(rd, d, buffer);
  }
  if (rd.ok) {
    if (JsonObject *t = rd.object(o, "truth"))
      parse_truth(rd, t, buffer);
  }
  if (rd.ok) {
    const gint64 pts = rd.integer(o, "pts", -1);
    if (pts >= 0)
      GST_BUFFER_PTS(buffer) = (GstClockTime)pts;
  }
  g_object_unref(parser);
  return rd.ok;
}

guint gst_sf_buffer_get_n_rings(GstBuffer *buffer) {
  return gst_sf_detection_meta_get_n_rings(gst_buffer_get_sf_detection_meta(buffer));
}

gboolean gst_sf_buffer_get_ring_center(GstBuffer *buffer, guint i, gboolean registered, gdouble *x,
                                       gdouble *y, gdouble *z) {
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(buffer);
  if (!m || i >= m->rings->len)
    return FALSE;
  const GstSfRing *r = &g_array_index(m->rings, GstSfRing, i);
  const double *c = registered ? r->center_target : r->center;
  if (registered ? !r->registered : !r->has_pose)
    return FALSE;
  *x = c[0];
  *y = c[1];
  *z = c[2];
  return TRUE;
}

gboolean gst_sf_buffer_get_arm_distance(GstBuffer *buffer, gdouble *distance_mm) {
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(buffer);
  if (!m || m->arms->len == 0)
    return FALSE;
  const GstSfArm *a = &g_array_index(m->arms, GstSfArm, 0);
  if (!a->has_3d)
    return FALSE;
  *distance_mm = a->distance_mm;
  return TRUE;
}

const gchar *gst_sf_buffer_get_registration_status(GstBuffer *buffer) {
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(buffer);
  return gst_sf_registration_status_to_string(m ? m->registration.status
                                                : GST_SF_REGISTRATION_NONE);
}
