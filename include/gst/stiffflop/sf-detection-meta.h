/* gst-stiffflop: detection metadata (public C API, version 1.0)
 *
 * One GstSfDetectionMeta per buffer holds every detection that the analysis elements made on
 * that frame: ring markers (ringdetect), the arm (svmdetect) and the registration into a target
 * frame (framexform). Fields may grow at the end of each entry struct; the padding keeps the ABI.
 *
 * Conventions
 *  - Pixel coordinates refer to the buffer the meta is attached to (x right, y down, origin at the
 *    top-left corner of the top-left pixel, so the centre of pixel (0,0) is (0.5,0.5)).
 *    The meta's transform rescales them through videoscale and shifts them through videocrop.
 *  - Metric quantities are millimetres, expressed in the frame named by `frame` (the camera
 *    frame "camera": x right, y down, z along the optical axis, as OpenCV).
 *  - Angles are degrees.
 *  - Registered quantities (`*_target`) are in the frame named by the registration entry.
 */
#pragma once

#include <gst/gst.h>
#include <gst/video/video.h>

G_BEGIN_DECLS

#define GST_SF_META_VERSION 1
#define GST_SF_MAX_EDGES 2

/**
 * GstSfCameraModel:
 * @valid: %TRUE when the intrinsics below are known (a calibration was given)
 * @width: image width the intrinsics refer to (px)
 * @height: image height the intrinsics refer to (px)
 * @fx: focal length along x (px)
 * @fy: focal length along y (px)
 * @cx: principal point x (px)
 * @cy: principal point y (px)
 * @dist: OpenCV distortion coefficients k1 k2 p1 p2 k3 (the model of cv::undistortPoints)
 *
 * Pinhole intrinsics that the pixel and metric numbers of a meta refer to.
 */
typedef struct {
  gboolean valid;
  gint width;
  gint height;
  gdouble fx, fy, cx, cy;
  gdouble dist[5];
} GstSfCameraModel;

/**
 * GstSfEllipse:
 * @cx: centre x (px)
 * @cy: centre y (px)
 * @a: major semi-axis (px)
 * @b: minor semi-axis (px), b <= a
 * @angle: angle of the major axis from +x towards +y (degrees, image coordinates)
 */
typedef struct {
  gdouble cx, cy;
  gdouble a, b;
  gdouble angle;
} GstSfEllipse;

/**
 * GstSfRing:
 * @index: position along the arm, 0 = base ring; -1 when not identified
 * @track_id: identity kept over frames by the detector (0 = none)
 * @n_edges: how many of @edges are valid (0..2): the two edges of the green band
 * @edges: the band's edge ellipses in pixels (undistorted coordinates if @undistorted)
 * @undistorted: %TRUE when @edges are in undistorted pixel coordinates
 * @fit_residual_px: RMS geometric distance of the inlier edge points to the fit (px)
 * @inlier_ratio: fraction of the arc's points that are inliers of the fit (0..1)
 * @arc_fraction: fraction of the circumference that was visible (0..1)
 * @confidence: detector confidence (0..1)
 * @has_pose: %TRUE when @center/@normal are valid (needs camera intrinsics)
 * @center: ring centre (mm, in the meta's frame, usually "camera")
 * @normal: unit normal of the ring plane, pointing from base to tip along the arm
 * @alt_center: centre of the second solution of the circle-pose ambiguity
 * @alt_normal: normal of the second solution
 * @registered: %TRUE when @center_target/@normal_target are valid
 * @center_target: ring centre in the registration's target frame (mm)
 * @normal_target: ring normal in the registration's target frame
 * @has_covariance: %TRUE when @center_cov is valid (set by the detector with @has_pose)
 * @center_cov: covariance of @center (mm^2, the meta's frame), the upper triangle
 *   xx, xy, xz, yy, yz, zz: the detector's first-order estimate of its own uncertainty
 * @center_cov_target: @center_cov rotated into the registration's target frame (mm^2, same
 *   order); valid when both @registered and @has_covariance
 */
typedef struct {
  gint index;
  guint track_id;
  guint n_edges;
  GstSfEllipse edges[GST_SF_MAX_EDGES];
  gboolean undistorted;
  gdouble fit_residual_px;
  gdouble inlier_ratio;
  gdouble arc_fraction;
  gdouble confidence;
  gboolean has_pose;
  gdouble center[3];
  gdouble normal[3];
  gdouble alt_center[3];
  gdouble alt_normal[3];
  gboolean registered;
  gdouble center_target[3];
  gdouble normal_target[3];
  gboolean has_covariance;
  gdouble center_cov[6];
  gdouble center_cov_target[6];
  /*< private >*/
  gpointer _sf_reserved[8];
} GstSfRing;

