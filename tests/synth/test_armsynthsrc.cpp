/* armsynthsrc element tests (gst-check): formats, truth meta, determinism, bad scene files,
 * side streams (files, UDP, tree) consistent with the truth, live mode, the issue's pipeline. */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <cmath>
#include <unistd.h>
#include <cstring>
#include <string>
#include <vector>

#include <gio/gio.h>
#include <glib/gstdio.h>
#include <gst/check/gstcheck.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>
#include <json-glib/json-glib.h>

static void on_handoff(GstElement *, GstBuffer *buf, GstPad *, gpointer user) {
  auto *v = static_cast<std::vector<GstBuffer *> *>(user);
  v->push_back(gst_buffer_ref(buf));
}

/* Runs a launch line whose last element is "fakesink name=sink"; returns the buffers and the
 * error message (empty if none). */
static std::vector<GstBuffer *> run(const std::string &launch, std::string *error = NULL,
                                    GstCaps **caps = NULL) {
  std::vector<GstBuffer *> bufs;
  GError *err = NULL;
  GstElement *pipe = gst_parse_launch(launch.c_str(), &err);
  fail_unless(pipe != NULL, "parse: %s", err ? err->message : "?");
  GstElement *sink = gst_bin_get_by_name(GST_BIN(pipe), "sink");
  if (sink) {
    g_object_set(sink, "signal-handoffs", TRUE, NULL);
    g_signal_connect(sink, "handoff", G_CALLBACK(on_handoff), &bufs);
  }
  gst_element_set_state(pipe, GST_STATE_PLAYING);
  GstBus *bus = gst_element_get_bus(pipe);
  GstMessage *msg = gst_bus_timed_pop_filtered(
      bus, 120 * GST_SECOND, (GstMessageType)(GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
  fail_unless(msg != NULL, "pipeline timed out");
  if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ERROR) {
    GError *e = NULL;
    gchar *dbg = NULL;
    gst_message_parse_error(msg, &e, &dbg);
    if (error)
      *error = e->message;
    else
      fail("unexpected error: %s (%s)", e->message, dbg ? dbg : "");
    g_error_free(e);
    g_free(dbg);
  } else if (error) {
    *error = "";
  }
  if (caps && sink) {
    GstPad *pad = gst_element_get_static_pad(sink, "sink");
    *caps = gst_pad_get_current_caps(pad);
    gst_object_unref(pad);
  }
  gst_message_unref(msg);
  gst_object_unref(bus);
  gst_element_set_state(pipe, GST_STATE_NULL);
  if (sink)
    gst_object_unref(sink);
  gst_object_unref(pipe);
  return bufs;
}

static void free_all(std::vector<GstBuffer *> &v) {
  for (GstBuffer *b : v)
    gst_buffer_unref(b);
  v.clear();
}

static std::vector<guint8> bytes_of(GstBuffer *b) {
  GstMapInfo m;
  fail_unless(gst_buffer_map(b, &m, GST_MAP_READ));
  std::vector<guint8> v(m.data, m.data + m.size);
  gst_buffer_unmap(b, &m);
  return v;
}

#define STILL "armsynthsrc num-buffers=2 noise=0 animate=false seed=3 "

GST_START_TEST(test_formats) {
  const int W = 162, H = 120;
  GstCaps *caps = NULL;
  auto ref =
      run(STILL "! video/x-raw,format=BGR,width=162,height=120 ! fakesink name=sink", NULL, &caps);
  fail_unless_equals_int((int)ref.size(), 2);
  GstVideoInfo bi;
  fail_unless(gst_video_info_from_caps(&bi, caps));
  gst_caps_unref(caps);
  GstVideoFrame bf;
  fail_unless(gst_video_frame_map(&bf, &bi, ref[1], GST_MAP_READ));
  GstSfTruthMeta *t = gst_buffer_get_sf_truth_meta(ref[1]);
  fail_unless(t != NULL);
  fail_unless_equals_int(t->width, W);
  fail_unless_equals_int((int)t->rings->len, 3);
  fail_unless_equals_int((int)t->connectors->len, 3);
  fail_unless(t->mask != NULL);
  fail_unless(t->arm_in_view);
  GstVideoMeta *vm = gst_buffer_get_video_meta(t->mask);
  fail_unless(vm != NULL && vm->format == GST_VIDEO_FORMAT_GRAY8 && (int)vm->width == W);
  fail_unless_equals_int(t->frame_number, 1);

  for (const char *fmt : {"RGB", "BGRx", "RGBx", "UYVY"}) {
    std::string launch = std::string(STILL "! video/x-raw,format=") + fmt +
                         ",width=162,height=120 ! fakesink name=sink";
    auto got = run(launch, NULL, &caps);
    fail_unless_equals_int((int)got.size(), 2);
    GstVideoInfo info;
    fail_unless(gst_video_info_from_caps(&info, caps));
    gst_caps_unref(caps);
    fail_unless(gst_buffer_get_sf_truth_meta(got[1]) != NULL);
    GstVideoFrame f;
    fail_unless(gst_video_frame_map(&f, &info, got[1], GST_MAP_READ));
    double max_dy = 0;
    for (int y = 0; y < H; ++y) {
      const guint8 *s = (const guint8 *)GST_VIDEO_FRAME_PLANE_DATA(&bf, 0) +
                        y * GST_VIDEO_FRAME_PLANE_STRIDE(&bf, 0);
      const guint8 *d = (const guint8 *)GST_VIDEO_FRAME_PLANE_DATA(&f, 0) +
                        y * GST_VIDEO_FRAME_PLANE_STRIDE(&f, 0);
      for (int x = 0; x < W; ++x) {
        const int B = s[3 * x], G = s[3 * x + 1], R = s[3 * x + 2];
        if (!strcmp(fmt, "RGB")) {
          fail_unless(d[3 * x] == R && d[3 * x + 1] == G && d[3 * x + 2] == B);
        } else if (!strcmp(fmt, "BGRx")) {
          fail_unless(d[4 * x] == B && d[4 * x + 1] == G && d[4 * x + 2] == R);
        } else if (!strcmp(fmt, "RGBx")) {
          fail_unless(d[4 * x] == R && d[4 * x + 1] == G && d[4 * x + 2] == B);
        } else {
          /* UYVY, BT.709 limited range at this size (GStreamer's default for it) or BT.601 */
          double kr = 0.2126, kb = 0.0722;
          gst_video_color_matrix_get_Kr_Kb(info.colorimetry.matrix, &kr, &kb);
          const double Y = 16 + 219.0 / 255.0 * (kr * R + (1 - kr - kb) * G + kb * B);
          max_dy = std::max(max_dy, std::fabs(Y - d[2 * x + 1]));
        }
      }
    }
    if (!strcmp(fmt, "UYVY"))
      fail_unless(max_dy <= 1.0, "UYVY luma off by %.2f", max_dy);
    gst_video_frame_unmap(&f);
    free_all(got);
  }
  gst_video_frame_unmap(&bf);
  free_all(ref);
}
GST_END_TEST;

GST_START_TEST(test_deterministic) {
  const char *l = "armsynthsrc num-buffers=4 seed=11 instrument=true ! "
                  "video/x-raw,format=BGRx,width=200,height=150 ! fakesink name=sink";
  auto a = run(l), b = run(l);
  fail_unless_equals_int((int)a.size(), 4);
  fail_unless(bytes_of(a[3]) == bytes_of(b[3]));
  auto c = run("armsynthsrc num-buffers=4 seed=12 instrument=true ! "
               "video/x-raw,format=BGRx,width=200,height=150 ! fakesink name=sink");
  fail_unless(bytes_of(a[3]) != bytes_of(c[3]));
  /* time stamps: running time of frame n at 50/1 */
  fail_unless_equals_uint64(GST_BUFFER_PTS(a[3]), 60 * GST_MSECOND);
  fail_unless_equals_uint64(GST_BUFFER_DURATION(a[3]), 20 * GST_MSECOND);
  free_all(a);
  free_all(b);
  free_all(c);
}
GST_END_TEST;

static std::string tmp_file(const char *name, const char *contents = NULL) {
  /* Unique per process: other checkouts may run these tests at the same time. */
  const std::string unique = std::to_string((long)getpid()) + "-" + name;
  gchar *p = g_build_filename(g_get_tmp_dir(), unique.c_str(), NULL);
  std::string s = p;
  g_free(p);
  if (contents)
    fail_unless(g_file_set_contents(s.c_str(), contents, -1, NULL));
  return s;
}

GST_START_TEST(test_bad_scene) {
  std::string err;
  const std::string bad =
      tmp_file("sf-synth-bad-scene.json",
               "{\"arm\": {\"segments\": [{\"length\": 50, \"curvature\": 0.5}]}}");
  auto v = run("armsynthsrc num-buffers=1 scene=" + bad + " ! fakesink name=sink", &err);
  fail_unless(err.find("arm.segments[0].curvature") != std::string::npos, "%s", err.c_str());
  const std::string typo = tmp_file("sf-synth-typo-scene.json", "{\"tissue\": {\"albedo\": 3}}");
  v = run("armsynthsrc num-buffers=1 scene=" + typo + " ! fakesink name=sink", &err);
  fail_unless(err.find("tissue.albedo") != std::string::npos, "%s", err.c_str());
  v = run("armsynthsrc num-buffers=1 scene=/nonexistent/s.json ! fakesink name=sink", &err);
  fail_unless(err.find("cannot open") != std::string::npos, "%s", err.c_str());
  const std::string calib =
      tmp_file("sf-synth-calib.yaml",
               "%YAML:1.0\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n"
               "  rows: 3\n  cols: 3\n  dt: d\n  data: [500, 0, 319.5, 0, 500, 239.5, 0, 0, 1]\n");
  v = run("armsynthsrc num-buffers=1 calibration=" + calib +
              " ! video/x-raw,width=320,height=240 ! fakesink name=sink",
          &err);
  fail_unless(err.find("640x480") != std::string::npos, "%s", err.c_str());
  /* ... and the right size works and reports those intrinsics */
  v = run("armsynthsrc num-buffers=1 calibration=" + calib +
          " ! video/x-raw,width=640,height=480 ! fakesink name=sink");
  fail_unless_equals_int((int)v.size(), 1);
  fail_unless(gst_buffer_get_sf_truth_meta(v[0])->camera.fx == 500);
  free_all(v);
  v = run("armsynthsrc num-buffers=1 tracker-udp=udp://nowhere ! fakesink name=sink", &err);
  fail_unless(err.find("udp://nowhere") != std::string::npos, "%s", err.c_str());
  g_unlink(bad.c_str());
  g_unlink(typo.c_str());
  g_unlink(calib.c_str());
}
GST_END_TEST;

GST_START_TEST(test_arm_out_of_view) {
  const std::string away = tmp_file(
      "sf-synth-away.json",
      "{\"camera\": {\"position\": [0, 0, -50], \"target\": [0, 0, -200], \"up\": [1, 0, 0]}}");
  auto v = run("armsynthsrc num-buffers=3 scene=" + away +
               " ! video/x-raw,width=160,height=120 ! fakesink name=sink");
  fail_unless_equals_int((int)v.size(), 3);
  GstSfTruthMeta *t = gst_buffer_get_sf_truth_meta(v[2]);
  fail_unless(!t->arm_in_view);
  fail_unless_equals_int((int)t->arm_pixel_count, 0);
  for (guint i = 0; i < t->rings->len; ++i)
    fail_unless(!g_array_index(t->rings, GstSfTruthRing, i).in_view);
  free_all(v);
  g_unlink(away.c_str());
}
GST_END_TEST;

/* Rigid transform from a pose-stream sample or tree entry. */
struct Rt {
  double R[9], t[3];
};
static Rt rt_from_json(JsonObject *o) {
  JsonArray *p = json_object_get_array_member(o, "position");
  JsonArray *q = json_object_get_array_member(o, "quaternion");
  const double w = json_array_get_double_element(q, 0), x = json_array_get_double_element(q, 1),
               y = json_array_get_double_element(q, 2), z = json_array_get_double_element(q, 3);
  Rt r = {{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y), 2 * (x * y + w * z),
           1 - 2 * (x * x + z * z), 2 * (y * z - w * x), 2 * (x * z - w * y), 2 * (y * z + w * x),
           1 - 2 * (x * x + y * y)},
          {json_array_get_double_element(p, 0), json_array_get_double_element(p, 1),
           json_array_get_double_element(p, 2)}};
  return r;
}
static Rt compose(const Rt &a, const Rt &b) {
  Rt c;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      c.R[3 * i + j] = 0;
      for (int k = 0; k < 3; ++k)
        c.R[3 * i + j] += a.R[3 * i + k] * b.R[3 * k + j];
    }
    c.t[i] = a.t[i];
    for (int k = 0; k < 3; ++k)
      c.t[i] += a.R[3 * i + k] * b.t[k];
  }
  return c;
}
static Rt inverse(const Rt &a) {
  Rt c;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      c.R[3 * i + j] = a.R[3 * j + i];
  for (int i = 0; i < 3; ++i) {
    c.t[i] = 0;
    for (int k = 0; k < 3; ++k)
      c.t[i] -= c.R[3 * i + k] * a.t[k];
  }
  return c;
}

