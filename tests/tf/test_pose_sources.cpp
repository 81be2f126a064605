/* Tests of the pose sources (udp://, file://, igtl://), the JSON sample parser (with fuzzing)
 * and the transformation-tree configuration (gst/common/sf-pose-source.cpp, sf-tree-config.cpp). */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <gtest/gtest.h>

#include <gio/gio.h>
#include <glib/gstdio.h>

#include "sf-pose-source.h"
#include "sf-tree-config.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <mutex>
#include <random>
#include <thread>

#if HAVE_IGTL
#include <igtlPositionMessage.h>
#include <igtlServerSocket.h>
#include <igtlStatusMessage.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>
#endif

using namespace sf;

namespace {

struct Collector {
  std::mutex mu;
  std::vector<std::pair<tf::PoseSample, gint64>> got;
  SampleFn fn() {
    return [this](const tf::PoseSample &s, gint64 stamp) {
      std::lock_guard<std::mutex> lk(mu);
      got.push_back({s, stamp});
    };
  }
  size_t size() {
    std::lock_guard<std::mutex> lk(mu);
    return got.size();
  }
  bool waitFor(size_t n, double seconds = 5.0) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (size() < n && std::chrono::steady_clock::now() < end)
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    return size() >= n;
  }
};

std::string tmpPath(const char *name) {
  static std::string dir;
  if (dir.empty()) {
    gchar *d = g_dir_make_tmp("sf-tf-XXXXXX", nullptr);
    dir = d;
    g_free(d);
  }
  return dir + "/" + name;
}

void writeFile(const std::string &path, const std::string &text) {
  std::ofstream f(path);
  f << text;
}

const char *kSample = "{\"name\": \"endoscope_locator\", \"parent\": \"tracker\", \"time\": 1.240, "
                      "\"position\": [12.5, -3.0, 410.2], \"quaternion\": [1, 0, 0, 0]}";

} // namespace

TEST(PoseJson, ContractSample) {
  std::vector<tf::PoseSample> v;
  std::string why;
  ASSERT_TRUE(parsePoseJson(kSample, -1, &v, &why)) << why;
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v[0].name, "endoscope_locator");
  EXPECT_EQ(v[0].parent, "tracker");
  EXPECT_DOUBLE_EQ(v[0].time_s, 1.24);
  EXPECT_DOUBLE_EQ(v[0].position[2], 410.2);
  EXPECT_TRUE(v[0].valid);
  const char *arr = "[{\"name\": \"a\", \"parent\": \"tracker\", \"time\": 2, \"matrix\": "
                    "[0,-1,0,10, 1,0,0,20, 0,0,1,30, 0,0,0,1], \"valid\": false, \"seq\": 7},"
                    "{\"name\": \"connector2\", \"parent\": \"sf_base\", \"position\": [1,2,3],"
                    " \"quaternion\": [0,0,0,1], \"normal\": [0,0,1]}]";
  v.clear();
  ASSERT_TRUE(parsePoseJson(arr, -1, &v, &why)) << why;
  ASSERT_EQ(v.size(), 2u);
  EXPECT_TRUE(v[0].has_matrix);
  EXPECT_FALSE(v[0].valid);
  EXPECT_EQ(v[0].seq, 7);
  EXPECT_DOUBLE_EQ(v[0].position[1], 20.0);
  EXPECT_FALSE(v[1].has_time);
  EXPECT_TRUE(v[1].has_normal);
  tf::Pose p;
  EXPECT_TRUE(tf::samplePose(v[0], &p, &why)) << why;
}

