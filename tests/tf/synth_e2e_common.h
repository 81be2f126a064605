/* Shared by the end-to-end tests on armsynthsrc scenarios (tests/tf, tests/fusion): runs a
 * scenario once to record its side streams, and converts the ground truth of each frame into
 * "perfect" detections (what an exact ringdetect / svmdetect would report, in the camera
 * frame), so registration and deviation can be checked against the exact truth. Test-only: no
 * element reads the truth meta. */
#pragma once

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <gst/gst.h>
#include <gst/stiffflop/stiffflop.h>
#include <json-glib/json-glib.h>

namespace e2e {

inline std::string tmpDir(const char *tag) {
  gchar *d = g_dir_make_tmp((std::string("sf-e2e-") + tag + "-XXXXXX").c_str(), NULL);
  std::string s = d;
  g_free(d);
  return s;
}

/* Runs a pipeline to EOS; returns the error text (empty on success). */
inline std::string runToEos(const std::string &desc,
                            const std::function<void(GstElement *)> &setup = nullptr) {
  GError *err = NULL;
  GstElement *pipe = gst_parse_launch(desc.c_str(), &err);
  if (!pipe) {
    std::string m = err ? err->message : "parse error";
    g_clear_error(&err);
    return m;
  }
  if (setup)
    setup(pipe);
  gst_element_set_state(pipe, GST_STATE_PLAYING);
  GstBus *bus = gst_element_get_bus(pipe);
  GstMessage *msg = gst_bus_timed_pop_filtered(
      bus, 60 * GST_SECOND, (GstMessageType)(GST_MESSAGE_ERROR | GST_MESSAGE_EOS));
  std::string out;
  if (!msg)
    out = "timeout";
  else if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ERROR) {
    GError *e = NULL;
    gst_message_parse_error(msg, &e, NULL);
    out = e->message;
    g_error_free(e);
  }
  if (msg)
    gst_message_unref(msg);
  gst_object_unref(bus);
  gst_element_set_state(pipe, GST_STATE_NULL);
  gst_object_unref(pipe);
  return out;
}

/* Pad probe: adds a detection meta built from the truth meta (rings in view, the backbone as
 * the arm's 3-D centre line). */
inline GstPadProbeReturn truthToDetections(GstPad *, GstPadProbeInfo *info, gpointer) {
  GstBuffer *buf = GST_PAD_PROBE_INFO_BUFFER(info);
  GstSfTruthMeta *t = gst_buffer_get_sf_truth_meta(buf);
  if (!t)
    return GST_PAD_PROBE_OK;
  buf = gst_buffer_make_writable(buf);
  GST_PAD_PROBE_INFO_DATA(info) = buf;
  t = gst_buffer_get_sf_truth_meta(buf);
  GstSfDetectionMeta *m = gst_buffer_get_or_add_sf_detection_meta(buf, t->width, t->height);
  gst_sf_detection_meta_set_camera(m, &t->camera);
  for (guint i = 0; i < t->rings->len; ++i) {
    const GstSfTruthRing *tr = &g_array_index(t->rings, GstSfTruthRing, i);
    if (!tr->in_view)
      continue;
    GstSfRing r;
    gst_sf_ring_init(&r);
    r.index = tr->index;
    r.has_pose = TRUE;
    r.confidence = 1;
    for (int k = 0; k < 3; ++k) {
      r.center[k] = tr->center[k];
      r.normal[k] = tr->normal[k];
    }
    gst_sf_detection_meta_add_ring(m, &r);
  }
  if (t->n_backbone >= 2) {
    std::vector<double> cl(2 * t->n_backbone), d(t->n_backbone, 1.0);
    for (guint k = 0; k < 2 * t->n_backbone; ++k)
      cl[k] = t->backbone_px ? t->backbone_px[k] : 0;
    GstSfArm arm = {};
    arm.n_points = t->n_backbone;
    arm.centerline = cl.data();
    arm.diameter_px = d.data();
    arm.has_3d = TRUE;
    arm.centerline_3d = t->backbone;
    arm.plausibility = -1;
    gst_sf_detection_meta_add_arm(m, &arm);
  }
  return GST_PAD_PROBE_OK;
}

/* camera -> sf_base of the truth applied to a camera-frame point. */
inline void truthToBase(const GstSfTruthMeta *t, const double p[3], double out[3]) {
  const double *T = t->camera_pose;
  for (int i = 0; i < 3; ++i)
    out[i] = T[4 * i] * p[0] + T[4 * i + 1] * p[1] + T[4 * i + 2] * p[2] + T[4 * i + 3];
}

/* Rewrites a JSON Lines pose file: shifts every "time" by dt, keeps samples with
 * original time <= until. */
inline void rewritePoseFile(const std::string &in, const std::string &out, double dt,
                            double until = 1e300) {
  std::ifstream f(in);
  std::ofstream o(out);
  std::string line;
  while (std::getline(f, line)) {
    JsonParser *p = json_parser_new();
    if (json_parser_load_from_data(p, line.c_str(), -1, NULL)) {
      JsonNode *root = json_parser_get_root(p);
      JsonObject *obj = json_node_get_object(root);
      const double t = json_object_get_double_member(obj, "time");
      if (t <= until) {
        json_object_set_double_member(obj, "time", t + dt);
        gchar *s = json_to_string(root, FALSE);
        o << s << "\n";
        g_free(s);
      }
    }
    g_object_unref(p);
  }
}

inline std::string readFile(const std::string &path) {
  std::ifstream f(path);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

inline void writeFile(const std::string &path, const std::string &text) {
  std::ofstream(path) << text;
}

inline std::string replaceAll(std::string s, const std::string &a, const std::string &b) {
  for (size_t p = s.find(a); p != std::string::npos; p = s.find(a, p + b.size()))
    s.replace(p, a.size(), b);
  return s;
}

/* The distinct sample times (s) of a side-stream JSON Lines file, sorted. */
inline std::vector<double> sampleTimes(const std::string &path) {
  std::ifstream f(path);
  std::string line;
  std::vector<double> times;
  while (std::getline(f, line)) {
    const size_t p = line.find("\"time\":");
    if (p != std::string::npos)
      times.push_back(g_ascii_strtod(line.c_str() + p + 7, NULL));
  }
  std::sort(times.begin(), times.end());
  times.erase(std::unique(times.begin(), times.end()), times.end());
  return times;
}

} // namespace e2e
