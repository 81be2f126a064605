/* Pose sources shared by framexform and deviationsink (docs/pose-streams.md,
 * docs/framexform.md "Pose sources"):
 *   igtl://HOST:PORT   OpenIGTLink client (TRANSFORM, POSITION, TDATA), reconnects with back-off
 *   udp://[ADDR:]PORT  JSON datagrams, bound to 127.0.0.1 unless an address is given
 *   file:///path       CSV or JSON Lines replay, driven by the frames' capture times (poll())
 * Each source turns what it receives into tf::PoseSample values and hands them, stamped on the
 * pipeline clock (running time, ns), to a callback, from its own thread (file: from poll()).
 *
 * Stamping (SourceOptions::stamp):
 *   arrival      running time at reception
 *   sender       the sample's "time" (s) is a running time: stamp = time + clock-offset
 *   sender-unix  the sample's time is Unix time (OpenIGTLink): stamp = time mapped through the
 *                local real-time clock + clock-offset (needs NTP-synchronised clocks)
 *   auto         file/udp: sender (arrival for samples without time); igtl: arrival */
#pragma once

#include <gst/gst.h>

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "tf/pose_sample.h"

namespace sf {

enum class StampMode { Auto, Arrival, Sender, SenderUnix };
bool stampModeFromString(const std::string &s, StampMode *out);
const char *stampModeName(StampMode m);

struct SourceOptions {
  StampMode stamp = StampMode::Auto;
  int64_t clock_offset_ns = 0;
  std::string base_dir; /* relative file:// paths are resolved against it (the config's dir) */
};

struct SourceStats {
  guint64 received = 0;  /* samples parsed and delivered */
  guint64 malformed = 0; /* datagrams / lines / messages dropped as malformed */
  guint64 no_clock = 0;  /* arrival-stamped samples dropped because there was no clock yet */
  guint64 connects = 0;  /* igtl: successful connections */
  gboolean connected = FALSE;
  std::string last_error;
};

/* Running time now on the pipeline clock, or GST_CLOCK_TIME_NONE when there is none. */
using ClockFn = std::function<GstClockTime()>;
/* The running time of an element's pipeline clock now (clock time - base time). */
ClockFn elementRunningTimeClock(GstElement *element);
/* Called with each sample and its stamp on the pipeline clock (ns). */
using SampleFn = std::function<void(const tf::PoseSample &, gint64 stamp_ns)>;

/* Parses one datagram / JSON Lines line: an object or an array of objects (at most 256).
 * Returns false (nothing appended) when anything in it is malformed. */
bool parsePoseJson(const char *data, gssize len, std::vector<tf::PoseSample> *out,
                   std::string *why);

class PoseSource {
public:
  virtual ~PoseSource() = default;
  /* Parses the URI; returns nullptr and fills *err for unknown schemes or bad addresses. */
  static std::unique_ptr<PoseSource> create(const std::string &uri, const SourceOptions &opts,
                                            std::string *err);
  /* Opens sockets/files and starts the receiving thread. */
  virtual bool start(SampleFn on_sample, ClockFn clock, std::string *err) = 0;
  /* Stops and joins the thread; safe to call twice. */
  virtual void stop() = 0;
  /* File replay: delivers every sample stamped up to running_time + lookahead. */
  virtual void poll(gint64 running_time_ns) { (void)running_time_ns; }
  /* udp: the bound port (useful with port 0). */
  virtual int boundPort() const { return -1; }
  const std::string &uri() const { return uri_; }
  SourceStats stats() const;

protected:
  PoseSource(const std::string &uri, const SourceOptions &o) : uri_(uri), opts_(o) {}
  /* Stamps and delivers parsed samples; arrival = running time at reception, arrival_unix =
   * the real-time clock (s) read together with it (< 0: read now, for sender-unix). */
  void deliver(const std::vector<tf::PoseSample> &samples, GstClockTime arrival,
               StampMode auto_mode, double arrival_unix = -1);
  void countMalformed(const std::string &why);

  std::string uri_;
  SourceOptions opts_;
  SampleFn on_sample_;
  ClockFn clock_;
  mutable std::mutex stats_mu_;
  SourceStats stats_;
};

} // namespace sf