TEST(PoseJson, Rejects) {
  const char *bad[] = {
      "",
      "{",
      "[]",
      "null",
      "42",
      "\"x\"",
      "{\"name\": \"a\"}",
      "{\"name\": \"a\", \"parent\": \"b\", \"position\": [1,2], \"quaternion\": [1,0,0,0]}",
      "{\"name\": \"a\", \"parent\": \"b\", \"position\": [1,2,3]}",
      "{\"name\": 3, \"parent\": \"b\", \"position\": [1,2,3], \"quaternion\": [1,0,0,0]}",
      "{\"name\": \"a\", \"parent\": \"b\", \"position\": [1,\"2\",3], \"quaternion\": [1,0,0,0]}",
      "{\"name\": \"a\", \"parent\": \"b\", \"time\": \"now\", \"position\": [1,2,3], "
      "\"quaternion\": [1,0,0,0]}",
      "{\"name\": \"a\", \"parent\": \"b\", \"valid\": 1, \"position\": [1,2,3], \"quaternion\": "
      "[1,0,0,0]}",
      "{\"name\": \"\", \"parent\": \"b\", \"position\": [1,2,3], \"quaternion\": [1,0,0,0]}",
      "[{\"name\": \"a\", \"parent\": \"b\", \"position\": [1,2,3], \"quaternion\": [1,0,0,0]}, 5]",
  };
  for (const char *b : bad) {
    std::vector<tf::PoseSample> v;
    std::string why;
    EXPECT_FALSE(parsePoseJson(b, -1, &v, &why)) << b;
    EXPECT_TRUE(v.empty());
    EXPECT_FALSE(why.empty());
  }
  /* parses, but the pose itself is invalid: rejected at insertion */
  std::vector<tf::PoseSample> v;
  std::string why;
  ASSERT_TRUE(parsePoseJson("{\"name\": \"a\", \"parent\": \"b\", \"position\": [1,2,3], "
                            "\"quaternion\": [2,0,0,0]}",
                            -1, &v, &why));
  tf::Pose p;
  EXPECT_FALSE(tf::samplePose(v[0], &p, &why));
}

TEST(PoseJson, Fuzz) {
  std::mt19937 rng(12345);
  std::vector<tf::PoseSample> v;
  std::string why;
  int accepted = 0;
  for (int i = 0; i < 20000; ++i) {
    std::string d(1 + rng() % 300, '\0');
    for (char &c : d)
      c = char(rng() & 0xff);
    v.clear();
    if (parsePoseJson(d.data(), d.size(), &v, &why))
      accepted++;
  }
  EXPECT_EQ(accepted, 0);
  /* mutations of a valid datagram: flips, truncation, duplication */
  const std::string base = kSample;
  for (int i = 0; i < 20000; ++i) {
    std::string d = base;
    const int op = rng() % 3;
    if (op == 0) {
      for (int k = 0; k < 1 + int(rng() % 4); ++k)
        d[rng() % d.size()] = char(rng() & 0xff);
    } else if (op == 1) {
      d.resize(rng() % d.size());
    } else {
      d.insert(rng() % d.size(), d.substr(rng() % d.size(), rng() % 20));
    }
    v.clear();
    if (parsePoseJson(d.data(), d.size(), &v, &why)) {
      for (const auto &s : v) {
        tf::Pose p;
        if (tf::samplePose(s, &p, &why)) {
          EXPECT_TRUE(p.t.allFinite());
          EXPECT_NEAR(p.q.norm(), 1.0, 1e-9);
        }
      }
    }
  }
}

static ClockFn fakeClock(gint64 *now) {
  return [now]() { return (GstClockTime)*now; };
}

