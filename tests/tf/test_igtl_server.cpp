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

#include <array>
#include <algorithm>
#include <atomic>
#include <ctime>
#include <functional>
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <thread>

#include "sf-igtl-server.h"
#include "sf-pose-source.h"

#include <igtlMessageHeader.h>
#include <igtlTransformMessage.h>
#include <sys/socket.h>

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

/* ---- framexform reading igtl:// against the file side stream ---- */

/* Per frame (in stream order): ring index -> registered centre in sf_base, and the status. */
struct Registered {
  std::vector<std::map<int, std::array<double, 3>>> rings;
  std::vector<GstSfRegistrationStatus> status;
  double max_truth_err = 0;               /* registered vs truth (mm) */
  std::vector<GstSfDeviation> deviations; /* deviationsink's messages, in order */
  ~Registered() {
    for (auto &d : deviations)
      gst_sf_deviation_clear(&d);
  }
};

GstPadProbeReturn collectRegistered(GstPad *, GstPadProbeInfo *info, gpointer data) {
  Registered *r = (Registered *)data;
  GstBuffer *buf = GST_PAD_PROBE_INFO_BUFFER(info);
  GstSfDetectionMeta *m = gst_buffer_get_sf_detection_meta(buf);
  GstSfTruthMeta *t = gst_buffer_get_sf_truth_meta(buf);
  r->rings.emplace_back();
  r->status.push_back(m ? m->registration.status : GST_SF_REGISTRATION_NO_POSE);
  if (!m || !t || m->registration.status != GST_SF_REGISTRATION_OK)
    return GST_PAD_PROBE_OK;
  for (guint i = 0; i < m->rings->len; ++i) {
    const GstSfRing *g = &g_array_index(m->rings, GstSfRing, i);
    r->rings.back()[g->index] = {g->center_target[0], g->center_target[1], g->center_target[2]};
    double truth[3];
    e2e::truthToBase(t, g->center, truth);
    double e = 0;
    for (int k = 0; k < 3; ++k)
      e += std::pow(truth[k] - g->center_target[k], 2);
    r->max_truth_err = std::max(r->max_truth_err, std::sqrt(e));
  }
  return GST_PAD_PROBE_OK;
}

const char *kScene = "seed=7 num-buffers=100 noise=0 perturbation-mm=5 perturbation-start=0.6 "
                     "perturbation-end=1.4 ! video/x-raw,width=160,height=120 ! "
                     "identity name=conv ! framexform name=fx ";

/* Builds the pipeline, lets prepare() configure it (the source may already be started), runs
 * it to EOS and collects the registered rings. */
void runRegistration(Registered &r, const std::string &src_props, const std::string &sink_props,
                     const std::function<void(GstElement *)> &prepare) {
  GstElement *pipe = launch("armsynthsrc name=src " + src_props + " " + kScene +
                            " ! deviationsink name=out sync=false acceptable=2 "
                            "unacceptable=4 " +
                            sink_props);
  GstElement *conv = gst_bin_get_by_name(GST_BIN(pipe), "conv");
  GstElement *out = gst_bin_get_by_name(GST_BIN(pipe), "out");
  GstPad *cp = gst_element_get_static_pad(conv, "src");
  GstPad *op = gst_element_get_static_pad(out, "sink");
  gst_pad_add_probe(cp, GST_PAD_PROBE_TYPE_BUFFER, e2e::truthToDetections, NULL, NULL);
  gst_pad_add_probe(op, GST_PAD_PROBE_TYPE_BUFFER, collectRegistered, &r, NULL);
  gst_object_unref(cp);
  gst_object_unref(op);
  gst_object_unref(conv);
  gst_object_unref(out);
  prepare(pipe);
  fail_unless(gst_element_set_state(pipe, GST_STATE_PLAYING) != GST_STATE_CHANGE_FAILURE);
  GstBus *bus = gst_element_get_bus(pipe);
  while (true) {
    GstMessage *msg = gst_bus_timed_pop(bus, 30 * GST_SECOND);
    fail_unless(msg != NULL, "pipeline hung");
    const GstMessageType t = GST_MESSAGE_TYPE(msg);
    GstSfDeviation d;
    gst_sf_deviation_init(&d);
    if (t == GST_MESSAGE_ELEMENT && gst_sf_deviation_message_parse(msg, &d))
      r.deviations.push_back(d);
    if (t == GST_MESSAGE_ERROR) {
      GError *e = NULL;
      gst_message_parse_error(msg, &e, NULL);
      fail("pipeline error: %s", e->message);
    }
    gst_message_unref(msg);
    if (t == GST_MESSAGE_EOS)
      break;
  }
  gst_object_unref(bus);
  gst_element_set_state(pipe, GST_STATE_NULL);
  gst_object_unref(pipe);
}

