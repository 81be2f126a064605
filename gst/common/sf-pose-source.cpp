#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include "sf-pose-source.h"

#include <gio/gio.h>
#include <json-glib/json-glib.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <fstream>
#include <thread>

#if HAVE_IGTL
#include <igtlMessageHeader.h>
#include <igtlPositionMessage.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>
#endif

namespace sf {

bool stampModeFromString(const std::string &s, StampMode *out) {
  if (s == "auto")
    *out = StampMode::Auto;
  else if (s == "arrival")
    *out = StampMode::Arrival;
  else if (s == "sender")
    *out = StampMode::Sender;
  else if (s == "sender-unix")
    *out = StampMode::SenderUnix;
  else
    return false;
  return true;
}

const char *stampModeName(StampMode m) {
  switch (m) {
  case StampMode::Auto:
    return "auto";
  case StampMode::Arrival:
    return "arrival";
  case StampMode::Sender:
    return "sender";
  case StampMode::SenderUnix:
    return "sender-unix";
  }
  return "?";
}

ClockFn elementRunningTimeClock(GstElement *element) {
  return [element]() -> GstClockTime {
    GstClock *clock = gst_element_get_clock(element);
    if (!clock)
      return GST_CLOCK_TIME_NONE;
    const GstClockTime now = gst_clock_get_time(clock);
    const GstClockTime base = gst_element_get_base_time(element);
    gst_object_unref(clock);
    if (!GST_CLOCK_TIME_IS_VALID(now) || !GST_CLOCK_TIME_IS_VALID(base) || now < base)
      return GST_CLOCK_TIME_NONE;
    return now - base;
  };
}

/* ---------------------------------------------------------------- JSON sample parsing */

static bool jsonNumber(JsonNode *n, double *v) {
  if (!n || !JSON_NODE_HOLDS_VALUE(n))
    return false;
  const GType t = json_node_get_value_type(n);
  if (t != G_TYPE_DOUBLE && t != G_TYPE_INT64)
    return false;
  *v = json_node_get_double(n);
  return true;
}

static bool jsonNumbers(JsonObject *o, const char *key, int n, double *out, bool *present,
                        std::string *why) {
  *present = false;
  JsonNode *node = json_object_get_member(o, key);
  if (!node)
    return true;
  if (!JSON_NODE_HOLDS_ARRAY(node)) {
    *why = std::string("\"") + key + "\" is not an array";
    return false;
  }
  JsonArray *a = json_node_get_array(node);
  if ((int)json_array_get_length(a) != n) {
    *why = std::string("\"") + key + "\" must have " + std::to_string(n) + " numbers";
    return false;
  }
  for (int i = 0; i < n; ++i)
    if (!jsonNumber(json_array_get_element(a, i), &out[i])) {
      *why = std::string("\"") + key + "\" holds something that is not a number";
      return false;
    }
  *present = true;
  return true;
}

static bool jsonString(JsonObject *o, const char *key, std::string *out) {
  JsonNode *n = json_object_get_member(o, key);
  if (!n || !JSON_NODE_HOLDS_VALUE(n) || json_node_get_value_type(n) != G_TYPE_STRING)
    return false;
  const char *s = json_node_get_string(n);
  if (!s || !*s || strlen(s) > 64)
    return false;
  *out = s;
  return true;
}

static bool parseSampleObject(JsonNode *node, tf::PoseSample *s, std::string *why) {
  if (!JSON_NODE_HOLDS_OBJECT(node)) {
    *why = "a sample must be a JSON object";
    return false;
  }
  JsonObject *o = json_node_get_object(node);
  if (!jsonString(o, "name", &s->name) || !jsonString(o, "parent", &s->parent)) {
    *why = "\"name\" and \"parent\" must be non-empty strings (at most 64 characters)";
    return false;
  }
  if (JsonNode *t = json_object_get_member(o, "time")) {
    if (!jsonNumber(t, &s->time_s) || !std::isfinite(s->time_s)) {
      *why = "\"time\" is not a finite number";
      return false;
    }
    s->has_time = true;
  }
  bool has_pos = false;
  if (!jsonNumbers(o, "position", 3, s->position, &has_pos, why) ||
      !jsonNumbers(o, "quaternion", 4, s->quaternion, &s->has_quaternion, why) ||
      !jsonNumbers(o, "matrix", 16, s->matrix, &s->has_matrix, why) ||
      !jsonNumbers(o, "normal", 3, s->normal, &s->has_normal, why))
    return false;
  if (s->has_matrix && has_pos) {
    /* both given: they must agree, or the sender is confused */
    for (int i = 0; i < 3; ++i)
      if (!(std::abs(s->matrix[4 * i + 3] - s->position[i]) <= 1e-3)) {
        *why = "\"position\" disagrees with the translation of \"matrix\"";
        return false;
      }
  }
  if (!s->has_matrix && !(has_pos && s->has_quaternion)) {
    *why = "a sample needs \"position\" with \"quaternion\", or \"matrix\"";
    return false;
  }
  if (s->has_matrix)
    for (int i = 0; i < 3; ++i)
      s->position[i] = s->matrix[4 * i + 3];
  if (JsonNode *v = json_object_get_member(o, "valid")) {
    if (!JSON_NODE_HOLDS_VALUE(v) || json_node_get_value_type(v) != G_TYPE_BOOLEAN) {
      *why = "\"valid\" is not a boolean";
      return false;
    }
    s->valid = json_node_get_boolean(v);
  }
  if (JsonNode *q = json_object_get_member(o, "seq")) {
    if (!JSON_NODE_HOLDS_VALUE(q) || json_node_get_value_type(q) != G_TYPE_INT64) {
      *why = "\"seq\" is not an integer";
      return false;
    }
    s->has_seq = true;
    s->seq = json_node_get_int(q);
  }
  return true;
}

bool parsePoseJson(const char *data, gssize len, std::vector<tf::PoseSample> *out,
                   std::string *why) {
  if (len < 0)
    len = data ? (gssize)strlen(data) : 0;
  if (!data || len == 0) {
    *why = "empty datagram";
    return false;
  }
  /* json-glib expects UTF-8 without NULs; check first so random bytes are a clean rejection. */
  const gchar *end = nullptr;
  if (!g_utf8_validate(data, len, &end)) {
    *why = "not UTF-8 text";
    return false;
  }
  JsonParser *parser = json_parser_new_immutable();
  GError *err = nullptr;
  bool ok = json_parser_load_from_data(parser, data, len, &err);
  if (!ok) {
    *why = std::string("not JSON: ") + (err ? err->message : "?");
    g_clear_error(&err);
    g_object_unref(parser);
    return false;
  }
  JsonNode *root = json_parser_get_root(parser);
  std::vector<tf::PoseSample> samples;
  if (root && JSON_NODE_HOLDS_ARRAY(root)) {
    JsonArray *a = json_node_get_array(root);
    const guint n = json_array_get_length(a);
    if (n == 0 || n > 256) {
      *why = "an array datagram must hold 1 to 256 samples";
      ok = false;
    }
    for (guint i = 0; ok && i < n; ++i) {
      tf::PoseSample s;
      ok = parseSampleObject(json_array_get_element(a, i), &s, why);
      if (ok)
        samples.push_back(s);
    }
  } else if (root) {
    tf::PoseSample s;
    ok = parseSampleObject(root, &s, why);
    if (ok)
      samples.push_back(s);
  } else {
    *why = "empty JSON document";
    ok = false;
  }
  g_object_unref(parser);
  if (ok)
    out->insert(out->end(), samples.begin(), samples.end());
  return ok;
}

/* ---------------------------------------------------------------- common source code */

SourceStats PoseSource::stats() const {
  std::lock_guard<std::mutex> lk(stats_mu_);
  return stats_;
}

void PoseSource::countMalformed(const std::string &why) {
  std::lock_guard<std::mutex> lk(stats_mu_);
  stats_.malformed++;
  stats_.last_error = why;
}

void PoseSource::deliver(const std::vector<tf::PoseSample> &samples, GstClockTime arrival,
                         StampMode auto_mode, double arrival_unix) {
  const StampMode mode = opts_.stamp == StampMode::Auto ? auto_mode : opts_.stamp;
  for (const tf::PoseSample &s : samples) {
    gint64 stamp;
    if ((mode == StampMode::Sender || mode == StampMode::SenderUnix) && s.has_time) {
      if (mode == StampMode::Sender) {
        stamp = (gint64)std::llround(s.time_s * 1e9);
      } else {
        /* Unix time -> running time through the local real-time clock at arrival. */
        if (!GST_CLOCK_TIME_IS_VALID(arrival)) {
          std::lock_guard<std::mutex> lk(stats_mu_);
          stats_.no_clock++;
          continue;
        }
        const double now_unix = arrival_unix >= 0 ? arrival_unix : g_get_real_time() * 1e-6;
        stamp = (gint64)arrival - (gint64)std::llround((now_unix - s.time_s) * 1e9);
      }
      stamp += opts_.clock_offset_ns;
    } else {
      if (!GST_CLOCK_TIME_IS_VALID(arrival)) {
        std::lock_guard<std::mutex> lk(stats_mu_);
        stats_.no_clock++;
        continue;
      }
      stamp = (gint64)arrival;
    }
    {
      std::lock_guard<std::mutex> lk(stats_mu_);
      stats_.received++;
    }
    if (on_sample_)
      on_sample_(s, stamp);
  }
}

/* ---------------------------------------------------------------- address parsing */

static bool parseHostPort(const std::string &rest, const char *default_host, std::string *host,
                          int *port, std::string *err) {
  std::string h, p;
  if (!rest.empty() && rest[0] == '[') {
    const size_t close = rest.find(']');
    if (close == std::string::npos || close + 1 >= rest.size() || rest[close + 1] != ':') {
      *err = "bad IPv6 address in \"" + rest + "\" (use [ADDR]:PORT)";
      return false;
    }
    h = rest.substr(1, close - 1);
    p = rest.substr(close + 2);
  } else {
    const size_t colon = rest.rfind(':');
    if (colon == std::string::npos) {
      h = default_host ? default_host : "";
      p = rest;
    } else {
      h = rest.substr(0, colon);
      p = rest.substr(colon + 1);
    }
  }
  if (h.empty()) {
    if (!default_host) {
      *err = "no host in \"" + rest + "\"";
      return false;
    }
    h = default_host;
  }
  char *end = nullptr;
  const long v = p.empty() ? -1 : strtol(p.c_str(), &end, 10);
  if (p.empty() || !end || *end || v < 0 || v > 65535) {
    *err = "bad port \"" + p + "\" (0-65535)";
    return false;
  }
  *host = h;
  *port = (int)v;
  return true;
}

/* ---------------------------------------------------------------- udp:// */

class UdpPoseSource : public PoseSource {
public:
  UdpPoseSource(const std::string &uri, const SourceOptions &o, const std::string &host, int port)
      : PoseSource(uri, o), host_(host), port_(port) {}
  ~UdpPoseSource() override { stop(); }