TEST(UdpSource, ReceivesAndCountsMalformed) {
  std::string err;
  SourceOptions o;
  o.stamp = StampMode::Arrival;
  auto src = PoseSource::create("udp://127.0.0.1:0", o, &err);
  ASSERT_TRUE(src) << err;
  Collector c;
  gint64 now = 5 * GST_SECOND;
  ASSERT_TRUE(src->start(c.fn(), fakeClock(&now), &err)) << err;
  const int port = src->boundPort();
  ASSERT_GT(port, 0);

  GSocket *tx =
      g_socket_new(G_SOCKET_FAMILY_IPV4, G_SOCKET_TYPE_DATAGRAM, G_SOCKET_PROTOCOL_UDP, nullptr);
  GInetAddress *lo = g_inet_address_new_loopback(G_SOCKET_FAMILY_IPV4);
  GSocketAddress *dst = g_inet_socket_address_new(lo, port);
  auto send = [&](const std::string &d) {
    g_socket_send_to(tx, dst, d.data(), d.size(), nullptr, nullptr);
  };
  std::mt19937 rng(99);
  for (int i = 0; i < 200; ++i) {
    std::string junk(1 + rng() % 500, '\0');
    for (char &ch : junk)
      ch = char(rng() & 0xff);
    send(junk);
    /* pace the sender so the socket's receive buffer never overflows (loopback drops then) */
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    while (src->stats().malformed < guint64(i + 1) && std::chrono::steady_clock::now() < end)
      std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  send(kSample);
  send(std::string("[") + kSample + "," + kSample + "]");
  ASSERT_TRUE(c.waitFor(3));
  /* all datagrams have been processed once the last valid one is seen (UDP on loopback keeps
   * order), so the junk is counted by now */
  const SourceStats st = src->stats();
  EXPECT_EQ(st.received, 3u);
  EXPECT_EQ(st.malformed, 200u);
  EXPECT_EQ(c.got[0].second, 5 * (gint64)GST_SECOND); /* stamped by arrival */
  src->stop();
  src->stop();
  g_object_unref(dst);
  g_object_unref(lo);
  g_object_unref(tx);
}

TEST(UdpSource, SenderStampAndBadAddresses) {
  std::string err;
  SourceOptions o; /* auto: sender time for udp */
  o.clock_offset_ns = 10 * GST_MSECOND;
  auto src = PoseSource::create("udp://0", o, &err);
  ASSERT_TRUE(src) << err;
  Collector c;
  gint64 now = 0;
  ASSERT_TRUE(src->start(c.fn(), fakeClock(&now), &err)) << err;
  GSocket *tx =
      g_socket_new(G_SOCKET_FAMILY_IPV4, G_SOCKET_TYPE_DATAGRAM, G_SOCKET_PROTOCOL_UDP, nullptr);
  GInetAddress *lo = g_inet_address_new_loopback(G_SOCKET_FAMILY_IPV4);
  GSocketAddress *dst = g_inet_socket_address_new(lo, src->boundPort());
  g_socket_send_to(tx, dst, kSample, strlen(kSample), nullptr, nullptr);
  ASSERT_TRUE(c.waitFor(1));
  EXPECT_EQ(c.got[0].second, (gint64)(1240 + 10) * (gint64)GST_MSECOND);
  src->stop();
  g_object_unref(dst);
  g_object_unref(lo);
  g_object_unref(tx);

  for (const char *bad : {"udp://127.0.0.1:99999", "udp://127.0.0.1:x", "tcp://1.2.3.4:5",
                          "igtl://:18944", "udp://[::1", "file://"}) {
    EXPECT_FALSE(PoseSource::create(bad, o, &err)) << bad;
    EXPECT_FALSE(err.empty());
  }
  auto nohost = PoseSource::create("udp://no.such.host:5000", o, &err);
  ASSERT_TRUE(nohost);
  Collector c2;
  EXPECT_FALSE(nohost->start(c2.fn(), fakeClock(&now), &err));
  EXPECT_NE(err.find("numeric"), std::string::npos);
}

TEST(FileSource, ReplaysJsonLinesAndCsvByTime) {
  const std::string jl = tmpPath("replay.jsonl");
  std::string text = "# comment\n";
  for (int i = 0; i < 100; ++i)
    text += "{\"name\": \"endoscope_locator\", \"parent\": \"tracker\", \"time\": " +
            std::to_string(i * 0.1) + ", \"position\": [" + std::to_string(i) +
            ", 0, 0], \"quaternion\": [1, 0, 0, 0]}\n";
  text += "this line is broken\n";
  text += "{\"name\": \"x\", \"parent\": \"tracker\", \"position\": [0,0,0], \"quaternion\": "
          "[1,0,0,0]}\n";
  writeFile(jl, text);
  std::string err;
  auto src = PoseSource::create("file://" + jl, SourceOptions(), &err);
  ASSERT_TRUE(src) << err;
  Collector c;
  gint64 now = 0;
  ASSERT_TRUE(src->start(c.fn(), fakeClock(&now), &err)) << err;
  src->poll(0);
  EXPECT_EQ(c.size(), 11u); /* 0.0 .. 1.0 s: one second of look-ahead */
  src->poll(2 * GST_SECOND);
  EXPECT_EQ(c.size(), 31u);
  src->poll(100 * GST_SECOND);
  EXPECT_EQ(c.size(), 100u);
  EXPECT_EQ(src->stats().malformed, 2u); /* the broken line and the one without time */
  EXPECT_EQ(c.got[42].second, 4200 * (gint64)GST_MSECOND);

  const std::string csv = tmpPath("replay.csv");
  writeFile(csv,
            "time,name,parent,x,y,z,qw,qx,qy,qz,valid\n0.5,base_locator,tracker,1,2,3,1,0,0,0,1\n"
            "0.6,base_locator,tracker,1,2,3,1,0,0,0,0\n");
  auto csrc = PoseSource::create("file://" + csv, SourceOptions(), &err);
  Collector c2;
  ASSERT_TRUE(csrc->start(c2.fn(), fakeClock(&now), &err)) << err;
  csrc->poll(GST_SECOND);
  ASSERT_EQ(c2.size(), 2u);
  EXPECT_FALSE(c2.got[1].first.valid);

  auto missing = PoseSource::create("file:///nonexistent/tracker.jsonl", SourceOptions(), &err);
  ASSERT_TRUE(missing);
  EXPECT_FALSE(missing->start(c2.fn(), fakeClock(&now), &err));
  EXPECT_NE(err.find("/nonexistent/tracker.jsonl"), std::string::npos);
  SourceOptions arrival;
  arrival.stamp = StampMode::Arrival;
  auto wrong = PoseSource::create("file://" + csv, arrival, &err);
  EXPECT_FALSE(wrong->start(c2.fn(), fakeClock(&now), &err));
}

#if HAVE_IGTL
namespace {
/* A tracker server written with the same library: sends TRANSFORM, POSITION and TDATA. */
struct IgtlServer {
  igtl::ServerSocket::Pointer server = igtl::ServerSocket::New();
  int port = 0;
  bool open() {
    std::mt19937 rng(std::random_device{}());
    for (int i = 0; i < 50; ++i) {
      port = 20000 + int(rng() % 30000);
      if (server->CreateServer(port) == 0)
        return true;
    }
    return false;
  }
  static void matrix(igtl::Matrix4x4 &m, double angle_deg, float x, float y, float z) {
    igtl::IdentityMatrix(m);
    const float c = float(std::cos(angle_deg * M_PI / 180)),
                s = float(std::sin(angle_deg * M_PI / 180));
    m[0][0] = c;
    m[0][1] = -s;
    m[1][0] = s;
    m[1][1] = c;
    m[0][3] = x;
    m[1][3] = y;
    m[2][3] = z;
  }
  void sendAll(igtl::ClientSocket::Pointer &sock) {
    igtl::TimeStamp::Pointer ts = igtl::TimeStamp::New();
    ts->SetTime(1700000000.25);
    igtl::TransformMessage::Pointer t = igtl::TransformMessage::New();
    t->SetDeviceName("EndoscopeToTracker");
    igtl::Matrix4x4 m;
    matrix(m, 30, 10, 20, 1000);
    t->SetMatrix(m);
    t->SetTimeStamp(ts);
    t->Pack();
    sock->Send(t->GetPackPointer(), t->GetPackSize());
    /* an unknown message type in between must be skipped */
    igtl::StatusMessage::Pointer st = igtl::StatusMessage::New();
    st->SetDeviceName("Status");
    st->SetCode(igtl::StatusMessage::STATUS_OK);
    st->SetStatusString("fine");
    st->Pack();
    sock->Send(st->GetPackPointer(), st->GetPackSize());
    igtl::PositionMessage::Pointer p = igtl::PositionMessage::New();
    p->SetDeviceName("BaseToTracker");
    p->SetPackType(igtl::PositionMessage::ALL);
    p->SetPosition(1.f, 2.f, 1500.f);
    const float h = float(std::sqrt(0.5));
    p->SetQuaternion(0.f, 0.f, h, h); /* ox oy oz w: 90 deg about z */
    p->Pack();
    sock->Send(p->GetPackPointer(), p->GetPackSize());
    igtl::TrackingDataMessage::Pointer td = igtl::TrackingDataMessage::New();
    td->SetDeviceName("Tracker");
    for (int i = 0; i < 2; ++i) {
      igtl::TrackingDataElement::Pointer el = igtl::TrackingDataElement::New();
      el->SetName(i == 0 ? "endoscope_locator" : "base_locator");
      el->SetType(igtl::TrackingDataElement::TYPE_6D);
      igtl::Matrix4x4 mm;
      matrix(mm, 10.0 * i, 100.f * i, 0, 1200);
      el->SetMatrix(mm);
      td->AddTrackingDataElement(el);
    }
    td->Pack();
    sock->Send(td->GetPackPointer(), td->GetPackSize());
  }
};
} // namespace

TEST(IgtlSource, TransformPositionTdataAndReconnect) {
  IgtlServer srv;
  ASSERT_TRUE(srv.open());
  std::string err;
  SourceOptions o; /* auto = arrival for OpenIGTLink */
  auto src = PoseSource::create("igtl://127.0.0.1:" + std::to_string(srv.port), o, &err);
  ASSERT_TRUE(src) << err;
  Collector c;
  gint64 now = 7 * GST_SECOND;
  ASSERT_TRUE(src->start(c.fn(), fakeClock(&now), &err));
  for (int round = 0; round < 2; ++round) {
    igtl::ClientSocket::Pointer sock = srv.server->WaitForConnection(5000);
    ASSERT_TRUE(sock.IsNotNull()) << "client did not (re)connect";
    srv.sendAll(sock);
    ASSERT_TRUE(c.waitFor(4 * (round + 1)));
    sock->CloseSocket(); /* the client must reconnect */
  }
  std::lock_guard<std::mutex> lk(c.mu);
  const tf::PoseSample &t = c.got[0].first;
  EXPECT_EQ(t.name, "EndoscopeToTracker");
  EXPECT_TRUE(t.has_matrix);
  EXPECT_NEAR(t.matrix[3], 10.0, 1e-5);
  EXPECT_NEAR(t.matrix[11], 1000.0, 1e-4);
  EXPECT_NEAR(t.matrix[1], -0.5, 1e-6);
  EXPECT_TRUE(t.has_time);
  EXPECT_NEAR(t.time_s, 1700000000.25, 1e-3);
  EXPECT_EQ(c.got[0].second, 7 * (gint64)GST_SECOND);
  const tf::PoseSample &p = c.got[1].first;
  EXPECT_EQ(p.name, "BaseToTracker");
  tf::Pose pose;
  ASSERT_TRUE(tf::samplePose(p, &pose, &err)) << err;
  EXPECT_NEAR(pose.q.w(), std::sqrt(0.5), 1e-6);
  EXPECT_NEAR(pose.q.z(), std::sqrt(0.5), 1e-6);
  EXPECT_NEAR(pose.t.z(), 1500.0, 1e-4);
  EXPECT_EQ(c.got[2].first.name, "endoscope_locator");
  EXPECT_EQ(c.got[3].first.name, "base_locator");
  ASSERT_TRUE(tf::samplePose(c.got[3].first, &pose, &err)) << err;
  EXPECT_NEAR(pose.t.x(), 100.0, 1e-4);
  EXPECT_GE(src->stats().connects, 2u);
  EXPECT_EQ(src->stats().malformed, 0u);
}

TEST(IgtlSource, NeverConnectsStopsPromptly) {
  IgtlServer probe;
  ASSERT_TRUE(probe.open());
  const int port = probe.port;
  probe.server->CloseSocket(); /* nothing listens there now */
  std::string err;
  auto src = PoseSource::create("igtl://127.0.0.1:" + std::to_string(port), SourceOptions(), &err);
  ASSERT_TRUE(src);
  Collector c;
  gint64 now = 0;
  ASSERT_TRUE(src->start(c.fn(), fakeClock(&now), &err));
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  const SourceStats st = src->stats();
  EXPECT_FALSE(st.connected);
  EXPECT_EQ(st.connects, 0u);
  EXPECT_NE(st.last_error.find("cannot connect"), std::string::npos) << st.last_error;
  const auto t0 = std::chrono::steady_clock::now();
  src->stop();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
}

TEST(IgtlSource, GarbageStreamDoesNotCrash) {
  IgtlServer srv;
  ASSERT_TRUE(srv.open());
  std::string err;
  auto src =
      PoseSource::create("igtl://127.0.0.1:" + std::to_string(srv.port), SourceOptions(), &err);
  Collector c;
  gint64 now = 0;
  ASSERT_TRUE(src->start(c.fn(), fakeClock(&now), &err));
  igtl::ClientSocket::Pointer sock = srv.server->WaitForConnection(5000);
  ASSERT_TRUE(sock.IsNotNull());
  std::mt19937 rng(5);
  std::vector<char> junk(20000);
  for (char &ch : junk)
    ch = char(rng() & 0xff);
  sock->Send(junk.data(), int(junk.size()));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  sock->CloseSocket();
  src->stop();
  /* random bytes decode as headers with random types and sizes: dropped, nothing delivered
   * unless a CRC-checked body happened to decode (practically never) */
  EXPECT_EQ(c.size(), 0u);
}
#endif

static const char *kConfig = R"({
  "frames": ["tracker", "endoscope_locator", "camera", "base_locator", "sf_base"],
  "static": [
    {"parent": "endoscope_locator", "child": "camera", "position": [1, 2, 3], "quaternion": [1, 0, 0, 0]},
    {"parent": "base_locator", "child": "sf_base", "matrix": [1,0,0,5, 0,1,0,6, 0,0,1,7, 0,0,0,1]}
  ],
  "moving": [
    {"parent": "tracker", "child": "endoscope_locator", "source": "udp://127.0.0.1:0", "latency_ms": 40},
    {"parent": "tracker", "child": "base_locator", "source": "file://tracker.jsonl", "device": "BaseToTracker"}
  ],
  "measurement_volume": {"type": "box", "min": [-400, -400, 900], "max": [400, 400, 2400]},
  "locators": [{"name": "endo", "marker_diameter_mm": 10,
                "markers": [[0,0,0],[60,0,0],[0,50,0],[25,20,40]]}]
})";

