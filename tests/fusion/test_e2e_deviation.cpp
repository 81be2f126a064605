/* End to end on an armsynthsrc scenario with its side streams (tracker, control model, tree):
 * perfect detections made from the truth are registered by framexform and compared by
 * deviationsink with the recorded control model. The scene has a scripted external-force
 * deviation (perturbation-mm=5 between 1 s and 2 s). Checks: alarm at the first frame whose
 * true deviation reaches `unacceptable` (one frame later with smoothing 3) and none before,
 * back to ok after, reported deviations within 0.5 mm of the true ones, and `unknown` with
 * reason "tracker stale" once the tracker stream stops. */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include "../tf/synth_e2e_common.h"

#include <algorithm>
#include <map>

#include <gst/check/gstcheck.h>

namespace {

const char *kScene =
    "armsynthsrc seed=11 num-buffers=150 noise=0 perturbation-mm=5 "
    "perturbation-start=1.0 perturbation-end=2.0 ! video/x-raw,width=160,height=120";

struct FrameTruth {
  double worst_true = -1; /* max over detected rings of |ring centre (sf_base) - commanded| */
  std::map<int, double> per_ring;
  double perturbation = 0;
};

struct Run {
  std::map<guint64, FrameTruth> truth; /* by PTS */
  std::vector<GstSfDeviation> messages;
  int warnings = 0, infos = 0;
};

GstPadProbeReturn recordTruth(GstPad *, GstPadProbeInfo *info, gpointer data) {
  Run *run = (Run *)data;
  GstBuffer *buf = GST_PAD_PROBE_INFO_BUFFER(info);
  GstSfTruthMeta *t = gst_buffer_get_sf_truth_meta(buf);
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(buf);
  if (!t || !m)
    return GST_PAD_PROBE_OK;
  FrameTruth ft;
  ft.perturbation = t->perturbation_mm;
  for (guint i = 0; i < m->rings->len; ++i) {
    const GstSfRing *r = &g_array_index(m->rings, GstSfRing, i);
    for (guint c = 0; c < t->connectors->len; ++c) {
      const GstSfTruthConnector *tc = &g_array_index(t->connectors, GstSfTruthConnector, c);
      if (tc->index != r->index)
        continue;
      double b[3];
      e2e::truthToBase(t, r->center, b);
      const double d =
          std::sqrt(std::pow(b[0] - tc->commanded[0], 2) + std::pow(b[1] - tc->commanded[1], 2) +
                    std::pow(b[2] - tc->commanded[2], 2));
      ft.per_ring[r->index] = d;
      ft.worst_true = std::max(ft.worst_true, d);
    }
  }
  run->truth[GST_BUFFER_PTS(buf)] = ft;
  return GST_PAD_PROBE_OK;
}

std::string g_dir;

void record() {
  if (!g_dir.empty())
    return;
  g_dir = e2e::tmpDir("dev");
  std::string desc = std::string(kScene) + " ! fakesink";
  desc = e2e::replaceAll(desc, "armsynthsrc ",
                         "armsynthsrc tracker-location=" + g_dir +
                             "/tracker.jsonl control-location=" + g_dir +
                             "/control.jsonl tree-location=" + g_dir + "/tree.json ");
  const std::string err = e2e::runToEos(desc);
  fail_unless(err.empty(), "recording failed: %s", err.c_str());
}

Run replay(const std::string &tree, const char *sink_props) {
  Run run;
  const std::string desc = std::string(kScene) +
                           " ! identity name=conv ! framexform config=" + tree +
                           " max-wait=0 ! deviationsink name=dev sync=false control=file://" +
                           g_dir + "/control.jsonl " + sink_props;
  GError *err = NULL;
  GstElement *pipe = gst_parse_launch(desc.c_str(), &err);
  fail_unless(pipe != NULL, "%s", err ? err->message : "?");
  GstElement *conv = gst_bin_get_by_name(GST_BIN(pipe), "conv");
  GstElement *dev = gst_bin_get_by_name(GST_BIN(pipe), "dev");
  GstPad *cp = gst_element_get_static_pad(conv, "src");
  GstPad *dp = gst_element_get_static_pad(dev, "sink");
  gst_pad_add_probe(cp, GST_PAD_PROBE_TYPE_BUFFER, e2e::truthToDetections, NULL, NULL);
  gst_pad_add_probe(dp, GST_PAD_PROBE_TYPE_BUFFER, recordTruth, &run, NULL);
  gst_object_unref(cp);
  gst_object_unref(dp);
  gst_object_unref(conv);
  gst_object_unref(dev);
  GstBus *bus = gst_element_get_bus(pipe);
  gst_element_set_state(pipe, GST_STATE_PLAYING);
  while (true) {
    GstMessage *msg = gst_bus_timed_pop(bus, 60 * GST_SECOND);
    fail_unless(msg != NULL, "pipeline hung");
    const GstMessageType t = GST_MESSAGE_TYPE(msg);
    if (t == GST_MESSAGE_ELEMENT) {
      GstSfDeviation d;
      if (gst_sf_deviation_message_parse(msg, &d))
        run.messages.push_back(d);
    } else if (t == GST_MESSAGE_WARNING) {
      run.warnings++;
    } else if (t == GST_MESSAGE_INFO) {
      run.infos++;
    } else if (t == GST_MESSAGE_ERROR) {
      GError *e = NULL;
      gst_message_parse_error(msg, &e, NULL);
      fail("pipeline error: %s", e->message);
    }
    const bool eos = t == GST_MESSAGE_EOS;
    gst_message_unref(msg);
    if (eos)
      break;
  }
  gst_element_set_state(pipe, GST_STATE_NULL);
  gst_object_unref(bus);
  gst_object_unref(pipe);
  return run;
}

void freeRun(Run &r) {
  for (auto &m : r.messages)
    gst_sf_deviation_clear(&m);
}

} // namespace