  bool start(SampleFn on_sample, ClockFn clock, std::string *err) override {
    on_sample_ = std::move(on_sample);
    clock_ = std::move(clock);
    GError *e = nullptr;
    GInetAddress *addr =
        g_inet_address_new_from_string(host_ == "localhost" ? "127.0.0.1" : host_.c_str());
    if (!addr) {
      *err = "udp source " + uri_ + ": \"" + host_ + "\" is not a numeric IP address";
      return false;
    }
    GSocketAddress *sa = g_inet_socket_address_new(addr, port_);
    socket_ = g_socket_new(g_inet_address_get_family(addr), G_SOCKET_TYPE_DATAGRAM,
                           G_SOCKET_PROTOCOL_UDP, &e);
    g_object_unref(addr);
    if (socket_ && !g_socket_bind(socket_, sa, TRUE, &e)) {
      g_clear_object(&socket_);
    }
    g_object_unref(sa);
    if (!socket_) {
      *err = "udp source " + uri_ + ": cannot bind: " + (e ? e->message : "?");
      g_clear_error(&e);
      return false;
    }
    if (GSocketAddress *local = g_socket_get_local_address(socket_, nullptr)) {
      bound_port_ = g_inet_socket_address_get_port(G_INET_SOCKET_ADDRESS(local));
      g_object_unref(local);
    }
    cancel_ = g_cancellable_new();
    thread_ = std::thread([this] { run(); });
    return true;
  }