/**
 * GstSfArm:
 * @patch_width: patch width (px)
 * @patch_height: patch height (px)
 * @stride_x: horizontal distance between patch origins (px)
 * @stride_y: vertical distance between patch origins (px)
 * @origin_x: x of the top-left corner of patch (0,0) (px)
 * @origin_y: y of the top-left corner of patch (0,0) (px)
 * @grid_cols: patches per row
 * @grid_rows: patch rows
 * @scores: @grid_cols x @grid_rows classifier scores, row-major (> 0 means arm)
 * @n_points: number of centre-line samples
 * @centerline: 2 x @n_points doubles: x0 y0 x1 y1 ... (px)
 * @diameter_px: @n_points apparent diameters perpendicular to the centre line (px)
 * @has_3d: %TRUE when @centerline_3d and @distance_mm are valid
 * @centerline_3d: 3 x @n_points doubles (mm, the meta's frame)
 * @distance_mm: mean distance of the arm from the camera (mm)
 * @confidence: 0..1
 * @plausibility: agreement with the rings in the same meta: -1 unchecked, else 0..1
 * @registered: %TRUE when @centerline_target is valid
 * @centerline_target: 3 x @n_points doubles in the registration's target frame (mm)
 *
 * Arrays are owned by the meta: use gst_sf_detection_meta_set_arm() to fill them.
 */
typedef struct {
  gdouble patch_width, patch_height;
  gdouble stride_x, stride_y;
  gdouble origin_x, origin_y;
  guint grid_cols, grid_rows;
  gfloat *scores;
  guint n_points;
  gdouble *centerline;
  gdouble *diameter_px;
  gboolean has_3d;
  gdouble *centerline_3d;
  gdouble distance_mm;
  gdouble confidence;
  gdouble plausibility;
  gboolean registered;
  gdouble *centerline_target;
  /*< private >*/
  gpointer _sf_reserved[8];
} GstSfArm;

/**
 * GstSfRegistrationStatus:
 * @GST_SF_REGISTRATION_NONE: no registration was attempted (no framexform upstream)
 * @GST_SF_REGISTRATION_OK: the transform is valid for this frame
 * @GST_SF_REGISTRATION_NO_TRACKER_DATA: a moving link had no sample at all
 * @GST_SF_REGISTRATION_STALE: the newest sample of a moving link is older than the age limit
 * @GST_SF_REGISTRATION_OUT_OF_VOLUME: a locator is outside the tracker's measurement volume
 * @GST_SF_REGISTRATION_GAP: the frame time falls in a gap between samples larger than the limit
 * @GST_SF_REGISTRATION_FUTURE: the frame time is after the newest sample beyond the tolerance
 * @GST_SF_REGISTRATION_NO_POSE: the detections carry no 3-D pose to register (no calibration)
 * @GST_SF_REGISTRATION_ERROR: configuration or other error (see the reason)
 */
typedef enum {
  GST_SF_REGISTRATION_NONE = 0,
  GST_SF_REGISTRATION_OK,
  GST_SF_REGISTRATION_NO_TRACKER_DATA,
  GST_SF_REGISTRATION_STALE,
  GST_SF_REGISTRATION_OUT_OF_VOLUME,
  GST_SF_REGISTRATION_GAP,
  GST_SF_REGISTRATION_FUTURE,
  GST_SF_REGISTRATION_NO_POSE,
  GST_SF_REGISTRATION_ERROR,
} GstSfRegistrationStatus;

/**
 * GstSfRegistration:
 * @status: see #GstSfRegistrationStatus
 * @reason: (nullable): human-readable reason, owned by the meta
 * @target_frame: name of the target frame, e.g. "sf_base" (owned by the meta)
 * @transform: 4x4 row-major rigid transform mapping camera-frame points to the target frame (mm)
 * @stamp: capture time the transform was evaluated at (pipeline clock, ns)
 * @age: age of the oldest tracker sample used, relative to @stamp (ns), or -1
 */
typedef struct {
  GstSfRegistrationStatus status;
  gchar *reason;
  gchar *target_frame;
  gdouble transform[16];
  GstClockTime stamp;
  gint64 age;
  /*< private >*/
  gpointer _sf_reserved[4];
} GstSfRegistration;

/**
 * GstSfDetectionMeta:
 * @meta: parent #GstMeta
 * @version: %GST_SF_META_VERSION of the code that made it
 * @frame: name of the frame of the metric quantities ("camera"), owned by the meta
 * @camera: the intrinsics the detections refer to
 * @width: width of the frame the pixel coordinates refer to
 * @height: height of the frame the pixel coordinates refer to
 * @rings: (element-type GstSfRing): detected ring markers
 * @arms: (element-type GstSfArm): detected arms (usually 0 or 1)
 * @registration: registration into the target frame
 *
 * Container meta for all detections of one frame. Tags: video, size, orientation: elements that
 * flip or rotate drop it rather than carry wrong coordinates.
 */
typedef struct {
  GstMeta meta;
  guint version;
  gchar *frame;
  GstSfCameraModel camera;
  gint width;
  gint height;
  GArray *rings;
  GArray *arms;
  GstSfRegistration registration;
  /*< private >*/
  gpointer _sf_reserved[8];
} GstSfDetectionMeta;

