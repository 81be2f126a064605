/* The public API compiles and works from plain C (C11), as applications use it. */
#include <gst/gst.h>
#include <gst/stiffflop/stiffflop.h>
#include <string.h>

int main(int argc, char **argv) {
  gst_init(&argc, &argv);
  GstBuffer *buf = gst_buffer_new();
  GstSfDetectionMeta *m = gst_buffer_add_sf_detection_meta(buf, 1920, 1080);
  GstSfRing ring;
  gst_sf_ring_init(&ring);
  ring.index = 1;
  ring.n_edges = 1;
  ring.edges[0].cx = 960.5;
  ring.edges[0].cy = 540.5;
  ring.edges[0].a = 50;
  ring.edges[0].b = 20;
  ring.has_pose = TRUE;
  ring.center[2] = 70.0;
  gst_sf_detection_meta_add_ring(m, &ring);
  gst_sf_buffer_add_ring_roi(buf, gst_sf_detection_meta_get_ring(m, 0));

  gchar *json = gst_sf_buffer_to_json(buf, 0, GST_CLOCK_TIME_NONE);
  int ok = strstr(json, "\"cx\":960.5") != NULL;
  GstBuffer *back = gst_buffer_new();
  GError *err = NULL;
  ok = ok && gst_sf_buffer_add_meta_from_json(back, json, &err);
  gdouble x, y, z;
  ok = ok && gst_sf_buffer_get_ring_center(back, 0, FALSE, &x, &y, &z) && z == 70.0;
  ok = ok && gst_buffer_get_video_region_of_interest_meta_id(buf, 0) != NULL;
  if (!ok)
    g_printerr("C API check failed: %s %s\n", json, err ? err->message : "");
  g_free(json);
  g_clear_error(&err);
  gst_buffer_unref(back);
  gst_buffer_unref(buf);
  return ok ? 0 : 1;
}