  void stop() override {
    if (cancel_)
      g_cancellable_cancel(cancel_);
    if (thread_.joinable())
      thread_.join();
    g_clear_object(&socket_);
    g_clear_object(&cancel_);
  }

  int boundPort() const override { return bound_port_; }

private:
  void run() {
    std::vector<char> buf(65536);
    std::vector<tf::PoseSample> samples;
    while (!g_cancellable_is_cancelled(cancel_)) {
      GError *e = nullptr;
      const gssize n =
          g_socket_receive_with_blocking(socket_, buf.data(), buf.size(), TRUE, cancel_, &e);
      if (n < 0) {
        g_clear_error(&e);
        continue; /* cancelled, or a transient ICMP error */
      }
      const GstClockTime arrival = clock_ ? clock_() : GST_CLOCK_TIME_NONE;
      samples.clear();
      std::string why;
      if (!parsePoseJson(buf.data(), n, &samples, &why)) {
        countMalformed(why);
        continue;
      }
      deliver(samples, arrival, StampMode::Sender);
    }
  }

  std::string host_;
  int port_;
  int bound_port_ = -1;
  GSocket *socket_ = nullptr;
  GCancellable *cancel_ = nullptr;
  std::thread thread_;
};

/* ---------------------------------------------------------------- file:// */

class FilePoseSource : public PoseSource {
public:
  FilePoseSource(const std::string &uri, const SourceOptions &o, const std::string &path)
      : PoseSource(uri, o), path_(path) {}