TEST(TreeConfig, ParsesTheContract) {
  TreeConfig cfg;
  std::string err;
  ASSERT_TRUE(parseTreeConfig(kConfig, "/some/dir", &cfg, &err)) << err;
  EXPECT_EQ(cfg.frames.size(), 5u);
  ASSERT_EQ(cfg.statics.size(), 2u);
  EXPECT_DOUBLE_EQ(cfg.statics[1].pose.t.y(), 6.0);
  ASSERT_EQ(cfg.movings.size(), 2u);
  EXPECT_EQ(cfg.movings[0].latency_ns, 40 * (gint64)GST_MSECOND);
  EXPECT_EQ(cfg.movings[0].device, "endoscope_locator");
  EXPECT_EQ(cfg.movings[1].device, "BaseToTracker");
  EXPECT_TRUE(cfg.has_volume);
  EXPECT_EQ(cfg.locators.size(), 1u);
  TreeInputs in;
  std::vector<std::string> warnings;
  ASSERT_TRUE(in.open(cfg, 10 * GST_SECOND, &warnings, &err)) << err;
  EXPECT_TRUE(warnings.empty());
  EXPECT_EQ(in.sources().size(), 2u);
  /* push API: routed by device name, wrong parent rejected */
  tf::PoseSample s;
  s.name = "BaseToTracker";
  s.parent = "tracker";
  s.has_quaternion = true;
  s.position[2] = 1000;
  std::string why;
  EXPECT_TRUE(in.push(s, 0, &why)) << why;
  s.parent = "camera";
  EXPECT_FALSE(in.push(s, 0, &why));
  s.name = "nobody";
  EXPECT_FALSE(in.push(s, 0, &why));
  EXPECT_EQ(in.unmatched(), 1u);
}

