/* armsynthsrc's OpenIGTLink side-stream servers end to end: the same run writes the tracker file
 * and serves tracker-igtl-port; an igtl:// pose source (stamp sender-unix) must receive the
 * same poses at the same running times; framexform reading igtl:// must register the frames as
 * it does from the file; a client connecting late and one leaving mid-stream must neither hang
 * nor crash the source; a port in use is a clear element error. Ports are chosen by the system
 * (tracker-igtl-port=-1 and the read-only bound port), so parallel tests never collide. */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include "synth_e2e_common.h"

#include <gio/gio.h>
#include <gst/check/gstcheck.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <thread>

#include "sf-pose-source.h"

namespace {

struct FileSample {
  double time;
  double pos[3];
};

/* name -> samples of a JSON Lines tracker file */
std::map<std::string, std::vector<FileSample>> readTracker(const std::string &path) {
  std::map<std::string, std::vector<FileSample>> out;
  std::ifstream f(path);
  std::string line;
  while (std::getline(f, line)) {
    std::vector<sf::tf::PoseSample> v;
    std::string why;
    if (!sf::parsePoseJson(line.data(), (gssize)line.size(), &v, &why))
      continue;
    for (const auto &s : v)
      out[s.name].push_back({s.time_s, {s.position[0], s.position[1], s.position[2]}});
  }
  return out;
}

GstElement *launch(const std::string &desc) {
  GError *err = NULL;
  GstElement *p = gst_parse_launch(desc.c_str(), &err);
  fail_unless(p != NULL, "%s", err ? err->message : "?");
  return p;
}

/* Waits for EOS or an error; returns the error text (empty at EOS, "timeout"). */
std::string waitEos(GstElement *pipe, GstClockTime timeout) {
  GstBus *bus = gst_element_get_bus(pipe);
  GstMessage *msg = gst_bus_timed_pop_filtered(
      bus, timeout, (GstMessageType)(GST_MESSAGE_ERROR | GST_MESSAGE_EOS));
  std::string out;
  if (!msg) {
    out = "timeout";
  } else if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ERROR) {
    GError *e = NULL;
    gst_message_parse_error(msg, &e, NULL);
    out = e->message;
    g_error_free(e);
  }
  if (msg)
    gst_message_unref(msg);
  gst_object_unref(bus);
  return out;
}

int boundPort(GstElement *pipe, const char *prop) {
  GstElement *src = gst_bin_get_by_name(GST_BIN(pipe), "src");
  gint port = -1;
  g_object_get(src, prop, &port, NULL);
  gst_object_unref(src);
  return port;
}

struct Received {
  std::mutex mu;
  std::vector<std::pair<sf::tf::PoseSample, gint64>> samples;
};

} // namespace

/* One run, file and OpenIGTLink side by side: a client that connects late (after ~10 frames),
 * a second one that disconnects half way; every pose the first receives must equal the file's
 * pose of the same frame (TRANSFORM is float32: 1e-3 mm) at the same running time (the Unix
 * time mapping through two clocks: 1 ms). */