static JsonObject *parse_object(JsonParser *p, const std::string &text) {
  fail_unless(json_parser_load_from_data(p, text.c_str(), -1, NULL), "bad JSON: %s", text.c_str());
  return json_node_get_object(json_parser_get_root(p));
}

GST_START_TEST(test_side_streams) {
  /* A UDP receiver on a free loopback port. */
  GSocket *rx =
      g_socket_new(G_SOCKET_FAMILY_IPV4, G_SOCKET_TYPE_DATAGRAM, G_SOCKET_PROTOCOL_UDP, NULL);
  GInetAddress *lo = g_inet_address_new_loopback(G_SOCKET_FAMILY_IPV4);
  GSocketAddress *any = g_inet_socket_address_new(lo, 0);
  fail_unless(g_socket_bind(rx, any, TRUE, NULL));
  GSocketAddress *bound = g_socket_get_local_address(rx, NULL);
  const guint port = g_inet_socket_address_get_port(G_INET_SOCKET_ADDRESS(bound));
  const std::string tracker = tmp_file("sf-synth-tracker.jsonl"),
                    control = tmp_file("sf-synth-control.csv"),
                    tree = tmp_file("sf-synth-tree.json");
  auto v = run("armsynthsrc num-buffers=5 perturbation-mm=4 perturbation-start=0.02 "
               "perturbation-end=1 tracker-location=" +
               tracker + " control-location=" + control + " tree-location=" + tree +
               " tracker-udp=udp://127.0.0.1:" + std::to_string(port) +
               " ! video/x-raw,width=160,height=120 ! fakesink name=sink");
  fail_unless_equals_int((int)v.size(), 5);

  gchar *text = NULL;
  fail_unless(g_file_get_contents(tree.c_str(), &text, NULL, NULL));
  JsonParser *jp = json_parser_new();
  JsonObject *treeo = parse_object(jp, text);
  g_free(text);
  JsonArray *st = json_object_get_array_member(treeo, "static");
  fail_unless_equals_int(json_array_get_length(st), 2);
  const Rt hand_eye = rt_from_json(json_array_get_object_element(st, 0));
  const Rt base_reg = rt_from_json(json_array_get_object_element(st, 1));
  fail_unless_equals_string(
      json_object_get_string_member(json_array_get_object_element(st, 0), "child"), "camera");
  JsonArray *mv = json_object_get_array_member(treeo, "moving");
  fail_unless(g_str_has_prefix(
      json_object_get_string_member(json_array_get_object_element(mv, 0), "source"), "file:///"));

  fail_unless(g_file_get_contents(tracker.c_str(), &text, NULL, NULL));
  gchar **lines = g_strsplit(text, "\n", -1);
  g_free(text);
  fail_unless_equals_int(g_strv_length(lines), 11); /* 2 per frame + final empty */
  for (int f = 0; f < 5; ++f) {
    JsonParser *p1 = json_parser_new(), *p2 = json_parser_new();
    JsonObject *endo = parse_object(p1, lines[2 * f]), *base = parse_object(p2, lines[2 * f + 1]);
    fail_unless_equals_string(json_object_get_string_member(endo, "name"), "endoscope_locator");
    fail_unless_equals_string(json_object_get_string_member(base, "parent"), "tracker");
    fail_unless(std::fabs(json_object_get_double_member(endo, "time") - 0.02 * f) < 1e-9);
    /* camera -> sf_base through the tree equals the truth's camera pose */
    const Rt cam_in_base = compose(inverse(compose(rt_from_json(base), base_reg)),
                                   compose(rt_from_json(endo), hand_eye));
    GstSfTruthMeta *t = gst_buffer_get_sf_truth_meta(v[f]);
    for (int i = 0; i < 3; ++i) {
      fail_unless(std::fabs(cam_in_base.t[i] - t->camera_pose[4 * i + 3]) < 1e-4);
      for (int j = 0; j < 3; ++j)
        fail_unless(std::fabs(cam_in_base.R[3 * i + j] - t->camera_pose[4 * i + j]) < 1e-8);
    }
    g_object_unref(p1);
    g_object_unref(p2);
  }
  g_strfreev(lines);

  fail_unless(g_file_get_contents(control.c_str(), &text, NULL, NULL));
  lines = g_strsplit(text, "\n", -1);
  g_free(text);
  fail_unless_equals_string(lines[0], "time,name,parent,x,y,z,qw,qx,qy,qz,valid");
  fail_unless_equals_int(g_strv_length(lines), 1 + 15 + 1);
  fail_unless(g_str_has_prefix(lines[1], "0.000000000,connector0,sf_base,"));
  g_strfreev(lines);
  /* The perturbation separates actual from commanded connectors in the truth. */
  GstSfTruthMeta *t4 = gst_buffer_get_sf_truth_meta(v[4]);
  fail_unless(t4->perturbation_mm > 0.5);
  GstSfTruthConnector *tip = &g_array_index(t4->connectors, GstSfTruthConnector, 2);
  const double dev = std::sqrt(std::pow(tip->actual[0] - tip->commanded[0], 2) +
                               std::pow(tip->actual[1] - tip->commanded[1], 2) +
                               std::pow(tip->actual[2] - tip->commanded[2], 2));
  fail_unless(std::fabs(dev - t4->perturbation_mm) < 1e-6);

  /* UDP: one datagram per frame, an array with both locators. */
  g_socket_set_blocking(rx, FALSE);
  char buf[4096];
  int got = 0;
  gssize n;
  while ((n = g_socket_receive(rx, buf, sizeof buf - 1, NULL, NULL)) > 0) {
    buf[n] = 0;
    JsonParser *p = json_parser_new();
    fail_unless(json_parser_load_from_data(p, buf, n, NULL));
    JsonArray *a = json_node_get_array(json_parser_get_root(p));
    fail_unless_equals_int(json_array_get_length(a), 2);
    fail_unless_equals_string(
        json_object_get_string_member(json_array_get_object_element(a, 1), "name"), "base_locator");
    g_object_unref(p);
    ++got;
  }
  fail_unless_equals_int(got, 5);
  g_object_unref(jp);
  free_all(v);
  g_object_unref(bound);
  g_object_unref(any);
  g_object_unref(lo);
  g_object_unref(rx);
  g_unlink(tracker.c_str());
  g_unlink(control.c_str());
  g_unlink(tree.c_str());
}
GST_END_TEST;