GST_START_TEST(test_scripted_force) {
  record();
  for (guint smoothing : {1u, 3u}) {
    char props[96];
    g_snprintf(props, sizeof props, "acceptable=2 unacceptable=4 smoothing=%u", smoothing);
    Run run = replay(g_dir + "/tree.json", props);
    fail_unless_equals_int(run.messages.size(), 150);
    int k = -1, alarm = -1, back_ok = -1, end = -1, n = 0;
    double worst_err = 0;
    for (const GstSfDeviation &d : run.messages) {
      const FrameTruth &ft = run.truth[d.timestamp];
      if (k < 0 && ft.worst_true >= 4.0)
        k = n;
      if (alarm < 0 && d.status == GST_SF_DEVIATION_ALARM)
        alarm = n;
      if (k >= 0 && end < 0 && ft.worst_true < 2.0)
        end = n;
      if (alarm >= 0 && back_ok < 0 && d.status == GST_SF_DEVIATION_OK)
        back_ok = n;
      fail_unless(d.status != GST_SF_DEVIATION_UNKNOWN, "frame %d unknown: %s", n, d.reason);
      for (guint c = 0; c < d.n_connectors; ++c) {
        const auto it = ft.per_ring.find(d.connectors[c].index);
        fail_unless(it != ft.per_ring.end());
        worst_err = std::max(worst_err, std::abs(d.connectors[c].deviation_mm - it->second));
      }
      n++;
    }
    g_print("armsynthsrc, 5 mm scripted force 1-2 s, unacceptable 4 mm, smoothing %u: true "
            "deviation reaches 4 mm at frame %d, alarm at frame %d; true deviation back below "
            "2 mm at frame %d, ok at frame %d; reported deviations within %.2e mm of the truth; "
            "%d warning / %d info messages\n",
            smoothing, k, alarm, end, back_ok, worst_err, run.warnings, run.infos);
    fail_unless(k > 0, "the scenario never reaches 4 mm");
    fail_unless_equals_int(alarm, smoothing == 1 ? k : k + 1);
    fail_unless(back_ok >= end && back_ok <= end + (int)smoothing, "ok at %d, truth at %d", back_ok,
                end);
    fail_unless(worst_err < 0.5, "%f mm", worst_err);
    fail_unless(run.warnings >= 1);
    freeRun(run);
  }
}
GST_END_TEST;

GST_START_TEST(test_tracker_stopped) {
  record();
  /* tracker samples of the first 60 frames only */
  const std::vector<double> times = e2e::sampleTimes(g_dir + "/tracker.jsonl");
  const double stop = times[59];
  e2e::rewritePoseFile(g_dir + "/tracker.jsonl", g_dir + "/tracker-stop.jsonl", 0.0, stop + 1e-9);
  e2e::writeFile(g_dir + "/tree-stop.json", e2e::replaceAll(e2e::readFile(g_dir + "/tree.json"),
                                                            "tracker.jsonl", "tracker-stop.jsonl"));
  Run run = replay(g_dir + "/tree-stop.json", "acceptable=2 unacceptable=4");
  int stale = 0;
  for (const GstSfDeviation &d : run.messages) {
    const double t = d.timestamp / 1e9;
    if (t > stop + 0.2 + 1e-6) {
      fail_unless_equals_int(d.status, GST_SF_DEVIATION_UNKNOWN);
      fail_unless(d.level == -1.0);
      fail_unless(g_str_has_prefix(d.reason, "tracker stale"), "%s", d.reason);
      stale++;
    } else if (t > stop + 0.005) {
      fail_unless_equals_int(d.status, GST_SF_DEVIATION_UNKNOWN);
    }
  }
  g_print("armsynthsrc, tracker stopped at %.3f s: all %d frames more than 200 ms later are "
          "unknown, reason \"tracker stale: ...\"\n",
          stop, stale);
  fail_unless(stale >= 70);
  freeRun(run);
}
GST_END_TEST;

static Suite *e2e_suite(void) {
  Suite *s = suite_create("e2e-deviation");
  TCase *tc = tcase_create("general");
  tcase_set_timeout(tc, 150);
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_scripted_force);
  tcase_add_test(tc, test_tracker_stopped);
  return s;
}

/* No fork per test: the scenario is recorded once and shared by the tests of this file. */
int main(int argc, char **argv) {
  g_setenv("CK_FORK", "no", TRUE);
  gst_check_init(&argc, &argv);
  return gst_check_run_suite(e2e_suite(), "e2e", __FILE__);
}