TEST(TreeConfig, ClearErrors) {
  struct Case {
    std::string json, expect;
  } cases[] = {
      {"not json", "not valid JSON"},
      {"[1,2]", "must be a JSON object"},
      {R"({"static": [{"parent": "a", "child": "b", "position": [0,0,0], "quaternion": [0.5,0,0,0]}]})",
       "not unit"},
      {R"({"static": [{"parent": "a", "child": "b", "matrix": [2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}]})",
       "not a rigid"},
      {R"({"static": [{"parent": "a", "position": [0,0,0], "quaternion": [1,0,0,0]}]})",
       "\"child\" is missing"},
      {R"({"moving": [{"parent": "a", "child": "b", "stamp": "sometimes"}]})", "\"stamp\""},
      {R"({"moving": [{"parent": "a", "child": "b", "latency_ms": "x"}]})", "latency_ms"},
      {R"({"measurement_volume": {"type": "sphere", "min": [0,0,0], "max": [1,1,1]}})", "box"},
  };
  for (const auto &c : cases) {
    TreeConfig cfg;
    std::string err;
    EXPECT_FALSE(parseTreeConfig(c.json, "", &cfg, &err)) << c.json;
    EXPECT_NE(err.find(c.expect), std::string::npos) << err;
  }
  struct OpenCase {
    std::string json, expect;
  } open_cases[] = {
      {R"({"frames": ["a", "b"], "static": [{"parent": "a", "child": "c", "position": [0,0,0], "quaternion": [1,0,0,0]}]})",
       "unknown frame \"c\""},
      {R"({"static": [{"parent": "a", "child": "b", "position": [0,0,0], "quaternion": [1,0,0,0]},
                     {"parent": "b", "child": "a", "position": [0,0,0], "quaternion": [1,0,0,0]}]})",
       "cycle"},
      {R"({"moving": [{"parent": "a", "child": "b", "source": "gopher://x"}]})",
       "unknown pose source"},
      {R"({"moving": [{"parent": "a", "child": "b", "source": "udp://127.0.0.1:0"},
                     {"parent": "a", "child": "c", "source": "udp://127.0.0.1:0", "device": "b"}]})",
       "two moving links"},
      {R"({"locators": [{"name": "bad", "markers": [[0,0,0],[30,0,0],[60,0,0]]}]})", "Table 8.1"},
  };
  for (const auto &c : open_cases) {
    TreeConfig cfg;
    std::string err;
    ASSERT_TRUE(parseTreeConfig(c.json, "", &cfg, &err)) << err;
    TreeInputs in;
    std::vector<std::string> w;
    EXPECT_FALSE(in.open(cfg, 10 * GST_SECOND, &w, &err)) << c.json;
    EXPECT_NE(err.find(c.expect), std::string::npos) << err;
  }
  TreeConfig cfg;
  std::string err;
  EXPECT_FALSE(loadTreeConfig("/nonexistent/tree.json", &cfg, &err));
  EXPECT_NE(err.find("/nonexistent/tree.json"), std::string::npos);
}