GST_START_TEST(test_live) {
  auto v = run("armsynthsrc is-live=true num-buffers=3 ! video/x-raw,width=64,height=48,"
               "framerate=25/1 ! fakesink name=sink sync=true");
  fail_unless_equals_int((int)v.size(), 3);
  /* running time at capture: frame 0 when it was made, then one frame period apart */
  fail_unless_equals_uint64(GST_BUFFER_PTS(v[2]) - GST_BUFFER_PTS(v[0]), 80 * GST_MSECOND);
  fail_unless_equals_uint64(GST_BUFFER_DURATION(v[1]), 40 * GST_MSECOND);
  free_all(v);
  /* live side streams carry the buffers' time stamps */
  const std::string tracker = tmp_file("sf-synth-live-tracker.jsonl");
  v = run("armsynthsrc is-live=true num-buffers=3 tracker-location=" + tracker +
          " ! video/x-raw,width=64,height=48 ! fakesink name=sink sync=true");
  gchar *text = NULL;
  fail_unless(g_file_get_contents(tracker.c_str(), &text, NULL, NULL));
  gchar **lines = g_strsplit(text, "\n", -1);
  g_free(text);
  for (int f = 0; f < 3; ++f) {
    JsonParser *p = json_parser_new();
    JsonObject *o = parse_object(p, lines[2 * f]);
    const double t = json_object_get_double_member(o, "time");
    fail_unless(std::fabs(t - (double)GST_BUFFER_PTS(v[f]) / GST_SECOND) < 1e-6);
    g_object_unref(p);
  }
  g_strfreev(lines);
  free_all(v);
  g_unlink(tracker.c_str());
}
GST_END_TEST;

