/* End to end on an armsynthsrc scenario with its tracker side stream: the scene is recorded
 * once (tracker file, tree configuration), then replayed with perfect detections made from the
 * ground truth and registered by framexform; the registered ring centres and centre line are
 * compared with the truth in sf_base. Cases: exact stream, stream delayed by 40 ms with and
 * without the latency configured, stream stopped half way. */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include "synth_e2e_common.h"

#include <algorithm>
#include <map>

#include <gst/check/gstcheck.h>

namespace {

const char *kScene = "armsynthsrc seed=7 num-buffers=100 noise=0 ! "
                     "video/x-raw,width=160,height=120";

struct Stats {
  int frames = 0, ok = 0, rings = 0;
  double max_err = 0, max_arm_err = 0, max_normal_deg = 0;
  std::map<std::string, int> status;
  std::vector<std::pair<double, GstSfRegistrationStatus>> per_frame;
};

GstPadProbeReturn measure(GstPad *, GstPadProbeInfo *info, gpointer data) {
  Stats *st = (Stats *)data;
  GstBuffer *buf = GST_PAD_PROBE_INFO_BUFFER(info);
  GstSfTruthMeta *t = gst_buffer_get_sf_truth_meta(buf);
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(buf);
  if (!t || !m)
    return GST_PAD_PROBE_OK;
  st->frames++;
  st->status[gst_sf_registration_status_to_string(m->registration.status)]++;
  st->per_frame.push_back({GST_BUFFER_PTS(buf) / 1e9, m->registration.status});
  if (m->registration.status != GST_SF_REGISTRATION_OK) {
    for (guint i = 0; i < m->rings->len; ++i)
      fail_if(g_array_index(m->rings, GstSfRing, i).registered);
    return GST_PAD_PROBE_OK;
  }
  st->ok++;
  for (guint i = 0; i < m->rings->len; ++i) {
    const GstSfRing *r = &g_array_index(m->rings, GstSfRing, i);
    fail_unless(r->registered);
    double truth[3];
    e2e::truthToBase(t, r->center, truth);
    const double e = std::sqrt(std::pow(truth[0] - r->center_target[0], 2) +
                               std::pow(truth[1] - r->center_target[1], 2) +
                               std::pow(truth[2] - r->center_target[2], 2));
    st->max_err = std::max(st->max_err, e);
    st->rings++;
    /* normals: rotate only */
    const double *T = t->camera_pose;
    double n[3];
    for (int k = 0; k < 3; ++k)
      n[k] = T[4 * k] * r->normal[0] + T[4 * k + 1] * r->normal[1] + T[4 * k + 2] * r->normal[2];
    const double dot =
        n[0] * r->normal_target[0] + n[1] * r->normal_target[1] + n[2] * r->normal_target[2];
    st->max_normal_deg = std::max(st->max_normal_deg, std::acos(std::min(1.0, dot)) * 180 / M_PI);
  }
  for (guint i = 0; i < m->arms->len; ++i) {
    const GstSfArm *a = &g_array_index(m->arms, GstSfArm, i);
    fail_unless(a->registered && a->centerline_target);
    for (guint k = 0; k < a->n_points; ++k) {
      double truth[3];
      e2e::truthToBase(t, &a->centerline_3d[3 * k], truth);
      double e = 0;
      for (int j = 0; j < 3; ++j)
        e += std::pow(truth[j] - a->centerline_target[3 * k + j], 2);
      st->max_arm_err = std::max(st->max_arm_err, std::sqrt(e));
    }
  }
  return GST_PAD_PROBE_OK;
}

std::string g_dir;

void record() {
  if (!g_dir.empty())
    return;
  g_dir = e2e::tmpDir("reg");
  const std::string desc = std::string(kScene) + " ! fakesink";
  std::string with = e2e::replaceAll(desc, "armsynthsrc ",
                                     "armsynthsrc tracker-location=" + g_dir +
                                         "/tracker.jsonl tree-location=" + g_dir + "/tree.json ");
  const std::string err = e2e::runToEos(with);
  fail_unless(err.empty(), "recording failed: %s", err.c_str());
}

Stats replay(const std::string &config) {
  Stats st;
  const std::string desc = std::string(kScene) +
                           " ! identity name=conv ! framexform config=" + config +
                           " max-wait=0 ! fakesink name=out";
  const std::string err = e2e::runToEos(desc, [&st](GstElement *pipe) {
    GstElement *conv = gst_bin_get_by_name(GST_BIN(pipe), "conv");
    GstElement *out = gst_bin_get_by_name(GST_BIN(pipe), "out");
    GstPad *cp = gst_element_get_static_pad(conv, "src");
    GstPad *op = gst_element_get_static_pad(out, "sink");
    gst_pad_add_probe(cp, GST_PAD_PROBE_TYPE_BUFFER, e2e::truthToDetections, NULL, NULL);
    gst_pad_add_probe(op, GST_PAD_PROBE_TYPE_BUFFER, measure, &st, NULL);
    gst_object_unref(cp);
    gst_object_unref(op);
    gst_object_unref(conv);
    gst_object_unref(out);
  });
  fail_unless(err.empty(), "replay failed: %s", err.c_str());
  return st;
}

std::string statusList(const Stats &s) {
  std::string o;
  for (const auto &kv : s.status)
    o += (o.empty() ? "" : ", ") + kv.first + " " + std::to_string(kv.second);
  return o;
}

} // namespace