  bool start(SampleFn on_sample, ClockFn clock, std::string *err) override {
    on_sample_ = std::move(on_sample);
    clock_ = std::move(clock);
    if (opts_.stamp == StampMode::Arrival || opts_.stamp == StampMode::SenderUnix) {
      *err = "file source " + uri_ +
             ": a replayed file is stamped by its own times (stamp "
             "\"sender\"); \"" +
             stampModeName(opts_.stamp) + "\" is not possible";
      return false;
    }
    in_.open(path_);
    if (!in_) {
      *err = "file source: cannot open \"" + path_ + "\": " + g_strerror(errno);
      return false;
    }
    have_pending_ = false;
    format_ = Format::Unknown;
    return true;
  }

  void stop() override {
    std::lock_guard<std::mutex> lk(mu_);
    if (in_.is_open())
      in_.close();
  }

  void poll(gint64 t) override {
    std::lock_guard<std::mutex> lk(mu_);
    const gint64 horizon = t + kLookaheadNs;
    std::vector<tf::PoseSample> one(1);
    while (true) {
      if (!have_pending_ && !readNext())
        return;
      const gint64 stamp = (gint64)std::llround(pending_.time_s * 1e9) + opts_.clock_offset_ns;
      if (stamp > horizon)
        return;
      one[0] = pending_;
      have_pending_ = false;
      deliver(one, GST_CLOCK_TIME_NONE, StampMode::Sender);
    }
  }

private:
  static constexpr gint64 kLookaheadNs = 1000000000LL; /* read 1 s ahead of the frame time */
  enum class Format { Unknown, Csv, JsonLines };

