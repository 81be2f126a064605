/* gst-stiffflop: the "stiffflop-deviation" bus message of deviationsink (public C API).
 *
 * deviationsink posts one element message per processed buffer (or per `interval`) whose
 * structure is named "stiffflop-deviation" and holds, in this order:
 *
 *   timestamp              guint64  PTS of the buffer (ns)
 *   stream-time            guint64  its stream time (ns)
 *   running-time           guint64  its running time (ns)
 *   duration               guint64  the time the message covers (ns)
 *   level                  gdouble  warning level 0..1, or -1 when the status is unknown
 *   status                 gchararray "ok", "warning", "alarm" or "unknown"
 *   reason                 gchararray why unknown, or notes (empty when none)
 *   max-deviation-mm       gdouble  worst connector position deviation (mm), -1 if unknown
 *   max-angle-deg          gdouble  worst normal deviation (degrees), -1 if unknown
 *   smoothed-deviation-mm  gdouble  the smoothed worst deviation the level is computed from
 *                          (each less uncertainty-margin x sigma-mm where the detector gave one)
 *   worst-connector        gint     index of the worst connector, -1 if unknown
 *   capture-time           guint64  the capture time the model was evaluated at (ns)
 *   connector-index        GstValueArray of gint, one per compared connector
 *   deviation-mm           GstValueArray of gdouble, same order
 *   angle-deg              GstValueArray of gdouble (-1: no orientation on one side)
 *   detected               GstValueArray of gdouble, x y z per connector (mm, target frame)
 *   commanded              GstValueArray of gdouble, x y z per connector (mm, target frame)
 *   sigma-mm               GstValueArray of gdouble: the detector's standard deviation of the
 *                          detected centre along the deviation (mm), -1 when it gave none
 *   backbone-points        guint    registered ring centres the backbone spline runs through
 *   centerline-rms-mm      gdouble  RMS distance of the arm centre line to that spline, or -1
 *   centerline-max-mm      gdouble  its maximum, or -1
 */
#pragma once

#include <gst/gst.h>

G_BEGIN_DECLS

#define GST_SF_DEVIATION_MESSAGE_NAME "stiffflop-deviation"

/**
 * GstSfDeviationStatus:
 * @GST_SF_DEVIATION_UNKNOWN: nothing to compare (missing or stale tracker, model or detections)
 * @GST_SF_DEVIATION_OK: every compared connector within the acceptable deviation
 * @GST_SF_DEVIATION_WARNING: between acceptable and unacceptable
 * @GST_SF_DEVIATION_ALARM: at or beyond the unacceptable deviation
 */
typedef enum {
  GST_SF_DEVIATION_UNKNOWN = 0,
  GST_SF_DEVIATION_OK,
  GST_SF_DEVIATION_WARNING,
  GST_SF_DEVIATION_ALARM,
} GstSfDeviationStatus;

/**
 * GstSfConnectorDeviation:
 * @index: connector index (0 = base ring)
 * @deviation_mm: distance between detected and commanded centre (mm)
 * @angle_deg: angle between detected ring normal and commanded backbone tangent, or -1
 * @detected: detected centre (mm, target frame)
 * @commanded: commanded centre (mm, target frame)
 * @sigma_mm: the detector's standard deviation of @detected along the deviation (mm), or -1
 */
typedef struct {
  gint index;
  gdouble deviation_mm;
  gdouble angle_deg;
  gdouble detected[3];
  gdouble commanded[3];
  gdouble sigma_mm;
} GstSfConnectorDeviation;

/**
 * GstSfDeviation:
 * @connectors: (array length=n_connectors): per compared connector
 *
 * The parsed content of one "stiffflop-deviation" message (see the field list above).
 * Initialise with gst_sf_deviation_init(), release with gst_sf_deviation_clear().
 */
typedef struct {
  GstClockTime timestamp;
  GstClockTime stream_time;
  GstClockTime running_time;
  GstClockTime duration;
  gdouble level;
  GstSfDeviationStatus status;
  gchar *reason;
  gdouble max_deviation_mm;
  gdouble max_angle_deg;
  gdouble smoothed_deviation_mm;
  gint worst_connector;
  GstClockTime capture_time;
  guint n_connectors;
  GstSfConnectorDeviation *connectors;
  guint backbone_points;
  gdouble centerline_rms_mm;
  gdouble centerline_max_mm;
  /*< private >*/
  gpointer _sf_reserved[4];
} GstSfDeviation;

/* Sets every field to "unknown" (level -1, no connectors). */
void gst_sf_deviation_init(GstSfDeviation *dev);
/* Frees the reason and the connector array and re-initialises. */
void gst_sf_deviation_clear(GstSfDeviation *dev);
/* Builds the message structure (fields in the documented order). Returns a new structure. */
GstStructure *gst_sf_deviation_to_structure(const GstSfDeviation *dev);
/* Parses a structure built by gst_sf_deviation_to_structure(); FALSE when it is not a
 * "stiffflop-deviation" structure or a field has the wrong type (dev is then cleared). */
gboolean gst_sf_deviation_from_structure(const GstStructure *structure, GstSfDeviation *dev);
/* Convenience for bus handlers: FALSE for any other message. */
gboolean gst_sf_deviation_message_parse(GstMessage *message, GstSfDeviation *dev);

const gchar *gst_sf_deviation_status_to_string(GstSfDeviationStatus status);
gboolean gst_sf_deviation_status_from_string(const gchar *str, GstSfDeviationStatus *status);

G_END_DECLS