GST_START_TEST(test_exact) {
  record();
  const Stats s = replay(g_dir + "/tree.json");
  g_print("armsynthsrc scenario, exact tracker stream: %d/%d frames registered (%d ring "
          "centres), max ring centre error %.6f mm, normals %.6f deg, centre line %.6f mm\n",
          s.ok, s.frames, s.rings, s.max_err, s.max_normal_deg, s.max_arm_err);
  fail_unless_equals_int(s.frames, 100);
  fail_unless_equals_int(s.ok, 100);
  fail_unless(s.rings > 100);
  fail_unless(s.max_err < 0.5, "%f mm", s.max_err);
  fail_unless(s.max_arm_err < 0.5, "%f mm", s.max_arm_err);
}
GST_END_TEST;

GST_START_TEST(test_delayed_40ms) {
  record();
  e2e::rewritePoseFile(g_dir + "/tracker.jsonl", g_dir + "/tracker-late.jsonl", 0.040);
  const std::string tree = e2e::readFile(g_dir + "/tree.json");
  fail_unless(tree.find("\"latency_ms\": 0") != std::string::npos);
  const std::string late = e2e::replaceAll(tree, "tracker.jsonl", "tracker-late.jsonl");
  e2e::writeFile(g_dir + "/tree-late0.json", late);
  e2e::writeFile(g_dir + "/tree-late40.json",
                 e2e::replaceAll(late, "\"latency_ms\": 0", "\"latency_ms\": 40"));
  const Stats with = replay(g_dir + "/tree-late40.json");
  const Stats without = replay(g_dir + "/tree-late0.json");
  g_print("tracker stream delayed 40 ms: latency_ms=40 -> %d/%d registered, max error %.6f mm; "
          "latency_ms=0 -> %d/%d registered (%s), max error %.3f mm, normals %.3f deg\n",
          with.ok, with.frames, with.max_err, without.ok, without.frames,
          statusList(without).c_str(), without.max_err, without.max_normal_deg);
  fail_unless_equals_int(with.ok, 100);
  fail_unless(with.max_err < 0.5, "%f mm", with.max_err);
  fail_unless(without.ok > 80);
}
GST_END_TEST;

GST_START_TEST(test_stream_stops) {
  record();
  /* keep the tracker samples of the first 50 frames only */
  const std::vector<double> times = e2e::sampleTimes(g_dir + "/tracker.jsonl");
  fail_unless(times.size() >= 100);
  const double stop = times[49];
  e2e::rewritePoseFile(g_dir + "/tracker.jsonl", g_dir + "/tracker-stop.jsonl", 0.0, stop + 1e-9);
  e2e::writeFile(g_dir + "/tree-stop.json", e2e::replaceAll(e2e::readFile(g_dir + "/tree.json"),
                                                            "tracker.jsonl", "tracker-stop.jsonl"));
  const Stats s = replay(g_dir + "/tree-stop.json");
  int after_limit = 0;
  for (const auto &pf : s.per_frame) {
    if (pf.first <= stop + 1e-6) {
      fail_unless_equals_int(pf.second, GST_SF_REGISTRATION_OK);
    } else if (pf.first > stop + 0.2 + 1e-6) { /* framexform's default max-age: 200 ms */
      fail_unless_equals_int(pf.second, GST_SF_REGISTRATION_STALE);
      after_limit++;
    }
  }
  g_print("tracker stream stopped at %.3f s: %s; every one of the %d frames more than 200 ms "
          "after the stop is stale\n",
          stop, statusList(s).c_str(), after_limit);
  fail_unless(after_limit >= 30);
}
GST_END_TEST;

/* The whole chain with the real detector: armsynthsrc (with a calibration) ! ringdetect !
 * framexform. The registration itself must add < 0.5 mm to what ringdetect measured (the
 * detected camera-frame centre mapped with the true camera pose is the reference); the total
 * error against the true ring centres is the detector's and is reported. */