void setConfig(GstElement *pipe, const std::string &path) {
  GstElement *fx = gst_bin_get_by_name(GST_BIN(pipe), "fx");
  g_object_set(fx, "config", path.c_str(), NULL);
  gst_object_unref(fx);
}

/* The same scene registered from the recorded file and from the live OpenIGTLink server (the
 * tree configuration armsynthsrc writes names igtl://127.0.0.1:PORT with stamp sender-unix):
 * ring centres in sf_base must agree to 0.01 mm (float32 TRANSFORM matrices: ~1e-4 mm; the
 * Unix time mapping: well under 1 ms at the scene's tracker speeds), frame by frame. */
GST_START_TEST(test_framexform_igtl_equals_file) {
  const std::string dir = e2e::tmpDir("igtl-fx");
  /* reference: record the tracker file, then replay it */
  const std::string rec = e2e::runToEos(
      "armsynthsrc seed=7 num-buffers=100 noise=0 perturbation-mm=5 perturbation-start=0.6 "
      "perturbation-end=1.4 tracker-location=" +
      dir + "/tracker.jsonl control-location=" + dir + "/control.jsonl tree-location=" + dir +
      "/tree.json ! video/x-raw,width=160,height=120 ! fakesink");
  fail_unless(rec.empty(), "%s", rec.c_str());
  Registered file, igtl;
  runRegistration(file, "", "control=file://" + dir + "/control.jsonl",
                  [&](GstElement *pipe) { setConfig(pipe, dir + "/tree.json"); });
  /* OpenIGTLink: live, so that the poses are served as the frames are made */
  runRegistration(
      igtl,
      "is-live=true tracker-igtl-port=-1 control-igtl-port=-1 tree-location=" + dir +
          "/igtl-tree.json",
      "control-stamp=sender-unix max-wait=200000000", [&](GstElement *pipe) {
        /* start the source first: its server's port goes into the tree it writes; the
         * pipeline is READY first so that going to PLAYING does not restart the source */
        fail_unless(gst_element_set_state(pipe, GST_STATE_READY) == GST_STATE_CHANGE_SUCCESS);
        GstElement *src = gst_bin_get_by_name(GST_BIN(pipe), "src");
        fail_unless(gst_element_set_state(src, GST_STATE_PAUSED) != GST_STATE_CHANGE_FAILURE);
        gint port = -1;
        gint cport = -1;
        g_object_get(src, "tracker-igtl-bound-port", &port, "control-igtl-bound-port", &cport,
                     NULL);
        gst_object_unref(src);
        fail_unless(port > 0 && cport > 0);
        GstElement *dev = gst_bin_get_by_name(GST_BIN(pipe), "out");
        /* a base sink starts at NULL -> READY: restart it with its source */
        gst_element_set_state(dev, GST_STATE_NULL);
        g_object_set(dev, "control", ("igtl://127.0.0.1:" + std::to_string(cport)).c_str(), NULL);
        fail_unless(gst_element_set_state(dev, GST_STATE_READY) == GST_STATE_CHANGE_SUCCESS);
        gst_object_unref(dev);
        const std::string tree = e2e::readFile(dir + "/igtl-tree.json");
        fail_unless(tree.find("igtl://127.0.0.1:" + std::to_string(port)) != std::string::npos,
                    "%s", tree.c_str());
        fail_unless(tree.find("sender-unix") != std::string::npos);
        setConfig(pipe, dir + "/igtl-tree.json");
        GstElement *fx = gst_bin_get_by_name(GST_BIN(pipe), "fx");
        g_object_set(fx, "max-wait", (guint64)(200 * GST_MSECOND), NULL);
        gst_object_unref(fx);
      });
  fail_unless_equals_int((int)file.status.size(), 100);
  fail_unless_equals_int((int)igtl.status.size(), 100);
  int ok_file = 0, ok_igtl = 0, both = 0, rings = 0;
  double max_diff = 0;
  for (size_t f = 0; f < 100; ++f) {
    ok_file += file.status[f] == GST_SF_REGISTRATION_OK;
    ok_igtl += igtl.status[f] == GST_SF_REGISTRATION_OK;
    if (file.status[f] != GST_SF_REGISTRATION_OK || igtl.status[f] != GST_SF_REGISTRATION_OK)
      continue;
    both++;
    fail_unless_equals_int((int)file.rings[f].size(), (int)igtl.rings[f].size());
    for (const auto &kv : file.rings[f]) {
      fail_unless(igtl.rings[f].count(kv.first));
      const auto &a = kv.second, &b = igtl.rings[f].at(kv.first);
      max_diff = std::max(max_diff, std::sqrt(std::pow(a[0] - b[0], 2) + std::pow(a[1] - b[1], 2) +
                                              std::pow(a[2] - b[2], 2)));
      rings++;
    }
  }
  g_print("framexform, file vs OpenIGTLink tracker: %d/100 vs %d/100 frames registered, %d in "
          "both (%d ring centres), max ring centre difference %.6f mm; vs truth: file %.6f mm, "
          "OpenIGTLink %.6f mm\n",
          ok_file, ok_igtl, both, rings, max_diff, file.max_truth_err, igtl.max_truth_err);
  fail_unless_equals_int(ok_file, 100);
  /* the first frame may come before the client's first pose */
  fail_unless(ok_igtl >= 98, "%d", ok_igtl);
  fail_unless(rings > 100);
  fail_unless(max_diff < 0.01, "%f mm", max_diff);
  fail_unless(igtl.max_truth_err < 0.5, "%f mm", igtl.max_truth_err);

  /* deviationsink: the control model over OpenIGTLink gives the same decisions */
  fail_unless_equals_int((int)file.deviations.size(), 100);
  fail_unless_equals_int((int)igtl.deviations.size(), 100);
  int same_status = 0, compared = 0, alarms = 0;
  double max_dev_diff = 0;
  for (size_t f = 0; f < 100; ++f) {
    const GstSfDeviation &a = file.deviations[f], &b = igtl.deviations[f];
    if (a.status == GST_SF_DEVIATION_UNKNOWN || b.status == GST_SF_DEVIATION_UNKNOWN)
      continue;
    compared++;
    same_status += a.status == b.status;
    if (a.status != b.status)
      g_print("frame %zu: file %s %.4f mm, OpenIGTLink %s %.4f mm (%s)\n", f,
              gst_sf_deviation_status_to_string(a.status), a.max_deviation_mm,
              gst_sf_deviation_status_to_string(b.status), b.max_deviation_mm,
              b.reason ? b.reason : "");
    alarms += a.status == GST_SF_DEVIATION_ALARM;
    max_dev_diff = std::max(max_dev_diff, std::abs(a.max_deviation_mm - b.max_deviation_mm));
  }
  g_print("deviationsink, file vs OpenIGTLink control model: %d frames compared, same status "
          "in %d (%d alarms), max deviation difference %.6f mm\n",
          compared, same_status, alarms, max_dev_diff);
  fail_unless(compared >= 98, "%d", compared);
  fail_unless(alarms > 10, "%d", alarms); /* the scripted force is seen */
  fail_unless_equals_int(same_status, compared);
  fail_unless(max_dev_diff < 0.01, "%f mm", max_dev_diff);
}
GST_END_TEST;

