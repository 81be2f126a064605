/* gst-stiffflop: build / parse helpers of the "stiffflop-deviation" bus message. */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <gst/stiffflop/sf-deviation-message.h>

#include <cstring>

static const char *const deviation_status_names[] = {"unknown", "ok", "warning", "alarm"};

const gchar *gst_sf_deviation_status_to_string(GstSfDeviationStatus status) {
  if ((guint)status < G_N_ELEMENTS(deviation_status_names))
    return deviation_status_names[status];
  return "unknown";
}

gboolean gst_sf_deviation_status_from_string(const gchar *str, GstSfDeviationStatus *status) {
  for (guint i = 0; str && i < G_N_ELEMENTS(deviation_status_names); ++i)
    if (g_str_equal(str, deviation_status_names[i])) {
      *status = (GstSfDeviationStatus)i;
      return TRUE;
    }
  return FALSE;
}

void gst_sf_deviation_init(GstSfDeviation *dev) {
  g_return_if_fail(dev != NULL);
  memset(dev, 0, sizeof(*dev));
  dev->timestamp = dev->stream_time = dev->running_time = dev->capture_time = GST_CLOCK_TIME_NONE;
  dev->duration = GST_CLOCK_TIME_NONE;
  dev->level = -1;
  dev->status = GST_SF_DEVIATION_UNKNOWN;
  dev->max_deviation_mm = dev->max_angle_deg = dev->smoothed_deviation_mm = -1;
  dev->worst_connector = -1;
  dev->centerline_rms_mm = dev->centerline_max_mm = -1;
}

void gst_sf_deviation_clear(GstSfDeviation *dev) {
  g_return_if_fail(dev != NULL);
  g_free(dev->reason);
  g_free(dev->connectors);
  gst_sf_deviation_init(dev);
}

static void take_array(GstStructure *s, const char *name, GValue *arr) {
  gst_structure_take_value(s, name, arr);
}

static void append_double(GValue *arr, double v) {
  GValue x = G_VALUE_INIT;
  g_value_init(&x, G_TYPE_DOUBLE);
  g_value_set_double(&x, v);
  gst_value_array_append_and_take_value(arr, &x);
}

GstStructure *gst_sf_deviation_to_structure(const GstSfDeviation *d) {
  g_return_val_if_fail(d != NULL, NULL);
  GstStructure *s = gst_structure_new(
      GST_SF_DEVIATION_MESSAGE_NAME, "timestamp", G_TYPE_UINT64, (guint64)d->timestamp,
      "stream-time", G_TYPE_UINT64, (guint64)d->stream_time, "running-time", G_TYPE_UINT64,
      (guint64)d->running_time, "duration", G_TYPE_UINT64, (guint64)d->duration, "level",
      G_TYPE_DOUBLE, d->level, "status", G_TYPE_STRING,
      gst_sf_deviation_status_to_string(d->status), "reason", G_TYPE_STRING,
      d->reason ? d->reason : "", "max-deviation-mm", G_TYPE_DOUBLE, d->max_deviation_mm,
      "max-angle-deg", G_TYPE_DOUBLE, d->max_angle_deg, "smoothed-deviation-mm", G_TYPE_DOUBLE,
      d->smoothed_deviation_mm, "worst-connector", G_TYPE_INT, d->worst_connector, "capture-time",
      G_TYPE_UINT64, (guint64)d->capture_time, NULL);
  GValue idx = G_VALUE_INIT, dev = G_VALUE_INIT, ang = G_VALUE_INIT, det = G_VALUE_INIT,
         com = G_VALUE_INIT, sig = G_VALUE_INIT;
  g_value_init(&sig, GST_TYPE_ARRAY);
  g_value_init(&idx, GST_TYPE_ARRAY);
  g_value_init(&dev, GST_TYPE_ARRAY);
  g_value_init(&ang, GST_TYPE_ARRAY);
  g_value_init(&det, GST_TYPE_ARRAY);
  g_value_init(&com, GST_TYPE_ARRAY);
  for (guint i = 0; i < d->n_connectors; ++i) {
    const GstSfConnectorDeviation *c = &d->connectors[i];
    GValue x = G_VALUE_INIT;
    g_value_init(&x, G_TYPE_INT);
    g_value_set_int(&x, c->index);
    gst_value_array_append_and_take_value(&idx, &x);
    append_double(&dev, c->deviation_mm);
    append_double(&ang, c->angle_deg);
    append_double(&sig, c->sigma_mm);
    for (int k = 0; k < 3; ++k) {
      append_double(&det, c->detected[k]);
      append_double(&com, c->commanded[k]);
    }
  }
  take_array(s, "connector-index", &idx);
  take_array(s, "deviation-mm", &dev);
  take_array(s, "angle-deg", &ang);
  take_array(s, "detected", &det);
  take_array(s, "commanded", &com);
  take_array(s, "sigma-mm", &sig);
  gst_structure_set(s, "backbone-points", G_TYPE_UINT, d->backbone_points, "centerline-rms-mm",
                    G_TYPE_DOUBLE, d->centerline_rms_mm, "centerline-max-mm", G_TYPE_DOUBLE,
                    d->centerline_max_mm, NULL);
  return s;
}