GType gst_sf_detection_meta_api_get_type(void);
const GstMetaInfo *gst_sf_detection_meta_get_info(void);
#define GST_SF_DETECTION_META_API_TYPE (gst_sf_detection_meta_api_get_type())
#define GST_SF_DETECTION_META_INFO (gst_sf_detection_meta_get_info())

/* Returns the buffer's detection meta, or NULL. */
GstSfDetectionMeta *gst_buffer_get_sf_detection_meta(GstBuffer *buffer);
/* Adds an empty meta sized for a width x height frame (the buffer must be writable). */
GstSfDetectionMeta *gst_buffer_add_sf_detection_meta(GstBuffer *buffer, gint width, gint height);
/* Returns the existing meta or adds one: how analysis elements share one container. */
GstSfDetectionMeta *gst_buffer_get_or_add_sf_detection_meta(GstBuffer *buffer, gint width,
                                                            gint height);

/* Initialises a ring entry to "nothing known" (index -1, no pose, not registered). */
void gst_sf_ring_init(GstSfRing *ring);
/**
 * gst_sf_detection_meta_add_ring: (skip)
 * @meta: the detection meta
 * @ring: the entry to copy in
 *
 * Copies @ring into the meta. C only: bindings read rings through gst_sf_buffer_to_json() and
 * gst_sf_buffer_get_ring_center().
 *
 * Returns: the stored entry, valid until the next add
 */
GstSfRing *gst_sf_detection_meta_add_ring(GstSfDetectionMeta *meta, const GstSfRing *ring);
guint gst_sf_detection_meta_get_n_rings(const GstSfDetectionMeta *meta);
/**
 * gst_sf_detection_meta_get_ring: (skip)
 * @meta: the detection meta
 * @i: the entry's position, below gst_sf_detection_meta_get_n_rings()
 *
 * C only, as gst_sf_detection_meta_add_ring().
 *
 * Returns: the entry (%NULL, with a critical warning, when @i is out of range)
 */
GstSfRing *gst_sf_detection_meta_get_ring(const GstSfDetectionMeta *meta, guint i);
void gst_sf_detection_meta_clear_rings(GstSfDetectionMeta *meta);

/**
 * gst_sf_detection_meta_add_arm: (skip)
 * @meta: the detection meta
 * @arm: the entry to copy in
 *
 * Adds an arm; the arrays of @arm are copied (n_points and the grid sizes say how long they
 * are). C only: bindings read arms through gst_sf_buffer_to_json().
 *
 * Returns: the stored entry, valid until the next add
 */
GstSfArm *gst_sf_detection_meta_add_arm(GstSfDetectionMeta *meta, const GstSfArm *arm);
guint gst_sf_detection_meta_get_n_arms(const GstSfDetectionMeta *meta);
/**
 * gst_sf_detection_meta_get_arm: (skip)
 * @meta: the detection meta
 * @i: the entry's position, below gst_sf_detection_meta_get_n_arms()
 *
 * C only, as gst_sf_detection_meta_add_arm().
 *
 * Returns: the entry (%NULL, with a critical warning, when @i is out of range)
 */
GstSfArm *gst_sf_detection_meta_get_arm(const GstSfDetectionMeta *meta, guint i);
/* Allocates (or frees, with NULL) the registered centre line of an arm held by the meta. */
gdouble *gst_sf_arm_alloc_centerline_target(GstSfArm *arm);

void gst_sf_detection_meta_set_camera(GstSfDetectionMeta *meta, const GstSfCameraModel *camera);
void gst_sf_detection_meta_set_frame(GstSfDetectionMeta *meta, const gchar *frame);
void gst_sf_detection_meta_set_registration(GstSfDetectionMeta *meta,
                                            GstSfRegistrationStatus status, const gchar *reason,
                                            const gchar *target_frame, const gdouble transform[16],
                                            GstClockTime stamp, gint64 age);

const gchar *gst_sf_registration_status_to_string(GstSfRegistrationStatus status);
gboolean gst_sf_registration_status_from_string(const gchar *str, GstSfRegistrationStatus *status);

/**
 * gst_sf_buffer_add_ring_roi: (skip)
 * @buffer: a writable buffer
 * @ring: the detection
 *
 * Adds the GstVideoRegionOfInterestMeta of one ring (roi type "ring-marker") with a parameter
 * structure of the same name carrying the key numbers, so generic consumers see it. C only.
 *
 * Returns: the added meta
 */
GstVideoRegionOfInterestMeta *gst_sf_buffer_add_ring_roi(GstBuffer *buffer, const GstSfRing *ring);
/**
 * gst_sf_buffer_add_arm_roi: (skip)
 * @buffer: a writable buffer
 * @arm: the detection
 *
 * As gst_sf_buffer_add_ring_roi(), for an arm (roi type "arm").
 *
 * Returns: the added meta
 */
GstVideoRegionOfInterestMeta *gst_sf_buffer_add_arm_roi(GstBuffer *buffer, const GstSfArm *arm);

G_END_DECLS
