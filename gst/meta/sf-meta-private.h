/* Internal helpers of the metadata library (not installed). */
#pragma once

#include <gst/stiffflop/stiffflop.h>

/* A pixel mapping x' = sx * x + dx, y' = sy * y + dy (scale, crop). */
typedef struct {
  gdouble sx, sy, dx, dy;
} SfPixelMap;

void sf_map_point(const SfPixelMap *map, gdouble *x, gdouble *y);
void sf_map_ellipse(const SfPixelMap *map, GstSfEllipse *e);
void sf_map_camera(const SfPixelMap *map, GstSfCameraModel *cam, gint out_w, gint out_h);
/* Recognises the video transforms the metas follow; FALSE for anything else. */
gboolean sf_pixel_map_from_transform(GQuark type, gpointer data, SfPixelMap *map, gint *out_w,
                                     gint *out_h);