static const GValue *array_field(const GstStructure *s, const char *name, guint expect,
                                 GType elem) {
  const GValue *v = gst_structure_get_value(s, name);
  if (!v || !GST_VALUE_HOLDS_ARRAY(v) || gst_value_array_get_size(v) != expect)
    return NULL;
  for (guint i = 0; i < expect; ++i)
    if (!G_VALUE_HOLDS(gst_value_array_get_value(v, i), elem))
      return NULL;
  return v;
}

gboolean gst_sf_deviation_from_structure(const GstStructure *s, GstSfDeviation *d) {
  g_return_val_if_fail(s != NULL && d != NULL, FALSE);
  gst_sf_deviation_init(d);
  if (!gst_structure_has_name(s, GST_SF_DEVIATION_MESSAGE_NAME))
    return FALSE;
  guint64 ts, st, rt, dur, ct;
  const gchar *status = gst_structure_get_string(s, "status");
  const gchar *reason = gst_structure_get_string(s, "reason");
  if (!gst_structure_get_uint64(s, "timestamp", &ts) ||
      !gst_structure_get_uint64(s, "stream-time", &st) ||
      !gst_structure_get_uint64(s, "running-time", &rt) ||
      !gst_structure_get_uint64(s, "duration", &dur) ||
      !gst_structure_get_uint64(s, "capture-time", &ct) ||
      !gst_structure_get_double(s, "level", &d->level) || !status ||
      !gst_sf_deviation_status_from_string(status, &d->status) ||
      !gst_structure_get_double(s, "max-deviation-mm", &d->max_deviation_mm) ||
      !gst_structure_get_double(s, "max-angle-deg", &d->max_angle_deg) ||
      !gst_structure_get_double(s, "smoothed-deviation-mm", &d->smoothed_deviation_mm) ||
      !gst_structure_get_int(s, "worst-connector", &d->worst_connector) ||
      !gst_structure_get_uint(s, "backbone-points", &d->backbone_points) ||
      !gst_structure_get_double(s, "centerline-rms-mm", &d->centerline_rms_mm) ||
      !gst_structure_get_double(s, "centerline-max-mm", &d->centerline_max_mm)) {
    gst_sf_deviation_clear(d);
    return FALSE;
  }
  d->timestamp = ts;
  d->stream_time = st;
  d->running_time = rt;
  d->duration = dur;
  d->capture_time = ct;
  const GValue *idx = gst_structure_get_value(s, "connector-index");
  const guint n = idx && GST_VALUE_HOLDS_ARRAY(idx) ? gst_value_array_get_size(idx) : 0;
  const GValue *ia = array_field(s, "connector-index", n, G_TYPE_INT);
  const GValue *da = array_field(s, "deviation-mm", n, G_TYPE_DOUBLE);
  const GValue *aa = array_field(s, "angle-deg", n, G_TYPE_DOUBLE);
  const GValue *dt = array_field(s, "detected", 3 * n, G_TYPE_DOUBLE);
  const GValue *cm = array_field(s, "commanded", 3 * n, G_TYPE_DOUBLE);
  /* optional: messages of earlier versions have no sigma-mm */
  const GValue *sg =
      gst_structure_has_field(s, "sigma-mm") ? array_field(s, "sigma-mm", n, G_TYPE_DOUBLE) : NULL;
  if (!ia || !da || !aa || !dt || !cm || (gst_structure_has_field(s, "sigma-mm") && !sg)) {
    gst_sf_deviation_clear(d);
    return FALSE;
  }
  d->reason = g_strdup(reason ? reason : "");
  d->n_connectors = n;
  d->connectors = n ? g_new0(GstSfConnectorDeviation, n) : NULL;
  for (guint i = 0; i < n; ++i) {
    GstSfConnectorDeviation *c = &d->connectors[i];
    c->index = g_value_get_int(gst_value_array_get_value(ia, i));
    c->deviation_mm = g_value_get_double(gst_value_array_get_value(da, i));
    c->angle_deg = g_value_get_double(gst_value_array_get_value(aa, i));
    c->sigma_mm = sg ? g_value_get_double(gst_value_array_get_value(sg, i)) : -1;
    for (int k = 0; k < 3; ++k) {
      c->detected[k] = g_value_get_double(gst_value_array_get_value(dt, 3 * i + k));
      c->commanded[k] = g_value_get_double(gst_value_array_get_value(cm, 3 * i + k));
    }
  }
  return TRUE;
}

gboolean gst_sf_deviation_message_parse(GstMessage *message, GstSfDeviation *dev) {
  g_return_val_if_fail(GST_IS_MESSAGE(message) && dev != NULL, FALSE);
  if (GST_MESSAGE_TYPE(message) != GST_MESSAGE_ELEMENT) {
    gst_sf_deviation_init(dev);
    return FALSE;
  }
  const GstStructure *s = gst_message_get_structure(message);
  if (!s) {
    gst_sf_deviation_init(dev);
    return FALSE;
  }
  return gst_sf_deviation_from_structure(s, dev);
}