  bool readNext() {
    std::string line;
    std::vector<tf::PoseSample> v;
    while (!queue_.empty()) {
      pending_ = queue_.front();
      queue_.erase(queue_.begin());
      if (pending_.has_time) {
        have_pending_ = true;
        return true;
      }
      countMalformed(path_ + ": a replayed sample needs a \"time\"");
    }
    while (in_.is_open() && std::getline(in_, line)) {
      ++line_no_;
      const size_t b = line.find_first_not_of(" \t\r");
      if (b == std::string::npos || line[b] == '#')
        continue;
      std::string why;
      if (format_ == Format::Unknown) {
        if (line[b] == '{' || line[b] == '[') {
          format_ = Format::JsonLines;
        } else {
          format_ = Format::Csv;
          if (!tf::parsePoseCsvHeader(line, &layout_, &why)) {
            countMalformed(path_ + ":" + std::to_string(line_no_) + ": " + why);
            in_.close();
            return false;
          }
          continue;
        }
      }
      bool ok;
      if (format_ == Format::Csv) {
        ok = tf::parsePoseCsvLine(line, layout_, &pending_, &why);
      } else {
        v.clear();
        ok = parsePoseJson(line.data(), line.size(), &v, &why);
        if (ok && v.size() != 1) {
          /* an array line: queue all of it through the pending list */
          queue_.insert(queue_.end(), v.begin() + 1, v.end());
        }
        if (ok)
          pending_ = v[0];
      }
      if (ok && !pending_.has_time) {
        ok = false;
        why = "a replayed sample needs a \"time\"";
      }
      if (!ok) {
        countMalformed(path_ + ":" + std::to_string(line_no_) + ": " + why);
        continue;
      }
      have_pending_ = true;
      return true;
    }
    return false;
  }

  std::string path_;
  std::ifstream in_;
  std::mutex mu_;
  Format format_ = Format::Unknown;
  tf::CsvLayout layout_;
  tf::PoseSample pending_;
  bool have_pending_ = false;
  std::vector<tf::PoseSample> queue_;
  guint64 line_no_ = 0;
};

/* ---------------------------------------------------------------- igtl:// */

#if HAVE_IGTL
class IgtlPoseSource : public PoseSource {
public:
  IgtlPoseSource(const std::string &uri, const SourceOptions &o, const std::string &host, int port)
      : PoseSource(uri, o), host_(host), port_(port) {}
  ~IgtlPoseSource() override { stop(); }

  bool start(SampleFn on_sample, ClockFn clock, std::string *) override {
    on_sample_ = std::move(on_sample);
    clock_ = std::move(clock);
    cancel_ = g_cancellable_new();
    thread_ = std::thread([this] { run(); });
    return true; /* connecting happens in the thread; a missing server is not fatal */
  }

  void stop() override {
    if (cancel_) {
      {
        std::lock_guard<std::mutex> lk(wait_mu_);
        stopping_ = true;
      }
      wait_cv_.notify_all();
      g_cancellable_cancel(cancel_);
    }
    if (thread_.joinable())
      thread_.join();
    g_clear_object(&cancel_);
  }

private:
  void setConnected(gboolean c, const std::string &why = std::string()) {
    std::lock_guard<std::mutex> lk(stats_mu_);
    if (c && !stats_.connected)
      stats_.connects++;
    stats_.connected = c;
    if (!why.empty())
      stats_.last_error = why;
  }

  /* Sleeps up to ms unless stopped; returns false when stopping. */
  bool backoff(int ms) {
    std::unique_lock<std::mutex> lk(wait_mu_);
    wait_cv_.wait_for(lk, std::chrono::milliseconds(ms), [this] { return stopping_; });
    return !stopping_;
  }

  void run() {
    int delay_ms = kMinBackoffMs;
    while (!g_cancellable_is_cancelled(cancel_)) {
      GSocketClient *client = g_socket_client_new();
      g_socket_client_set_timeout(client, 2);
      GError *e = nullptr;
      GSocketConnection *conn =
          g_socket_client_connect_to_host(client, host_.c_str(), port_, cancel_, &e);
      g_object_unref(client);
      if (!conn) {
        setConnected(FALSE, std::string("cannot connect: ") + (e ? e->message : "?"));
        g_clear_error(&e);
        if (!backoff(delay_ms))
          break;
        delay_ms = std::min(delay_ms * 2, kMaxBackoffMs);
        continue;
      }
      setConnected(TRUE);
      delay_ms = kMinBackoffMs;
      const std::string why = receiveLoop(g_io_stream_get_input_stream(G_IO_STREAM(conn)));
      g_io_stream_close(G_IO_STREAM(conn), nullptr, nullptr);
      g_object_unref(conn);
      setConnected(FALSE, why);
      if (!backoff(delay_ms))
        break;
    }
  }