GST_START_TEST(test_issue_pipeline) {
  /* The issue's "done when" line: 100 lines of truth at 1920x1080. */
  const std::string out = tmp_file("sf-synth-t.jsonl");
  auto v = run("armsynthsrc num-buffers=100 ! video/x-raw,width=1920,height=1080 ! "
               "metajson location=" +
               out + " ! fakesink name=sink");
  fail_unless_equals_int((int)v.size(), 100);
  free_all(v);
  gchar *text = NULL;
  fail_unless(g_file_get_contents(out.c_str(), &text, NULL, NULL));
  gchar **lines = g_strsplit(text, "\n", -1);
  g_free(text);
  fail_unless_equals_int(g_strv_length(lines), 101);
  for (int i = 0; i < 100; ++i) {
    JsonParser *p = json_parser_new();
    JsonObject *o = parse_object(p, lines[i]);
    JsonObject *t = json_object_get_object_member(o, "truth");
    fail_unless(t != NULL);
    fail_unless_equals_int(json_object_get_int_member(t, "frame_number"), i);
    fail_unless_equals_int(json_array_get_length(json_object_get_array_member(t, "rings")), 3);
    g_object_unref(p);
  }
  g_strfreev(lines);
  g_unlink(out.c_str());
}
GST_END_TEST;