TEST(TreeConfig, WriteStaticTransform) {
  const std::string path = tmpPath("written.json");
  writeFile(path, kConfig);
  tf::Pose p;
  p.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()));
  p.t = Eigen::Vector3d(4, 5, 6);
  std::string err;
  ASSERT_TRUE(writeStaticTransform(path, "endoscope_locator", "camera", p, &err)) << err;
  ASSERT_TRUE(writeStaticTransform(path, "x", "y", p, &err)) << err;
  TreeConfig cfg;
  ASSERT_TRUE(loadTreeConfig(path, &cfg, &err)) << err;
  ASSERT_EQ(cfg.statics.size(), 3u); /* replaced one, added one */
  EXPECT_LT((cfg.statics[0].pose.t - p.t).norm(), 1e-12);
  EXPECT_LT(cfg.statics[0].pose.q.angularDistance(p.q), 1e-12);
  EXPECT_EQ(cfg.movings.size(), 2u); /* the rest is kept */
  const std::string fresh = tmpPath("fresh.json");
  ASSERT_TRUE(writeStaticTransform(fresh, "endoscope_locator", "camera", p, &err)) << err;
  TreeConfig c2;
  ASSERT_TRUE(loadTreeConfig(fresh, &c2, &err)) << err;
  EXPECT_EQ(c2.statics.size(), 1u);
}