  bool readAll(GInputStream *in, void *buf, gsize n, std::string *why) {
    gsize got = 0;
    GError *e = nullptr;
    if (!g_input_stream_read_all(in, buf, n, &got, cancel_, &e) || got != n) {
      *why = e ? std::string("connection lost: ") + e->message : "connection closed by the server";
      g_clear_error(&e);
      return false;
    }
    return true;
  }

  static void matrixSample(igtl::Matrix4x4 &m, tf::PoseSample *s) {
    s->has_matrix = true;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j)
        s->matrix[4 * i + j] = m[i][j];
    for (int i = 0; i < 3; ++i)
      s->position[i] = m[i][3];
  }

  std::string receiveLoop(GInputStream *in) {
    std::string why;
    std::vector<tf::PoseSample> samples;
    std::vector<char> skip(4096);
    while (!g_cancellable_is_cancelled(cancel_)) {
      igtl::MessageHeader::Pointer header = igtl::MessageHeader::New();
      header->InitPack();
      if (!readAll(in, header->GetPackPointer(), header->GetPackSize(), &why))
        return why;
      /* both clocks at once: a pause between them would shift every sender-unix stamp */
      const GstClockTime arrival = clock_ ? clock_() : GST_CLOCK_TIME_NONE;
      const double arrival_unix = g_get_real_time() * 1e-6;
      header->Unpack();
      const guint64 body = header->GetBodySizeToRead();
      if (body > kMaxBodyBytes) {
        countMalformed("OpenIGTLink message body of " + std::to_string(body) + " bytes");
        return "implausible message size: the stream is out of step";
      }
      const std::string type = header->GetDeviceType();
      igtl::TimeStamp::Pointer ts = igtl::TimeStamp::New();
      header->GetTimeStamp(ts);
      const double sender_time = ts->GetTimeStamp();
      const std::string device = header->GetDeviceName();
      samples.clear();
      auto addCommon = [&](tf::PoseSample &s, const std::string &name) {
        s.name = name;
        s.parent.clear(); /* OpenIGTLink does not say: the link's parent */
        s.has_time = sender_time > 0;
        s.time_s = sender_time;
        samples.push_back(s);
      };
      bool ok = true;
      if (type == "TRANSFORM") {
        igtl::TransformMessage::Pointer msg = igtl::TransformMessage::New();
        msg->SetMessageHeader(header);
        msg->AllocatePack();
        if (!readAll(in, msg->GetPackBodyPointer(), msg->GetPackBodySize(), &why))
          return why;
        ok = msg->Unpack(1) & igtl::MessageHeader::UNPACK_BODY;
        if (ok) {
          igtl::Matrix4x4 m;
          msg->GetMatrix(m);
          tf::PoseSample s;
          matrixSample(m, &s);
          addCommon(s, device);
        }
      } else if (type == "POSITION") {
        igtl::PositionMessage::Pointer msg = igtl::PositionMessage::New();
        msg->SetMessageHeader(header);
        msg->AllocatePack();
        if (!readAll(in, msg->GetPackBodyPointer(), msg->GetPackBodySize(), &why))
          return why;
        ok = msg->Unpack(1) & igtl::MessageHeader::UNPACK_BODY;
        if (ok) {
          float p[3], q[4];
          msg->GetPosition(p);
          msg->GetQuaternion(q); /* ox oy oz w */
          tf::PoseSample s;
          for (int i = 0; i < 3; ++i)
            s.position[i] = p[i];
          s.quaternion[0] = q[3];
          s.quaternion[1] = q[0];
          s.quaternion[2] = q[1];
          s.quaternion[3] = q[2];
          s.has_quaternion = true;
          addCommon(s, device);
        }
      } else if (type == "TDATA") {
        igtl::TrackingDataMessage::Pointer msg = igtl::TrackingDataMessage::New();
        msg->SetMessageHeader(header);
        msg->AllocatePack();
        if (!readAll(in, msg->GetPackBodyPointer(), msg->GetPackBodySize(), &why))
          return why;
        ok = msg->Unpack(1) & igtl::MessageHeader::UNPACK_BODY;
        for (int i = 0; ok && i < msg->GetNumberOfTrackingDataElements(); ++i) {
          igtl::TrackingDataElement::Pointer el;
          msg->GetTrackingDataElement(i, el);
          igtl::Matrix4x4 m;
          el->GetMatrix(m);
          tf::PoseSample s;
          matrixSample(m, &s);
          addCommon(s, el->GetName());
        }
      } else {
        /* STATUS, IMAGE, ...: not ours; skip the body to stay in step. */
        guint64 left = body;
        while (left > 0) {
          const gsize n = (gsize)std::min<guint64>(left, skip.size());
          if (!readAll(in, skip.data(), n, &why))
            return why;
          left -= n;
        }
        continue;
      }
      if (!ok) {
        countMalformed("OpenIGTLink " + type + " message from \"" + device +
                       "\" failed to unpack (CRC or size)");
        continue;
      }
      deliver(samples, arrival, StampMode::Arrival, arrival_unix);
    }
    return "stopped";
  }