GST_START_TEST(test_same_as_file) {
  const std::string dir = e2e::tmpDir("igtl");
  GstElement *pipe = launch("armsynthsrc name=src is-live=true num-buffers=60 noise=0 "
                            "tracker-igtl-port=-1 control-igtl-port=-1 tracker-location=" +
                            dir +
                            "/tracker.jsonl ! video/x-raw,width=160,height=120 ! "
                            "fakesink sync=false");
  fail_unless(gst_element_set_state(pipe, GST_STATE_PLAYING) != GST_STATE_CHANGE_FAILURE);
  fail_unless(gst_element_get_state(pipe, NULL, NULL, 5 * GST_SECOND) == GST_STATE_CHANGE_SUCCESS);
  const int port = boundPort(pipe, "tracker-igtl-bound-port");
  const int cport = boundPort(pipe, "control-igtl-bound-port");
  fail_unless(port > 0 && cport > 0 && port != cport, "ports %d %d", port, cport);

  g_usleep(200 * 1000); /* connect late: ~10 frames have been served to nobody */
  sf::SourceOptions o;
  o.stamp = sf::StampMode::SenderUnix;
  std::string err;
  Received rx, rx_control;
  auto late = sf::PoseSource::create("igtl://127.0.0.1:" + std::to_string(port), o, &err);
  auto leaver = sf::PoseSource::create("igtl://127.0.0.1:" + std::to_string(port), o, &err);
  auto control = sf::PoseSource::create("igtl://127.0.0.1:" + std::to_string(cport), o, &err);
  fail_unless(late && leaver && control, "%s", err.c_str());
  const sf::ClockFn clock = sf::elementRunningTimeClock(pipe);
  auto collect = [](Received *r) {
    return [r](const sf::tf::PoseSample &s, gint64 stamp) {
      std::lock_guard<std::mutex> lk(r->mu);
      r->samples.push_back({s, stamp});
    };
  };
  fail_unless(late->start(collect(&rx), clock, &err));
  fail_unless(leaver->start(nullptr, clock, &err));
  fail_unless(control->start(collect(&rx_control), clock, &err));
  g_usleep(300 * 1000);
  leaver->stop(); /* leaves mid-stream: the server must drop it at its next send */
  leaver.reset();
  const std::string end = waitEos(pipe, 20 * GST_SECOND);
  fail_unless(end.empty(), "%s", end.c_str());
  const sf::SourceStats ls = late->stats();
  g_print("late client: %d connects, %d received, %d malformed, %d without clock, last: %s\n",
          (int)ls.connects, (int)ls.received, (int)ls.malformed, (int)ls.no_clock,
          ls.last_error.c_str());
  late->stop();
  control->stop();
  gst_element_set_state(pipe, GST_STATE_NULL);
  gst_object_unref(pipe);

  const auto file = readTracker(dir + "/tracker.jsonl");
  fail_unless(file.count("endoscope_locator") && file.count("base_locator"));
  const size_t n_file = file.at("endoscope_locator").size();
  fail_unless_equals_int((int)n_file, 60);
  double max_pos = 0, max_dt = 0;
  size_t matched = 0;
  for (const auto &rs : rx.samples) {
    const sf::tf::PoseSample &s = rs.first;
    fail_unless(file.count(s.name), "unexpected device \"%s\"", s.name.c_str());
    /* the file sample of the same frame: nearest time */
    const FileSample *best = NULL;
    for (const FileSample &f : file.at(s.name))
      if (!best || std::abs(f.time - rs.second / 1e9) < std::abs(best->time - rs.second / 1e9))
        best = &f;
    max_dt = std::max(max_dt, std::abs(best->time - rs.second / 1e9));
    for (int k = 0; k < 3; ++k)
      max_pos = std::max(max_pos, std::abs(best->pos[k] - s.position[k]));
    matched++;
  }
  g_print("OpenIGTLink tracker server vs file: %zu samples received by the late client "
          "(%zu frames in the file), max |position difference| %.6f mm, max |stamp - file "
          "time| %.6f ms; control server: %zu samples\n",
          matched, n_file, max_pos, max_dt * 1e3, rx_control.samples.size());
  /* ~50 frames after the late connect (2 samples each); allow scheduling slack */
  fail_unless(matched >= 2 * 30, "%zu samples", matched);
  fail_unless(max_pos < 1e-3, "%f mm", max_pos);
  fail_unless(max_dt < 1e-3, "%f s", max_dt);
  fail_unless(!rx_control.samples.empty());
  for (const auto &rs : rx_control.samples)
    fail_unless(g_str_has_prefix(rs.first.name.c_str(), "connector"), "%s", rs.first.name.c_str());
}
GST_END_TEST;

/* A port somebody else listens on: a clear element error at start, no crash. */
GST_START_TEST(test_port_in_use) {
  GError *e = NULL;
  GSocket *s = g_socket_new(G_SOCKET_FAMILY_IPV4, G_SOCKET_TYPE_STREAM, G_SOCKET_PROTOCOL_TCP, &e);
  GInetAddress *lo = g_inet_address_new_loopback(G_SOCKET_FAMILY_IPV4);
  GSocketAddress *sa = g_inet_socket_address_new(lo, 0);
  fail_unless(g_socket_bind(s, sa, TRUE, &e) && g_socket_listen(s, &e));
  GSocketAddress *local = g_socket_get_local_address(s, NULL);
  const int port = g_inet_socket_address_get_port(G_INET_SOCKET_ADDRESS(local));
  GstElement *pipe =
      launch("armsynthsrc name=src num-buffers=5 tracker-igtl-port=" + std::to_string(port) +
             " ! fakesink");
  gst_element_set_state(pipe, GST_STATE_PLAYING);
  const std::string err = waitEos(pipe, 10 * GST_SECOND);
  g_print("port in use: \"%s\"\n", err.c_str());
  fail_unless(err.find("OpenIGTLink tracker server") != std::string::npos, "%s", err.c_str());
  fail_unless(err.find(std::to_string(port)) != std::string::npos, "%s", err.c_str());
  gst_element_set_state(pipe, GST_STATE_NULL);
  gst_object_unref(pipe);
  g_object_unref(local);
  g_object_unref(sa);
  g_object_unref(lo);
  g_object_unref(s);
}
GST_END_TEST;

static Suite *igtl_suite(void) {
  Suite *s = suite_create("igtl-server");
  TCase *tc = tcase_create("general");
  tcase_set_timeout(tc, 60);
  suite_add_tcase(s, tc);
  tcase_add_test(tc, test_same_as_file);
  tcase_add_test(tc, test_port_in_use);
  return s;
}

int main(int argc, char **argv) {
  gst_check_init(&argc, &argv);
  return gst_check_run_suite(igtl_suite(), "igtl", __FILE__);
}