/* The server alone: a client that does not read fills its socket; sends must not block (the
 * batches for it are dropped whole), and when it reads again every message it gets must unpack
 * (CRC) in step: no batch is ever cut. */
static bool recvAll(GSocket *s, void *buf, gsize n) {
  gsize got = 0;
  while (got < n) {
    const gssize r = g_socket_receive(s, (gchar *)buf + got, n - got, NULL, NULL);
    if (r <= 0)
      return false;
    got += (gsize)r;
  }
  return true;
}

GST_START_TEST(test_slow_client_never_blocks) {
  sf::IgtlPoseServer server;
  std::string err;
  fail_unless(server.start(0, &err), "%s", err.c_str());
  GSocket *c =
      g_socket_new(G_SOCKET_FAMILY_IPV4, G_SOCKET_TYPE_STREAM, G_SOCKET_PROTOCOL_TCP, NULL);
  g_socket_set_option(c, SOL_SOCKET, SO_RCVBUF, 4096, NULL);
  GInetAddress *lo = g_inet_address_new_loopback(G_SOCKET_FAMILY_IPV4);
  GSocketAddress *sa = g_inet_socket_address_new(lo, (guint16)server.port());
  fail_unless(g_socket_connect(c, sa, NULL, NULL));
  for (int i = 0; i < 200 && server.stats().clients == 0; ++i)
    g_usleep(5000);
  fail_unless_equals_int(server.stats().clients, 1);
  std::vector<sf::IgtlTransform> batch(20);
  for (size_t i = 0; i < batch.size(); ++i) {
    batch[i].device = "connector" + std::to_string(i);
    for (int k = 0; k < 16; ++k)
      batch[i].matrix[k] = k % 5 == 0 ? 1.0 : 0.0;
    batch[i].matrix[3] = (double)i;
    batch[i].unix_time = 1.0e9 + i;
  }
  /* phase 1: nobody reads (about 10 MB offered) */
  double max_ms = 0;
  std::vector<double> cpu_us;
  for (int f = 0; f < 5000; ++f) {
    const auto t0 = std::chrono::steady_clock::now();
    timespec c0, c1;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
    server.send(batch);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
    cpu_us.push_back((c1.tv_sec - c0.tv_sec) * 1e6 + (c1.tv_nsec - c0.tv_nsec) * 1e-3);
    max_ms = std::max(
        max_ms,
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  const sf::IgtlServerStats st1 = server.stats();
  std::sort(cpu_us.begin(), cpu_us.end());
  /* phase 2: the client reads and checks every message while frames keep coming */
  std::atomic<int> ok{0}, bad{0};
  std::thread reader([&] {
    while (true) {
      igtl::MessageHeader::Pointer h = igtl::MessageHeader::New();
      h->InitPack();
      if (!recvAll(c, h->GetPackPointer(), h->GetPackSize()))
        return;
      h->Unpack();
      igtl::TransformMessage::Pointer m = igtl::TransformMessage::New();
      m->SetMessageHeader(h);
      m->AllocatePack();
      if (std::string(h->GetDeviceType()) != "TRANSFORM" ||
          !recvAll(c, m->GetPackBodyPointer(), m->GetPackBodySize())) {
        bad++;
        return;
      }
      if (m->Unpack(1) & igtl::MessageHeader::UNPACK_BODY)
        ok++;
      else
        bad++;
    }
  });
  for (int f = 0; f < 300; ++f) {
    server.send(batch);
    g_usleep(2000);
  }
  const sf::IgtlServerStats st2 = server.stats();
  server.stop(); /* closes the client: the reader sees the end */
  reader.join();
  g_print("slow client: phase 1 %" G_GUINT64_FORMAT " batches sent, %" G_GUINT64_FORMAT
          " dropped, longest send %.3f ms wall; thread CPU per send of 20 transforms: best "
          "%.1f us, median %.1f us, max %.1f us; after it reads: %d messages in step, %d bad, "
          "%" G_GUINT64_FORMAT " dropped in all\n",
          st1.frames_sent, st1.frames_dropped, max_ms, cpu_us.front(), cpu_us[cpu_us.size() / 2],
          cpu_us.back(), ok.load(), bad.load(), st2.frames_dropped);
  fail_unless(st1.frames_dropped > 0);
  fail_unless_equals_int(bad.load(), 0);
  /* everything queued before the close: the batches sent, minus at most the one cut by stop() */
  fail_unless(ok.load() >= 20 * ((int)st2.frames_sent - 1), "%d of %d", ok.load(),
              20 * (int)st2.frames_sent);
  fail_unless(max_ms < 100, "%f ms", max_ms); /* a blocking send would never return */
  g_object_unref(sa);
  g_object_unref(lo);
  g_object_unref(c);
}
GST_END_TEST;

/* The same port for both streams: one server, one client gets the locators and the connectors.
 * The port is found free by binding port 0 and closing it (a tiny window for a collision). */
GST_START_TEST(test_one_port_both_streams) {
  GSocket *probe =
      g_socket_new(G_SOCKET_FAMILY_IPV4, G_SOCKET_TYPE_STREAM, G_SOCKET_PROTOCOL_TCP, NULL);
  GInetAddress *lo = g_inet_address_new_loopback(G_SOCKET_FAMILY_IPV4);
  GSocketAddress *sa = g_inet_socket_address_new(lo, 0);
  fail_unless(g_socket_bind(probe, sa, TRUE, NULL));
  GSocketAddress *local = g_socket_get_local_address(probe, NULL);
  const int port = g_inet_socket_address_get_port(G_INET_SOCKET_ADDRESS(local));
  g_object_unref(local);
  g_object_unref(sa);
  g_object_unref(lo);
  g_object_unref(probe);
  GstElement *pipe = launch("armsynthsrc name=src is-live=true num-buffers=40 tracker-igtl-port=" +
                            std::to_string(port) + " control-igtl-port=" + std::to_string(port) +
                            " ! video/x-raw,width=160,height=120 ! fakesink sync=false");
  fail_unless(gst_element_set_state(pipe, GST_STATE_PLAYING) != GST_STATE_CHANGE_FAILURE);
  gst_element_get_state(pipe, NULL, NULL, 5 * GST_SECOND);
  fail_unless_equals_int(boundPort(pipe, "tracker-igtl-bound-port"), port);
  fail_unless_equals_int(boundPort(pipe, "control-igtl-bound-port"), port);
  sf::SourceOptions o;
  o.stamp = sf::StampMode::SenderUnix;
  std::string err;
  auto client = sf::PoseSource::create("igtl://127.0.0.1:" + std::to_string(port), o, &err);
  Received rx;
  fail_unless(client->start(
      [&rx](const sf::tf::PoseSample &s, gint64 stamp) {
        std::lock_guard<std::mutex> lk(rx.mu);
        rx.samples.push_back({s, stamp});
      },
      sf::elementRunningTimeClock(pipe), &err));
  const std::string end = waitEos(pipe, 20 * GST_SECOND);
  fail_unless(end.empty(), "%s", end.c_str());
  client->stop();
  gst_element_set_state(pipe, GST_STATE_NULL);
  gst_object_unref(pipe);
  int locators = 0, connectors = 0;
  for (const auto &rs : rx.samples) {
    locators += rs.first.name == "endoscope_locator" || rs.first.name == "base_locator";
    connectors += g_str_has_prefix(rs.first.name.c_str(), "connector");
  }
  g_print("one port for both streams: %d locator and %d connector samples\n", locators, connectors);
  fail_unless(locators > 20 && connectors > 20, "%d %d", locators, connectors);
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
  tcase_add_test(tc, test_framexform_igtl_equals_file);
  tcase_add_test(tc, test_slow_client_never_blocks);
  tcase_add_test(tc, test_one_port_both_streams);
  tcase_add_test(tc, test_port_in_use);
  return s;
}

int main(int argc, char **argv) {
  gst_check_init(&argc, &argv);
  return gst_check_run_suite(igtl_suite(), "igtl", __FILE__);
}
