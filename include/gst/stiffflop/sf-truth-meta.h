/* gst-stiffflop: ground-truth metadata (public C API, version 1.0)
 *
 * Attached by armsynthsrc to every frame it renders. No detection element may read it: it exists
 * so that tests, benchmarks and tools can compare detections with the exact truth.
 * Same conventions as sf-detection-meta.h (pixels of this buffer, millimetres, degrees).
 */
#pragma once

#include <gst/stiffflop/sf-detection-meta.h>

G_BEGIN_DECLS

/**
 * GstSfTruthRing:
 * @index: position along the arm, 0 = base
 * @center: true ring (band mid-plane) centre, camera frame (mm)
 * @normal: true unit normal (base to tip), camera frame
 * @edges: exact projections of the band's two edge circles (distorted pixel coordinates when
 *   the scene has lens distortion: then these are of the undistorted image, see @distorted)
 * @projected_center: projection of the true 3-D centre (px), not the ellipse centre
 * @visible_fraction: fraction of the band's circumference not hidden by the arm or occluders
 * @in_view: %TRUE when any part of the ring is inside the image
 */
typedef struct {
  gint index;
  gdouble center[3];
  gdouble normal[3];
  GstSfEllipse edges[GST_SF_MAX_EDGES];
  gdouble projected_center[2];
  gdouble visible_fraction;
  gboolean in_view;
  /*< private >*/
  gpointer _sf_reserved[4];
} GstSfTruthRing;

/**
 * GstSfTruthConnector:
 * @index: connector index (0 = base, i = end of segment i)
 * @commanded: position the control model reports, arm base frame "sf_base" (mm)
 * @actual: true position of the rendered arm, arm base frame (mm)
 * @commanded_normal: commanded tangent at the connector (unit)
 * @actual_normal: true tangent at the connector (unit)
 */
typedef struct {
  gint index;
  gdouble commanded[3];
  gdouble actual[3];
  gdouble commanded_normal[3];
  gdouble actual_normal[3];
} GstSfTruthConnector;

/**
 * GstSfTruthMeta:
 * @meta: parent #GstMeta
 * @frame_number: frame counter of the source (0-based)
 * @camera: the intrinsics the frame was rendered with
 * @width: frame width the pixel numbers refer to
 * @height: frame height
 * @arm_in_view: %FALSE when no part of the arm is inside the image
 * @arm_diameter_mm: true arm diameter
 * @n_backbone: number of backbone samples
 * @backbone: 3 x @n_backbone true backbone points, camera frame (mm)
 * @backbone_px: 2 x @n_backbone projections of the backbone points (px)
 * @rings: (element-type GstSfTruthRing): one per ring band
 * @connectors: (element-type GstSfTruthConnector): commanded and true connector positions
 * @camera_pose: 4x4 row-major transform camera -> arm base ("sf_base")
 * @exposure: relative exposure of this frame (1.0 = nominal)
 * @exposure_long: %TRUE when this is the long frame of an alternating long/short pair
 * @perturbation_mm: magnitude of the scripted external-force deviation at this frame (mm)
 * @mask: (nullable): GRAY8 @width x @height buffer, 255 where the arm is (owned ref)
 * @diffuse: (nullable): diffuse-only (specular-free) rendering in the frame's format (owned ref)
 * @arm_pixel_count: number of arm pixels in the mask
 *
 * Tags: video, size, orientation (pixel numbers). On a scale or crop transform the pixel
 * numbers are mapped and @mask / @diffuse are dropped (they no longer match the frame).
 */
typedef struct {
  GstMeta meta;
  guint64 frame_number;
  GstSfCameraModel camera;
  gint width;
  gint height;
  gboolean arm_in_view;
  gdouble arm_diameter_mm;
  guint n_backbone;
  gdouble *backbone;
  gdouble *backbone_px;
  GArray *rings;
  GArray *connectors;
  gdouble camera_pose[16];
  gdouble exposure;
  gboolean exposure_long;
  gdouble perturbation_mm;
  GstBuffer *mask;
  GstBuffer *diffuse;
  guint64 arm_pixel_count;
  /*< private >*/
  gpointer _sf_reserved[8];
} GstSfTruthMeta;

GType gst_sf_truth_meta_api_get_type(void);
const GstMetaInfo *gst_sf_truth_meta_get_info(void);
#define GST_SF_TRUTH_META_API_TYPE (gst_sf_truth_meta_api_get_type())
#define GST_SF_TRUTH_META_INFO (gst_sf_truth_meta_get_info())

GstSfTruthMeta *gst_buffer_get_sf_truth_meta(GstBuffer *buffer);
GstSfTruthMeta *gst_buffer_add_sf_truth_meta(GstBuffer *buffer, gint width, gint height);

/* Copies @n points (3 doubles each) and their projections (2 doubles each, may be NULL). */
void gst_sf_truth_meta_set_backbone(GstSfTruthMeta *meta, guint n, const gdouble *points_3d,
                                    const gdouble *points_px);
void gst_sf_truth_meta_add_ring(GstSfTruthMeta *meta, const GstSfTruthRing *ring);
void gst_sf_truth_meta_add_connector(GstSfTruthMeta *meta, const GstSfTruthConnector *c);
/* Takes a reference on @mask / @diffuse (NULL clears). */
void gst_sf_truth_meta_set_mask(GstSfTruthMeta *meta, GstBuffer *mask);
void gst_sf_truth_meta_set_diffuse(GstSfTruthMeta *meta, GstBuffer *diffuse);

G_END_DECLS