GST_START_TEST(test_loop_mode) {
  auto v = run("armsynthsrc num-buffers=7 loop-frames=3 seed=5 ! "
               "video/x-raw,format=UYVY,width=96,height=64 ! fakesink name=sink");
  fail_unless_equals_int((int)v.size(), 7);
  fail_unless(bytes_of(v[5]) == bytes_of(v[2]));
  fail_unless(bytes_of(v[4]) != bytes_of(v[2]));
  GstSfTruthMeta *t = gst_buffer_get_sf_truth_meta(v[5]);
  fail_unless_equals_int((int)t->frame_number, 5);
  fail_unless(t->mask != NULL);
  fail_unless_equals_uint64(GST_BUFFER_PTS(v[5]), 100 * GST_MSECOND);
  free_all(v);
}
GST_END_TEST;

GST_START_TEST(test_odd_sizes) {
  for (const char *caps : {"format=UYVY,width=321,height=241", "format=RGB,width=1,height=1",
                           "format=BGRx,width=2,height=3", "format=UYVY,width=1,height=1"}) {
    auto v = run(std::string("armsynthsrc num-buffers=2 ! video/x-raw,") + caps +
                 " ! fakesink name=sink");
    fail_unless_equals_int((int)v.size(), 2);
    GstSfTruthMeta *t = gst_buffer_get_sf_truth_meta(v[1]);
    fail_unless(t != NULL && t->mask != NULL);
    free_all(v);
  }
}
GST_END_TEST;

static Suite *armsynthsrc_suite(void) {
  Suite *s = suite_create("armsynthsrc");
  TCase *tc = tcase_create("general");
  tcase_set_timeout(tc, 120);
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_formats);
  tcase_add_test(tc, test_deterministic);
  tcase_add_test(tc, test_bad_scene);
  tcase_add_test(tc, test_arm_out_of_view);
  tcase_add_test(tc, test_side_streams);
  tcase_add_test(tc, test_live);
  tcase_add_test(tc, test_loop_mode);
  tcase_add_test(tc, test_odd_sizes);
  tcase_add_test(tc, test_issue_pipeline);
  return s;
}

GST_CHECK_MAIN(armsynthsrc);