GST_START_TEST(test_with_ringdetect) {
  record();
  const std::string calib = g_dir + "/cam.yaml";
  e2e::writeFile(calib, "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 720\ncamera_matrix: "
                        "!!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 914.0, 0., "
                        "639.5, 0., 914.0, 359.5, 0., 0., 1. ]\ndistortion_coefficients: "
                        "!!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., "
                        "0., 0. ]\n");
  struct Acc {
    int frames = 0, ok = 0, rings = 0, true_rings = 0;
    double max_reg = 0;
    std::vector<double> errs;
  } acc;
  const std::string desc =
      "armsynthsrc seed=7 num-buffers=30 calibration=" + calib +
      " ! video/x-raw,width=1280,height=720 ! ringdetect calibration=" + calib +
      " ring-diameter=14 ! framexform config=" + g_dir +
      "/tree.json max-wait=0 ! fakesink name=out";
  const std::string err = e2e::runToEos(desc, [&acc](GstElement *pipe) {
    GstElement *out = gst_bin_get_by_name(GST_BIN(pipe), "out");
    GstPad *op = gst_element_get_static_pad(out, "sink");
    gst_pad_add_probe(
        op, GST_PAD_PROBE_TYPE_BUFFER,
        [](GstPad *, GstPadProbeInfo *info, gpointer data) -> GstPadProbeReturn {
          Acc *a = (Acc *)data;
          GstBuffer *buf = GST_PAD_PROBE_INFO_BUFFER(info);
          GstSfTruthMeta *t = gst_buffer_get_sf_truth_meta(buf);
          GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(buf);
          if (!t || !m)
            return GST_PAD_PROBE_OK;
          a->frames++;
          for (guint i = 0; i < t->rings->len; ++i)
            a->true_rings += g_array_index(t->rings, GstSfTruthRing, i).in_view ? 1 : 0;
          if (m->registration.status != GST_SF_REGISTRATION_OK &&
              m->registration.status != GST_SF_REGISTRATION_NO_POSE)
            return GST_PAD_PROBE_OK;
          a->ok++;
          for (guint i = 0; i < m->rings->len; ++i) {
            const GstSfRing *r = &g_array_index(m->rings, GstSfRing, i);
            if (!r->registered)
              continue;
            double ref[3];
            e2e::truthToBase(t, r->center, ref);
            a->max_reg = std::max(a->max_reg, std::sqrt(std::pow(ref[0] - r->center_target[0], 2) +
                                                        std::pow(ref[1] - r->center_target[1], 2) +
                                                        std::pow(ref[2] - r->center_target[2], 2)));
            for (guint k = 0; k < t->rings->len; ++k) {
              const GstSfTruthRing *tr = &g_array_index(t->rings, GstSfTruthRing, k);
              if (tr->index != r->index)
                continue;
              double truth[3];
              e2e::truthToBase(t, tr->center, truth);
              a->errs.push_back(std::sqrt(std::pow(truth[0] - r->center_target[0], 2) +
                                          std::pow(truth[1] - r->center_target[1], 2) +
                                          std::pow(truth[2] - r->center_target[2], 2)));
            }
            a->rings++;
          }
          return GST_PAD_PROBE_OK;
        },
        &acc, NULL);
    gst_object_unref(op);
    gst_object_unref(out);
  });
  fail_unless(err.empty(), "pipeline failed: %s", err.c_str());
  std::sort(acc.errs.begin(), acc.errs.end());
  const auto pct = [&acc](double q) {
    return acc.errs.empty() ? -1.0
                            : acc.errs[std::min(acc.errs.size() - 1, size_t(q * acc.errs.size()))];
  };
  g_print("armsynthsrc ! ringdetect ! framexform (1280x720, 30 frames, ring-diameter 14 mm): %d/%d "
          "frames registered, "
          "%d registered rings of %d in view; registration adds at most %.6f mm; error of the "
          "registered centres against the truth (detector + registration): median %.3f mm, "
          "95th percentile %.3f mm, max %.3f mm\n",
          acc.ok, acc.frames, acc.rings, acc.true_rings, acc.max_reg, pct(0.5), pct(0.95),
          acc.errs.empty() ? -1.0 : acc.errs.back());
  fail_unless_equals_int(acc.frames, 30);
  fail_unless_equals_int(acc.ok, 30);
  fail_unless(acc.rings > 0, "ringdetect registered no ring");
  fail_unless(acc.max_reg < 0.5, "%f mm", acc.max_reg);
}
GST_END_TEST;

static Suite *e2e_suite(void) {
  Suite *s = suite_create("e2e-registration");
  TCase *tc = tcase_create("general");
  tcase_set_timeout(tc, 120);
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_exact);
  tcase_add_test(tc, test_delayed_40ms);
  tcase_add_test(tc, test_stream_stops);
  tcase_add_test(tc, test_with_ringdetect);
  return s;
}

/* No fork per test: the scenario is recorded once and shared by the tests of this file. */
int main(int argc, char **argv) {
  g_setenv("CK_FORK", "no", TRUE);
  gst_check_init(&argc, &argv);
  return gst_check_run_suite(e2e_suite(), "e2e", __FILE__);
}
