/* Conversion of the synthetic renderer's truth (src/synth) into the public GstSfTruthMeta.
 * Header-only so that armsynthsrc and the sf-synth-export tool write identical metas (and,
 * through gst_sf_buffer_to_json(), identical JSON). */
#pragma once

#include <gst/gst.h>
#include <gst/stiffflop/stiffflop.h>

#include <cmath>
#include <vector>

#include "synth/scene_renderer.h"

namespace sf::synth {

inline void toMetaEllipse(const ProjectedEllipse &e, GstSfEllipse *out) {
  /* An edge circle that is not entirely in front of the camera has no ellipse: all zero. */
  out->cx = e.valid ? e.cx : 0;
  out->cy = e.valid ? e.cy : 0;
  out->a = e.valid ? e.a : 0;
  out->b = e.valid ? e.b : 0;
  out->angle = e.valid ? e.angle_deg : 0;
}

/* Fills @m (already added to a buffer) from @t; mask/diffuse buffers are set by the caller. */
inline void fillTruthMeta(GstSfTruthMeta *m, const FrameTruth &t) {
  m->frame_number = t.frame_number;
  m->camera.valid = t.camera.valid;
  m->camera.width = t.camera.width;
  m->camera.height = t.camera.height;
  m->camera.fx = t.camera.fx;
  m->camera.fy = t.camera.fy;
  m->camera.cx = t.camera.cx;
  m->camera.cy = t.camera.cy;
  for (int i = 0; i < 5; ++i)
    m->camera.dist[i] = t.camera.dist[i];
  m->width = t.width;
  m->height = t.height;
  m->arm_in_view = t.arm_in_view;
  m->arm_diameter_mm = t.arm_diameter;
  std::vector<double> p3, p2;
  for (size_t i = 0; i < t.backbone.size(); ++i) {
    for (int k = 0; k < 3; ++k)
      p3.push_back(t.backbone[i][k]);
    p2.push_back(t.backbone_px[i].x);
    p2.push_back(t.backbone_px[i].y);
  }
  gst_sf_truth_meta_set_backbone(m, (guint)t.backbone.size(), p3.data(), p2.data());
  for (const TruthRing &r : t.rings) {
    GstSfTruthRing g = {};
    g.index = r.index;
    for (int k = 0; k < 3; ++k) {
      g.center[k] = r.center[k];
      g.normal[k] = r.normal[k];
    }
    for (int e = 0; e < 2; ++e)
      toMetaEllipse(r.edges[e], &g.edges[e]);
    g.projected_center[0] = r.projected_center.x;
    g.projected_center[1] = r.projected_center.y;
    g.visible_fraction = r.visible_fraction;
    g.in_view = r.in_view;
    gst_sf_truth_meta_add_ring(m, &g);
  }
  for (const TruthConnector &c : t.connectors) {
    GstSfTruthConnector g = {};
    g.index = c.index;
    for (int k = 0; k < 3; ++k) {
      g.commanded[k] = c.commanded[k];
      g.actual[k] = c.actual[k];
      g.commanded_normal[k] = c.commanded_normal[k];
      g.actual_normal[k] = c.actual_normal[k];
    }
    gst_sf_truth_meta_add_connector(m, &g);
  }
  const cv::Matx44d P = t.camera_to_base.matrix();
  for (int i = 0; i < 16; ++i)
    m->camera_pose[i] = P.val[i];
  m->exposure = t.exposure;
  m->exposure_long = t.exposure_long;
  m->perturbation_mm = t.perturbation_mm;
  m->arm_pixel_count = t.arm_pixel_count;
}

} // namespace sf::synth