TEST(TreeConfig, ExamplesInPipelinesLoad) {
  const char *src = g_getenv("SF_SOURCE_DIR");
  ASSERT_TRUE(src);
  for (const char *name : {"tree.json", "tree-live.json"}) {
    TreeConfig cfg;
    std::string err;
    const std::string path = std::string(src) + "/pipelines/" + name;
    ASSERT_TRUE(loadTreeConfig(path, &cfg, &err)) << err;
    TreeInputs in;
    std::vector<std::string> w;
#if !HAVE_IGTL
    if (std::string(name) == "tree-live.json") { /* its tracker is an igtl:// source */
      EXPECT_FALSE(in.open(cfg, 10 * GST_SECOND, &w, &err));
      EXPECT_NE(err.find("no OpenIGTLink support"), std::string::npos) << err;
      continue;
    }
#endif
    EXPECT_TRUE(in.open(cfg, 10 * GST_SECOND, &w, &err)) << err;
    EXPECT_TRUE(w.empty());
    tf::TreeLookup fail;
    tf::TransformTree::Path p;
    EXPECT_TRUE(in.tree().resolve("sf_base", "camera", &p, &fail)) << fail.message;
  }
}

TEST(TreeConfig, NullSourceMeansPushed) {
  TreeConfig cfg;
  std::string err;
  ASSERT_TRUE(parseTreeConfig(
      R"({"moving": [{"parent": "tracker", "child": "endoscope_locator", "source": null}]})", "",
      &cfg, &err))
      << err;
  ASSERT_EQ(cfg.movings.size(), 1u);
  EXPECT_TRUE(cfg.movings[0].source.empty());
}
