/* gst-stiffflop: JSON form of the metadata (public C API, version 1.0)
 *
 * One JSON object per frame, schema in docs/metadata.md. These functions are introspectable so
 * that Python (PyGObject, namespace StiffFlop) can read detections without the C structs.
 */
#pragma once

#include <gst/stiffflop/sf-detection-meta.h>
#include <gst/stiffflop/sf-truth-meta.h>

G_BEGIN_DECLS

#define GST_SF_JSON_SCHEMA_VERSION 1

/**
 * gst_sf_buffer_to_json:
 * @buffer: a buffer
 * @frame_number: frame counter to write (or -1 to omit)
 * @running_time: running time of the buffer (ns) or GST_CLOCK_TIME_NONE
 *
 * Serialises the detection meta and, when present, the truth meta of @buffer into one compact
 * JSON object (no newline).
 *
 * Returns: (transfer full): the JSON text
 */
gchar *gst_sf_buffer_to_json(GstBuffer *buffer, gint64 frame_number, GstClockTime running_time);

/**
 * gst_sf_detection_meta_to_json:
 * @meta: a detection meta
 *
 * Returns: (transfer full): the "detections" object of the frame JSON
 */
gchar *gst_sf_detection_meta_to_json(const GstSfDetectionMeta *meta);

/**
 * gst_sf_truth_meta_to_json:
 * @meta: a truth meta
 *
 * Returns: (transfer full): the "truth" object of the frame JSON
 */
gchar *gst_sf_truth_meta_to_json(const GstSfTruthMeta *meta);

/**
 * gst_sf_buffer_add_meta_from_json:
 * @buffer: a writable buffer
 * @json: one frame object as written by gst_sf_buffer_to_json()
 * @error: return location for a #GError
 *
 * Parses @json and adds the detection meta (and the truth meta, when the object has one) to the
 * buffer; the inverse of gst_sf_buffer_to_json(). Masks and diffuse images are not in JSON.
 *
 * Returns: %TRUE on success
 */
gboolean gst_sf_buffer_add_meta_from_json(GstBuffer *buffer, const gchar *json, GError **error);

/**
 * gst_sf_buffer_get_n_rings:
 * @buffer: a buffer
 *
 * Returns: the number of detected rings on @buffer (0 without meta)
 */
guint gst_sf_buffer_get_n_rings(GstBuffer *buffer);

/**
 * gst_sf_buffer_get_ring_center:
 * @buffer: a buffer
 * @i: ring entry number
 * @registered: %TRUE for the position in the registration's target frame
 * @x: (out): x (mm)
 * @y: (out): y (mm)
 * @z: (out): z (mm)
 *
 * Returns: %TRUE when entry @i exists and has that position
 */
gboolean gst_sf_buffer_get_ring_center(GstBuffer *buffer, guint i, gboolean registered, gdouble *x,
                                       gdouble *y, gdouble *z);

/**
 * gst_sf_buffer_get_arm_distance:
 * @buffer: a buffer
 * @distance_mm: (out): distance of the first arm from the camera (mm)
 *
 * Returns: %TRUE when the buffer has an arm with a distance estimate
 */
gboolean gst_sf_buffer_get_arm_distance(GstBuffer *buffer, gdouble *distance_mm);

/**
 * gst_sf_buffer_get_registration_status:
 * @buffer: a buffer
 *
 * Returns: (transfer none): "none", "ok", "no-tracker-data", "stale", ... ("none" without meta)
 */
const gchar *gst_sf_buffer_get_registration_status(GstBuffer *buffer);

/**
 * GstSfJsonError:
 * @GST_SF_JSON_ERROR_INVALID: the text is not a valid frame object of the schema
 */
typedef enum {
  GST_SF_JSON_ERROR_INVALID,
} GstSfJsonError;

#define GST_SF_JSON_ERROR (gst_sf_json_error_quark())
GQuark gst_sf_json_error_quark(void);

G_END_DECLS