  static constexpr int kMinBackoffMs = 100, kMaxBackoffMs = 2000;
  static constexpr guint64 kMaxBodyBytes = 16u << 20;
  std::string host_;
  int port_;
  GCancellable *cancel_ = nullptr;
  std::thread thread_;
  std::mutex wait_mu_;
  std::condition_variable wait_cv_;
  bool stopping_ = false;
};
#endif

/* ---------------------------------------------------------------- factory */

std::unique_ptr<PoseSource> PoseSource::create(const std::string &uri, const SourceOptions &opts,
                                               std::string *err) {
  auto starts = [&](const char *p) { return uri.compare(0, strlen(p), p) == 0; };
  std::string host;
  int port = 0;
  if (starts("udp://")) {
    if (!parseHostPort(uri.substr(6), "127.0.0.1", &host, &port, err)) {
      *err = "udp source \"" + uri + "\": " + *err;
      return nullptr;
    }
    return std::make_unique<UdpPoseSource>(uri, opts, host, port);
  }
  if (starts("igtl://")) {
#if HAVE_IGTL
    if (!parseHostPort(uri.substr(7), nullptr, &host, &port, err) || port == 0) {
      *err = "OpenIGTLink source \"" + uri + "\": " + (err->empty() ? "port 0" : *err) +
             " (use igtl://HOST:PORT, e.g. igtl://127.0.0.1:18944)";
      return nullptr;
    }
    return std::make_unique<IgtlPoseSource>(uri, opts, host, port);
#else
    *err = "\"" + uri + "\": this build has no OpenIGTLink support (meson option igtl)";
    return nullptr;
#endif
  }
  if (starts("file://")) {
    gchar *fn = g_filename_from_uri(uri.c_str(), nullptr, nullptr);
    std::string path = fn ? fn : uri.substr(7);
    g_free(fn);
    if (path.empty()) {
      *err = "file source \"" + uri + "\": no path";
      return nullptr;
    }
    if (!g_path_is_absolute(path.c_str()) && !opts.base_dir.empty())
      path = opts.base_dir + G_DIR_SEPARATOR_S + path;
    return std::make_unique<FilePoseSource>(uri, opts, path);
  }
  *err = "unknown pose source \"" + uri +
         "\" (use igtl://HOST:PORT, udp://[ADDR:]PORT or "
         "file:///path)";
  return nullptr;
}

} // namespace sf
